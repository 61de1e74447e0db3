"""Topic names, message types and the meaning of every field: the graph's public interfaces.

Pure Python (no ROS import): the core, the nodes, the tools and users' scripts read the
same table. Units are SI and radians on every topic; joints are named ``joint1..jointN``
(1-based, base to tip) and array index ``i`` of a per-joint array is joint ``i + 1``.

QoS kinds (profiles in :mod:`uarm_msgs_py.qos`):

- ``state``: a state variable of Chimera's table (section 4.8.2): the latest value wins.
  Reliable, keep-last 1, volatile.
- ``command``: every message counts, none lost, never replayed to a late joiner.
  Reliable, keep-all, volatile.
- ``status``: every event counts; a late monitor sees the recent ones.
  Reliable, keep-last 1000, transient-local.
- ``latched``: a slowly changing state a late joiner needs at once.
  Reliable, keep-last 1, transient-local.
- ``clock``: ``/clock`` in simulated time, matching rclpy's own time source.
- ``lockstep``: the lockstep protocol's acknowledgements: none lost, never replayed.
  Reliable, keep-last 100, transient-local.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

# ---------------------------------------------------------------- fixed (issue 4)
JOINT_STATES = "/uarm/joint_states"
SEQUENCER_COMMAND = "/uarm/sequencer/command"
SEQUENCER_STATUS = "/uarm/sequencer/status"
# ---------------------------------------------------------------- internal
ENCODER_COUNTS = "/uarm/plant/encoder_counts"
TRUE_STATE = "/uarm/plant/true_state"
CONTROLLER_ACTUATION = "/uarm/controller/actuation"
ACTUATOR_ACTUATION = "/uarm/actuator/actuation"
REFERENCE = "/uarm/trajectory/reference"
COUPLING = "/uarm/controller/coupling"
MODE_REQUEST = "/uarm/controller/mode_request"
MODE = "/uarm/controller/mode"
ROBOT_DESCRIPTION = "/uarm/robot_description"
TRAJECTORY_GOAL = "/uarm/trajectory/goal"
TRAJECTORY_STATUS = "/uarm/trajectory/status"
ACTUATOR_STATUS = "/uarm/actuator/status"
CONTROLLER_GOAL = "/uarm/controller/goal"
CONTROLLER_STATUS = "/uarm/controller/status"
CONTROLLER_GAINS = "/uarm/controller/gains"
DIAGNOSTICS = "/uarm/diagnostics"
MARKERS = "/uarm/markers"
TIP_POSE = "/uarm/tip_pose"
PLANT_RESET = "/uarm/plant/reset"
PLANT_STATUS = "/uarm/plant/status"
CLOCK = "/clock"
# ---------------------------------------------------------------- lockstep protocol
# (uarm_ros.lockstep; outside /uarm so that recording /uarm/* leaves them out)
LOCKSTEP_JOIN = "/lockstep/join"
LOCKSTEP_EPOCH = "/lockstep/epoch"
LOCKSTEP_DONE = "/lockstep/done"
LOCKSTEP_TICK = "/lockstep/tick"

NAMESPACE = "/uarm"
FRAME_ID = "base_link"
"""The frame of every pose on the graph: the arm's base (the root link of the URDF on
``/uarm/robot_description``), x along the arm at q = 0, y up in its plane, z out of it."""
COUPLING_NAME = "rho_tau"
CARTESIAN_NAMES = ("x", "y")


@cache
def joint_names(n: int) -> tuple[str, ...]:
    """``("joint1", ..., "jointN")``: the names on every per-joint message."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n: {n!r}; the number of joints must be an integer >= 1")
    return tuple(f"joint{i}" for i in range(1, n + 1))


