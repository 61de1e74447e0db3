# Section 5.3's two bins (Figure 5.3), RECONSTRUCTED: the figure is missing from the text,
# so these boxes are designed to reproduce its story with the uarm2 arm (Table 5.1):
# - the straight A swing of joint 1 from [0, 0] to [90, 0] deg hits the upper bin with link 2;
# - the fold-swing-unfold-swing path of Figure 5.6 (P to about [-55, 80], A along q2 = 80 to
#   [24, 80], P to about [79, 0], A to [90, 0]) is free, and so is the fold-swing-unfold the
#   planner finds (P, A, P: it reaches the goal exactly on a P surface);
# - the folded arm (q2 >= 78 deg) passes under the upper bin: its nearest corner is 0.597 m
#   from the base, the folded arm reaches 0.577 m plus the link half-width.
# The lower bin lies in the fourth quadrant, mirror-like, on the left of Figure 5.4's C-space.
obstacles:
  - name: upper bin
    polygon: [[0.46, 0.38], [0.60, 0.38], [0.60, 0.52], [0.46, 0.52]]   # metres
  - name: lower bin
    polygon: [[0.40, -0.44], [0.54, -0.44], [0.54, -0.58], [0.40, -0.58]]
link_radius: 0.02    # links as capsules of 2 cm half-width
