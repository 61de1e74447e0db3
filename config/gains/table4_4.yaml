# Table 4.4: VSC gains of Example 4.1 (2-link UARM, config/arms/uarm2.yaml, horizontal),
# also Example 4.5's. Units: gamma 1/s, p rad/s^2 (printed "s^-1"), eps rad/s.
description: "Table 4.4 (Example 4.1, P-A)"
gains:
  P: {gamma: 10, p: 20, eps: 0.2}
  A: {gamma: 10, p: 20, eps: 0.2}
