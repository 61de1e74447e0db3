# A goal enclosed by obstacles: with the uarm2 arm (Table 5.1) the configuration [90, 0] deg
# (arm stretched along +y) sits in a fixture of four posts, two beside link 1 and two
# beside the tip of link 2. The arm fits there, but it cannot get in or out: the goal's free
# region of the configuration space is not connected to [0, 0], so no motion of any
# strategy (and no fully actuated arm either) reaches it. Used by the planner's tests.
obstacles:
  - name: post left of link 1
    polygon: [[-0.07, 0.10], [-0.03, 0.10], [-0.03, 0.18], [-0.07, 0.18]]
  - name: post right of link 1
    polygon: [[0.03, 0.10], [0.07, 0.10], [0.07, 0.18], [0.03, 0.18]]
  - name: post left of the tip
    polygon: [[-0.07, 0.55], [-0.03, 0.55], [-0.03, 0.65], [-0.07, 0.65]]
  - name: post right of the tip
    polygon: [[0.03, 0.55], [0.07, 0.55], [0.07, 0.65], [0.03, 0.65]]
link_radius: 0.02
