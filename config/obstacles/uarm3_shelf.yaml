# A 3-link case (uarm3, Table 4.17, joint 1 active, joints 2 and 3 passive): a shelf above
# the arm's right and a bin below it. The straight swing of joint 1 from [0, 0, 0] to
# [90, 30, -30] deg is blocked (by the shelf); the planner folds a passive joint (a P
# motion), swings (A) and unfolds both passive joints on P surfaces, reaching the goal
# exactly: with one actuator and three joints at least three segments are needed.
obstacles:
  - name: shelf
    polygon: [[0.40, 0.36], [0.70, 0.36], [0.70, 0.44], [0.40, 0.44]]   # metres
  - name: bin
    polygon: [[0.40, -0.44], [0.54, -0.44], [0.54, -0.58], [0.40, -0.58]]
link_radius: 0.02
