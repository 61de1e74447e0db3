# The UARM with joint 3 locked at its extended position (q3 = 0), links 2 and 3 merged
# into one rigid body WITH the parallel-axis terms: Arm.from_yaml("config/arms/uarm3.yaml")
# .locked(2, 0.0) (uarm_ros/model/locked.py; tests/model/test_locked.py checks this file
# against it to 1e-12). Table 4.18 (config/arms/uarm2.yaml) prints the same mass, length
# and centre of mass but I2 = 0.0322 kg m^2 = I2 + I3 of Table 4.17 without the
# parallel-axis terms; here it is 0.0429 kg m^2. rho_alpha at q = 0 (3.27): 1.6078 here,
# 1.6845 with uarm2.yaml. The text's reproductions use uarm2.yaml (README).
name: uarm2_locked
links:
  - {mass: 0.994, inertia: 0.0270, length: 0.262, com: 0.108}
  - {mass: 0.932, inertia: 0.042880688274678114, length: 0.464, com: 0.23647210300429183}
gravity: 0.0
limits_deg: [[-120, 120], [-120, 120]]