def joint_name(index: int) -> str:
    """The name of the 0-based joint ``index`` (``0 -> "joint1"``)."""
    return f"joint{index + 1}"


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the graph: its name, type, QoS kind, who talks, and what each field means."""

    name: str
    msgtype: str
    qos: str
    publisher: str
    subscribers: str
    layout: str

    def row(self) -> str:
        """One row of the Markdown topic table."""
        return (f"| `{self.name}` | `{self.msgtype}` | {self.qos} | {self.publisher} "
                f"| {self.subscribers} | {self.layout} |")


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(JOINT_STATES, "sensor_msgs/msg/JointState", "state", "encoder",
              "controller, trajectory, sequencer, users",
              "name `joint1..jointN`; position[i] rad; velocity[i] rad/s (differentiated and "
              "low-pass filtered, section 4.8.1); effort[i] N m, the torque applied (0 for "
              "passive joints); header.stamp = sample time of the counts"),
    TopicSpec(SEQUENCER_COMMAND, "std_msgs/msg/String", "command", "users, `send`",
              "sequencer", "data = one command text of the command language"),
    TopicSpec(SEQUENCER_STATUS, "std_msgs/msg/String", "status", "sequencer",
              "users, `send`",
              'data = one JSON object `{"id", "command", "state", "message", "task"?}` '
              "(uarm_msgs_py.status)"),
    TopicSpec(ENCODER_COUNTS, "sensor_msgs/msg/JointState", "state", "plant", "encoder",
              "name `joint1..jointN`; position[i] = encoder count of joint i+1 (an integer "
              "stored as float64; 4096 counts/rev, 0 at q = 0); effort[i] N m = the torque "
              "the motors applied over the last step, as the amplifiers report it (0 for "
              "passive joints; may be empty); velocity empty; header.stamp = sample time"),
    TopicSpec(TRUE_STATE, "sensor_msgs/msg/JointState", "state", "plant",
              "diagnostics and bags only (never control)",
              "name `joint1..jointN`; position[i] rad; velocity[i] rad/s; effort[i] N m, the "
              "torque the plant applied (after saturation and power cut)"),
    TopicSpec(CONTROLLER_ACTUATION, "sensor_msgs/msg/JointState", "state", "controller",
              "actuator",
              "name `joint1..jointN`; effort[i] = motor torque command N m (0 for passive "
              "joints); position[i] = brake command, 1.0 engage / 0.0 release (0.0 for joints "
              "without a brake) -- NOT an angle; velocity empty; header.stamp = stamp of the "
              "joint state it was computed from (sense-to-actuate latency)"),
    TopicSpec(ACTUATOR_ACTUATION, "sensor_msgs/msg/JointState", "state", "actuator", "plant",
              "as `/uarm/controller/actuation`, after the torque limiter and the watchdog"),
    TopicSpec(REFERENCE, "trajectory_msgs/msg/JointTrajectory", "state", "trajectory",
              "controller",
              "joint_names = the controlled coordinates, `jointK` or `x`/`y` (tip, Cartesian "
              "control); one point: positions (rad or m), velocities (rad/s or m/s), "
              "accelerations (rad/s^2 or m/s^2), time_from_start 0; header.stamp = the time "
              "the reference is for"),
    TopicSpec(COUPLING, "sensor_msgs/msg/JointState", "state", "controller", "bags, users",
              "name [`rho_tau`]; position[0] = torque coupling index (3.37) of the current "
              "motion, dimensionless (NaN in an A motion) -- a stamped scalar, NOT an angle"),
    TopicSpec(MODE_REQUEST, "std_msgs/msg/String", "command", "sequencer",
              "controller, trajectory",
              "data = JSON mode (uarm_msgs_py.mode.Mode): the motion to run next"),
    TopicSpec(MODE, "std_msgs/msg/String", "latched", "controller",
              "sequencer, trajectory, bags",
              'data = JSON mode `{"controller", "params", "elements", "strategy", "controlled", '
              '"locked", "trajectory"}` (1-based joints): the chain and the motion running now'),
    TopicSpec(CONTROLLER_GOAL, "std_msgs/msg/String", "command", "sequencer", "controller",
              "data = JSON controller goal (uarm_msgs_py.controller_msgs.ControllerGoal): ptp "
              "(target rad, sequence), follow (controlled joints, the trajectory goal they "
              "follow), cartesian, cancel, hold, gains"),
    TopicSpec(CONTROLLER_STATUS, "std_msgs/msg/String", "status", "controller", "sequencer",
              'data = JSON `{"id", "kind", "state": running/succeeded/failed, "message", "t", '
              '"reach_times", "errors", "slipped"}` (uarm_msgs_py.controller_msgs.ControllerStatus)'),
    TopicSpec(CONTROLLER_GAINS, "std_msgs/msg/String", "latched", "controller",
              "sequencer, users, bags",
              'data = JSON `{"vsc": {strategy: {gamma, p, eps}}, "pid": {strategy: {kp, kd, '
              'ki}}, "source"}`: the gains in use (uarm_msgs_py.controller_msgs)'),
    TopicSpec(ROBOT_DESCRIPTION, "std_msgs/msg/String", "latched", "plant (or bringup)",
              "`bag plot`, users", "data = the arm as URDF (Arm.to_urdf())"),
    TopicSpec(TRAJECTORY_GOAL, "std_msgs/msg/String", "command", "sequencer", "trajectory",
              "data = JSON goal (uarm_msgs_py.trajectory_goal.Goal): coordinates, target (rad or m), "
              "duration s, profile, optional start and via points"),
    TopicSpec(TRAJECTORY_STATUS, "std_msgs/msg/String", "status", "trajectory", "sequencer",
              'data = JSON `{"id", "state": running/finished/replaced/rejected, "message", '
              '"names", "t_end"}` (uarm_msgs_py.trajectory_goal.GoalStatus)'),
    TopicSpec(ACTUATOR_STATUS, "std_msgs/msg/String", "latched", "actuator",
              "sequencer, users, bags",
              'data = JSON `{"watchdog": ok/tripped/stopped, "limited": [joints], "limited_cycles", '
              '"ignored_cycles", "message"}` on every change (uarm_ros.nodes.actuator_node)'),
    TopicSpec(PLANT_RESET, "std_msgs/msg/String", "command", "sequencer (reset(...)), users",
              "plant (simulation only)",
              'data = JSON `{"id", "q": [rad, ...]}`: put the simulated arm at q, at rest, every '
              "brake engaged (uarm_msgs_py.plant_msgs)"),
    TopicSpec(PLANT_STATUS, "std_msgs/msg/String", "status", "plant", "sequencer, users",
              'data = JSON `{"id", "state": succeeded/failed, "message", "t"}`: the answer to a '
              "reset request (uarm_msgs_py.plant_msgs)"),
    TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "state", "every node (1 Hz)",
              "bench, users; the sequencer (the controller's heartbeat)",
              "one DiagnosticStatus per node: name = node, values rate_hz, achieved_hz, "
              "cycle_us_p50, cycle_us_p99, cycles, late, lockstep, driver (timer, input, "
              "lockstep, lockstep master), faults (exceptions contained) and node-specific "
              "keys"),
    TopicSpec(MARKERS, "visualization_msgs/msg/MarkerArray", "latched", "markers",
              "RViz2, Foxglove, users",
              "the whole scene in every message, frame `base_link` (m), stamped with the joint "
              "state shown: namespaces `links` (one CYLINDER per link in its pose), `joints` "
              "(SPHERE_LIST, colour by role and brake: blue active, orange passive free, red "
              "passive locked, grey unknown), `ghost` (LINE_STRIP, the reference as an arm), "
              "`trace` (LINE_STRIP, the tip's recent path), `obstacles` (LINE_LIST, the "
              "polygons' edges), `tip` (SPHERE), `base` (CUBE), `caption` (TEXT_VIEW_FACING: "
              "phase, time, staleness)"),
    TopicSpec(TIP_POSE, "geometry_msgs/msg/PoseStamped", "state", "markers", "users",
              "frame `base_link`: position = the tip (x, y, 0) m, orientation = the last "
              "link's heading, a rotation about z by q1 + ... + qN; stamped with the joint "
              "state it comes from"),
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", "clock", "plant (--lockstep)",
              "every node (use_sim_time)", "clock = simulated time"),
    TopicSpec(LOCKSTEP_JOIN, "std_msgs/msg/String", "latched", "every lockstep node", "plant",
              "data = JSON join/leave request (uarm_ros.lockstep.Join)"),
    TopicSpec(LOCKSTEP_EPOCH, "std_msgs/msg/String", "latched", "plant", "every lockstep node",
              "data = JSON roster, periods, event counts (uarm_ros.lockstep.Epoch)"),
    TopicSpec(LOCKSTEP_DONE, "std_msgs/msg/String", "lockstep", "every lockstep node", "plant",
              "data = JSON tick done / epoch acknowledged (uarm_ros.lockstep.Done)"),
    TopicSpec(LOCKSTEP_TICK, "rosgraph_msgs/msg/Clock", "command", "plant",
              "lockstep nodes without a per-tick input",
              "clock = t_k of a tick at which such a node is due (uarm_ros.lockstep)"),
)

_BY_NAME = {t.name: t for t in TOPICS}


def topic(name: str) -> TopicSpec:
    """The spec of a topic of the graph, by name."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"{name!r} is not a topic of the graph; known: {sorted(_BY_NAME)}") from None


def topic_table_markdown() -> str:
    """The topic table for the README."""
    head = ("| topic | type | QoS | publisher | subscribers | fields and units |\n"
            "|---|---|---|---|---|---|")
    return "\n".join([head, *(t.row() for t in TOPICS)])
