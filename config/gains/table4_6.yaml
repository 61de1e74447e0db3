# Table 4.6: VSC gains of Example 4.1 on a vertical plane (gravity 9.8 m/s^2, Table 4.7).
description: "Table 4.6 (Example 4.1, vertical, P-A)"
gains:
  P: {gamma: 10, p: 20, eps: 0.2}
  A: {gamma: 30, p: 60, eps: 0.2}
