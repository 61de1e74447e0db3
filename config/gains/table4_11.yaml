# Table 4.11: VSC gains of Example 4.3 (3-link UARM, I_a = {1}, I_p = {2, 3}, P-P-A),
# one row per phase: P1 is the first P motion, P2 the second.
description: "Table 4.11 (Example 4.3, P-P-A)"
gains:
  P1: {gamma: 10, p: 10, eps: 0.2}
  P2: {gamma: 10, p: 10, eps: 0.2}
  A:  {gamma: 10, p: 10, eps: 0.2}
# The testbed's dry friction (uarm_ros/control/breakaway.py): once a controlled joint is
# still outside the dead band, an integral of the boundary layer's push breaks it away.
# Inert where nothing stalls: on the ideal plant the runs are the text's VSC, to the bit.
breakaway: {integral_time: 0.2, window: 0.25, still_band_deg: 0.087890625, deadband_deg: 0.0439453125}
