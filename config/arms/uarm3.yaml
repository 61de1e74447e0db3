# The UARM testbed, 3 links (Table 4.17; printed also as "Table 4.5"/"Table 4.8").
# Joint 1: DC motor, power cut outside [-120, 120] deg; joints 2, 3: FB-22 brakes and
# mechanical limiters at +-120 deg (section 4.8.1). Horizontal: gravity 0 by default.
name: uarm3
links:
  - {mass: 0.994, inertia: 0.0270, length: 0.262, com: 0.108}
  - {mass: 0.564, inertia: 0.0167, length: 0.208, com: 0.150}
  - {mass: 0.368, inertia: 0.0155, length: 0.256, com: 0.161}
gravity: 0.0
limits_deg: [[-120, 120], [-120, 120], [-120, 120]]
