# Example 4.4, set A: SYMMETRIC. Our own points: the text's Figure 4.15 (its sets A and B) is
# lost, so these are not the text's and Tables 4.15/4.16 compare only in kind.
# A figure eight over the 3-link UARM's front workspace, mirror-symmetric about the x axis:
# out along the upper side on outer radii, back on inner radii to the axis, the same
# mirrored below, and home: 21 points, 20 PTP motions (the text's set A has 20 too).
# Each point becomes a configuration by inverse kinematics from the one before
# (uarm_ros/model/inverse_kinematics.py), so the configurations, unlike the points, are not
# mirror images: the text's "the data repeats itself" needs an IK that forgets where the arm
# was, which "nearest the current configuration" does not.
# On the ideal plant with Table 4.11's gains one of its 40 runs diverges (motion 11 to 12 with
# {2,3,1}: the P motion's torque grows past 1e10 N m and the plant stops the run); the tour
# reports it and leaves the motion out of the totals. Kept as designed, not moved to hide it.
name: set_a_symmetric
description: "Example 4.4 set A (our own, mirror-symmetric): 21 points, 20 motions"
start_deg: [0, 0, 0]
points:        # x, y (m), in visiting order
  - [0.6000, 0.0000]    #  1: r = 0.60 m at +0 deg
  - [0.6375, 0.1708]    #  2: r = 0.66 m at +15 deg
  - [0.4677, 0.2700]    #  3: r = 0.54 m at +30 deg
  - [0.4667, 0.4667]    #  4: r = 0.66 m at +45 deg
  - [0.2700, 0.4677]    #  5: r = 0.54 m at +60 deg
  - [0.1605, 0.5989]    #  6: r = 0.62 m at +75 deg
  - [0.1860, 0.3988]    #  7: r = 0.44 m at +65 deg
  - [0.2546, 0.2546]    #  8: r = 0.36 m at +45 deg
  - [0.3625, 0.1690]    #  9: r = 0.40 m at +25 deg
  - [0.3151, 0.0556]    # 10: r = 0.32 m at +10 deg
  - [0.4500, 0.0000]    # 11: r = 0.45 m at +0 deg
  - [0.3151, -0.0556]    # 12: r = 0.32 m at -10 deg
  - [0.3625, -0.1690]    # 13: r = 0.40 m at -25 deg
  - [0.2546, -0.2546]    # 14: r = 0.36 m at -45 deg
  - [0.1860, -0.3988]    # 15: r = 0.44 m at -65 deg
  - [0.1605, -0.5989]    # 16: r = 0.62 m at -75 deg
  - [0.2700, -0.4677]    # 17: r = 0.54 m at -60 deg
  - [0.4667, -0.4667]    # 18: r = 0.66 m at -45 deg
  - [0.4677, -0.2700]    # 19: r = 0.54 m at -30 deg
  - [0.6375, -0.1708]    # 20: r = 0.66 m at -15 deg
  - [0.6000, 0.0000]    # 21: r = 0.60 m at +0 deg
