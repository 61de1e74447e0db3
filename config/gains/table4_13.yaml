# Table 4.13: VSC gains of Example 4.3 on a vertical plane (gravity 9.8 m/s^2, Table 4.14).
description: "Table 4.13 (Example 4.3, vertical, P-P-A)"
gains:
  P1: {gamma: 10, p: 10, eps: 0.2}
  P2: {gamma: 10, p: 10, eps: 0.2}
  A:  {gamma: 30, p: 60, eps: 0.2}
