# Table 4.9: VSC gains of Example 4.2 (3-link UARM, I_a = {1, 3}, I_p = {2}, AP-A).
# Lists follow the motion's controlled joints: AP controls joints [1, 2], A joints [1, 3]
# (so the A row's Gamma = diag(10, 2) gives joint 3 the gain 2).
description: "Table 4.9 (Example 4.2, AP-A)"
gains:
  AP: {gamma: [10, 10], p: [10, 10], eps: [0.2, 0.2]}
  A:  {gamma: [10, 2], p: [10, 10], eps: [0.2, 0.2]}
