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
    obstacles: ""                    # config/obstacles/*.yaml: plan(...) avoids, markers draws; "" none
    preset: uarm                     # the plant: the plant node simulates it, the sequencer's
                                     # guard assumes its friction and limits, the controller
                                     # its brakes' torque (or a plant file
                                     # such as config/plant/uarm.yaml; on the real arm the
                                     # measured friction)

plant:
  ros__parameters:
    rate_hz: 1000.0                  # simulation step dt = 1 ms
    q0_deg: [0.0]                    # start stretched along +x (one value: every joint)
    encoder_seed: -1
    publish_true_state: true
    max_catchup_steps: 10
    actuation_timeout_cycles: 100    # no actuation for 100 ms: every brake, no torque
    lockstep_resend_s: 1.0

# Servo rates: 1 kHz, each servo node cycling on the arrival of its input (trigger: input;
# timer: every node on its own timer at rate_hz, Chimera's independent frequencies).
# Measured: README, "Rates" (bench/bench_graph.py).
encoder:
  ros__parameters:
    rate_hz: 1000.0                  # the plant's sample rate (the issue: at least 500 Hz)
    trigger: input                   # cycle on each counts sample
    cutoff_hz: 20.0                  # velocity low-pass filter (section 4.8.1; our choice)
    counts_per_rev: 4096             # HEDS 5540 x4 decoding

actuator:
  ros__parameters:
    rate_hz: 1000.0                  # as the controller's: each command written once
    trigger: input                   # write each command as it arrives
    torque_limit: [15.0]             # N m at joint 1: 0.25 N m stall x 60:1 (an assumption)
    watchdog_cycles: 50              # brakes on, torque off after 50 commands missed (50 ms)

trajectory:
  ros__parameters:
    rate_hz: 100.0
    profile: quintic                 # setpoint | linear | cubic | quintic
    controlled: [1]                  # held where they are until a goal moves them

controller:
  ros__parameters:
    rate_hz: 1000.0                  # the issue: at least 500 Hz; lock decisions at this rate
    trigger: input                   # one cycle per joint state
    gains: config/gains/table4_11.yaml   # Example 4.3's VSC gains (P1, P2, A)
    pid_gains: ""                    # "" = kp 100, kd 20, ki 0 for A, P, AP (our choice)
    chain: [vsc, "torque_limiter(limit=15.0)"]  # the law (vsc | pid | a plug-in), then the
                                     # elements after it; torque_limiter's limit in N m
    du: [1.0]                        # estimated model arm.scaled(du) (B.1)
    counts_per_rev: 4096             # the encoders' (final errors in counts)
    lock_tol_deg: 0.0439453125       # half an encoder count (360/4096/2)
    rest_tol_deg: 0.087890625        # goals are judged within one count of their targets
    rest_velocity_deg_s: 1.0         # at rest below this speed ...
    rest_hold_s: 0.1                 # ... for this long (encoders: count / speed between counts)
    settle_s: 0.3                    # ptp: judged 0.3 s after every joint reached (App. B)
    ptp_timeout_s: 60.0              # ptp fails when a joint has not reached by then
    lock_timeout_s: 0.5              # a plan step's passive joint is braked where it is
                                     # this long after its reference ended ...
    move_lock_timeout_s: 2.0         # ... a move's (the breakaway integral needs 0.3-1 s)
    rest_timeout_s: 2.0
    slip_threshold_deg: 0.171887338539  # 0.003 rad, about two encoder counts
    on_slip: report                  # report | fail
    brake_share: 0.95                # torques scaled so no engaged brake holds more than 95 %
                                     # of the preset's (5.65 N m); 0: no limit
    stale_cycles: 25                 # a joint state older than 25 periods (25 ms) holds the arm
    max_gap_s: 2.0                   # the node itself stalled longer: the goal fails, arm held

sequencer:
  ros__parameters:
    rate_hz: 50.0                    # the executor's fixed cycle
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
    servo_nodes: [plant, encoder, actuator]   # watched the same way once seen
    hold_when_idle: true             # lockstep: the run waits while nothing is to do
    definitions: [config/commands/examples.def]  # composite commands; set again to reload

# Not started by default (bringup --nodes ...,markers, or python -m uarm_ros.markers in a
# process of its own): in one process its cycle takes the servo nodes' executor for about
# 2 ms every 100 ms while the arm moves (bench/bench_markers.py, README).
markers:
  ros__parameters:
    rate_hz: 10.0                    # /uarm/markers and /uarm/tip_pose
    frame_id: base_link              # the URDF's root link
    trace_s: 10.0                    # seconds of tip trace
    stale_s: 0.5                     # older joint states are drawn grey

bringup:
  ros__parameters:
    nodes: [plant, encoder, actuator, trajectory, controller, sequencer]
