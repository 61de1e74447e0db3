# The UARM with joint 3 locked at its extended position, links 2+3 merged
# (Tables 4.3 and 4.18; also Table 5.1). Examples 4.1, 4.5, 5.1-5.3.
name: uarm2
links:
  - {mass: 0.994, inertia: 0.0270, length: 0.262, com: 0.108}
  - {mass: 0.932, inertia: 0.0322, length: 0.464, com: 0.237}
gravity: 0.0
limits_deg: [[-120, 120], [-120, 120]]
