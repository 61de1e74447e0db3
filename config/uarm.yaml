# The UARM graph's parameters, one section per node, in the ROS 2 parameter file format
# (what `--ros-args --params-file` reads). Read by `python -m uarm_ros.bringup` and by every
# `python -m uarm_ros.<node>` (uarm_ros.nodes.param_file): a node takes the `/**` values of the
# parameters it declares, then its own section; an unknown key in a node's section is an
# error. SI units and radians unless a name says otherwise (`_deg`, `_hz`, `_s`).
# Every parameter, its unit and what is allowed: `python -m uarm_ros.bringup --list-parameters`.

/**:
  ros__parameters:
    arm: config/arms/uarm3.yaml      # the UARM, Table 4.17 (limits +-120 deg)
    roles: 3APP                      # joint 1 motor, joints 2 and 3 brakes (section 4.8.1)

plant:
  ros__parameters:
    rate_hz: 1000.0                  # simulation step dt = 1 ms
    preset: uarm                     # or ideal, or a file such as config/plant/uarm.yaml
    q0_deg: [0.0]                    # start stretched along +x (one value: every joint)
    encoder_seed: -1
    publish_true_state: true
    max_catchup_steps: 10
    lockstep_resend_s: 1.0

# Servo rates: 500 Hz. Measured (bench/bench_graph.py, 2 shared cores, one Python process,
# EventsExecutor): with encoder, controller and actuator at 1 kHz they reach only 93-97 % of
# their rate; at 500 Hz every node holds >= 99.7 % (one process per node: >= 99.5 %).
encoder:
  ros__parameters:
    rate_hz: 500.0                   # the issue: at least 500 Hz
    cutoff_hz: 20.0                  # velocity low-pass filter (section 4.8.1; our choice)
    counts_per_rev: 4096             # HEDS 5540 x4 decoding

actuator:
  ros__parameters:
    rate_hz: 500.0                   # as the controller's: each command written once
    torque_limit: [15.0]             # N m at joint 1: 0.25 N m stall x 60:1 (an assumption)
    watchdog_timeout_s: 0.05         # brakes on, torque off after 50 ms without a command

trajectory:
  ros__parameters:
    rate_hz: 100.0
    profile: quintic                 # setpoint | linear | cubic | quintic
    controlled: [1]                  # held where they are until a goal moves them

controller:
  ros__parameters:
    rate_hz: 500.0                   # the issue: at least 500 Hz; lock decisions at this rate
    gains: config/gains/table4_11.yaml   # Example 4.3's VSC gains (P1, P2, A)
    pid_gains: ""                    # "" = kp 100, kd 20, ki 0 for A, P, AP (our choice)
    controller: vsc                  # vsc | pid at start
    du: [1.0]                        # estimated model arm.scaled(du) (B.1)
    torque_limit: [15.0]             # N m, the controller's torque limiter
    lock_tol_deg: 0.0439453125       # half an encoder count (360/4096/2)
    rest_tol_deg: 0.087890625        # follow goals: held targets within one count
    rest_velocity_deg_s: 1.0         # follow goals: at rest below this speed
    settle_s: 0.3                    # ptp: succeed 0.3 s after every joint reached (App. B)
    ptp_timeout_s: 60.0              # ptp fails when a joint has not reached by then
    lock_timeout_s: 0.5
    rest_timeout_s: 2.0
    slip_threshold_deg: 0.171887338539  # 0.003 rad, about two encoder counts
    on_slip: report                  # report | fail

sequencer:
  ros__parameters:
    rate_hz: 50.0                    # the executor's fixed cycle
    obstacles: ""                    # plan(...) obstacles (config/obstacles/*.yaml); "" = none
    plan_resolution_deg: 1.0
    plan_margin_m: 0.01              # links 1 cm thicker than the file's link_radius
    plan_step_deg: 10.0              # P/AP steps of at most 10 deg (section 5.3)
    plan_threshold: 0.001            # N m: |S| bound of the step speeds (Figure 5.1)
    plan_a_speed_deg_s: 20.0         # A steps (Example 5.3)
    plan_goal_tol_deg: 0.5           # plan(...) ends this close to its goal, or plans again
    plan_replans: 2
    plan_timeout_s: 120.0            # wall s: the planner process stops and the plan fails
    plan_memory_mb: 4096.0           # the planner process's memory bound beyond its footprint
    ack_timeout_s: 1.0
    controller_timeout_s: 3.0        # wall s without the controller's 1 Hz heartbeat: lost
    hold_when_idle: true             # lockstep: the run waits while nothing is to do

bringup:
  ros__parameters:
    nodes: [plant, encoder, actuator, trajectory, controller, sequencer]
