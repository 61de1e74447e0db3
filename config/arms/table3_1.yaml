# Table 3.1: the 3-link planar arm of Examples 3.2 (coupling) and, with its 0.3 m links,
# of Examples 2.1-2.3 (dexterity). Horizontal, joints free over [-180, 180] deg.
name: table3_1
links:
  - {mass: 1.0, inertia: 0.1, length: 0.3, com: 0.15}
  - {mass: 1.0, inertia: 0.1, length: 0.3, com: 0.15}
  - {mass: 1.0, inertia: 0.1, length: 0.3, com: 0.15}
gravity: 0.0
