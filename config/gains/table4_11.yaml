# Table 4.11: VSC gains of Example 4.3 (3-link UARM, I_a = {1}, I_p = {2, 3}, P-P-A),
# one row per phase: P1 is the first P motion, P2 the second.
description: "Table 4.11 (Example 4.3, P-P-A)"
gains:
  P1: {gamma: 10, p: 10, eps: 0.2}
  P2: {gamma: 10, p: 10, eps: 0.2}
  A:  {gamma: 10, p: 10, eps: 0.2}
