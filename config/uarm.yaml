# The UARM graph's parameters, one section per node, in the ROS 2 parameter file format
# (what `--ros-args --params-file` reads). Read by `python -m uarm_ros.bringup` and by every
# `python -m uarm_ros.<node>` (uarm_ros.nodes.config): a node takes the `/**` values of the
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
    rate_hz: 500.0                   # equal to the controller's (lockstep stamps)
    torque_limit: [15.0]             # N m at joint 1: 0.25 N m stall x 60:1 (an assumption)
    watchdog_timeout_s: 0.05         # brakes on, torque off after 50 ms without a command

trajectory:
  ros__parameters:
    rate_hz: 100.0
    profile: quintic                 # setpoint | linear | cubic | quintic
    controlled: [1]                  # held where they are until a goal moves them

controller:
  ros__parameters:
    rate_hz: 500.0                   # the issue: at least 500 Hz

sequencer:
  ros__parameters:
    rate_hz: 50.0

bringup:
  ros__parameters:
    nodes: [plant, encoder, actuator, trajectory, controller, sequencer]
