# Example 3.3: 2-link arm, joint 1 active, joint 2 passive; m2 = 1 kg, I2 = 0.1 kg m^2,
# l1 = 1 m. The text sweeps lc2; this file holds the optimum lc2 = 0.316 m
# (rho_alpha^g = 2.25). Link 1's mass and inertia and l2 do not enter rho_alpha (3.26);
# the values below are placeholders chosen so that the file is a valid arm.
name: example3_3
links:
  - {mass: 1.0, inertia: 0.1, length: 1.0, com: 0.5}
  - {mass: 1.0, inertia: 0.1, length: 1.0, com: 0.316}
gravity: 0.0
