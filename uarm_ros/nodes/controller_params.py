"""The controller node's parameters (:class:`~uarm_ros.nodes.controller_node.ControllerNode`):
their table, and what the node makes of their values (the gains table, the rest criterion,
the brake limit), apart from the node so that the node stays a thin shell."""

from __future__ import annotations

import math
from typing import Any

from uarm_ros.control.brake_limit import HOLD_SHARE, BrakeLimit
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainsTable
from uarm_ros.control.goals import ENCODER_COUNTS, RestCriterion
from uarm_ros.nodes.common import arm_spec, load_plant_config, plant_spec, roles_spec
from uarm_ros.nodes.param_file import ConfigError, resolve_path
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec, trigger_spec
from uarm_ros.simulation.run import plant_brake_torque

REST = RestCriterion.for_sensor("encoder", counts_per_rev=ENCODER_COUNTS)
"""The rest criterion's defaults on the encoders' joint states (its one factory)."""


def gains_table(values: dict[str, Any]) -> GainsTable:
    """The gains of the ``gains`` and ``pid_gains`` files; ConfigError naming the parameter."""
    paths = []
    for name in ("gains", "pid_gains"):
        try:
            paths.append(str(resolve_path(values[name])) if values[name] else "")
        except ConfigError as exc:
            raise ConfigError(f"{name}: {exc}") from None
    try:
        return GainsTable.from_files(*paths)
    except GainsError as exc:
        raise ConfigError(f"gains: {exc}") from None


def criterion(v: dict[str, Any]) -> RestCriterion:
    """The rest criterion of the parameters (the joint states are the encoders' readings:
    at rest also when no angle moved by more than one count)."""
    lock = math.radians(v["lock_tol_deg"])
    return RestCriterion(lock_tol=lock, tol=max(lock, math.radians(v["rest_tol_deg"])),
                         velocity=math.radians(v["rest_velocity_deg_s"]), hold=v["rest_hold_s"],
                         resolution=2 * math.pi / v["counts_per_rev"], settle=v["settle_s"],
                         lock_timeout=v["lock_timeout_s"], rest_timeout=v["rest_timeout_s"],
                         move_lock_timeout=v["move_lock_timeout_s"],
                         strict=v["settle_strict"])


def brake_limit(v: dict[str, Any], held: BrakeLimit | None) -> BrakeLimit | None:
    """The brake limit of ``preset`` and ``brake_share`` (None: the preset's brakes hold
    anything, or the share is 0); ``held`` is kept, with its counts, when they did not change."""
    torque = plant_brake_torque(load_plant_config(v["preset"]))
    if torque is None or v["brake_share"] == 0:
        return None
    if held is not None and (held.capacity, held.share) == (torque, v["brake_share"]):
        return held
    return BrakeLimit(torque, v["brake_share"])


CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    rate_spec(1000.0), trigger_spec(), arm_spec(), roles_spec(),
    ParamSpec("gains", "config/gains/table4_11.yaml", "gains file (config/gains/*.yaml): "
              "VSC entries per strategy (P1, P2, ... per P phase), Table 4.11 by default"),
    ParamSpec("pid_gains", "", "PID gains file ('' = kp 100, kd 20, ki 0 for A, P and AP, "
              "our choice)"),
    ParamSpec("chain", ("vsc", "torque_limiter"), "the control law (vsc, pid or a plug-in), "
              "then the elements after it, each name or name(key=value, ...), e.g. "
              "torque_limiter(limit=15) (N m); a change applies at the next cycle"),
    ParamSpec("du", (1.0,), "the estimated model is arm.scaled(du) (B.1): one factor or "
              "four (m, l, lc, I)", check=positive),
    ParamSpec("counts_per_rev", ENCODER_COUNTS, "encoder counts per turn (errors in counts)",
              lo=1),
    ParamSpec("lock_tol_deg", math.degrees(REST.lock_tol), "lock criterion |q^d - q| <= "
              "tol on the measured (encoder) angles; default half an encoder count", "deg",
              check=positive),
    ParamSpec("rest_tol_deg", math.degrees(REST.band), "goals are judged with every joint "
              "this close to its target (at least lock_tol_deg; one count: an angle between "
              "two counts reads up to a count low)", "deg", check=positive),
    ParamSpec("rest_velocity_deg_s", math.degrees(REST.velocity), "at rest when every joint "
              "is slower ...", "deg/s", check=positive),
    ParamSpec("rest_hold_s", REST.hold, "... for this long (0.1 s with the encoders' "
              "filter: no joint creeping faster than 0.74 deg/s is at rest)", "s", lo=0.0),
    ParamSpec("settle_s", REST.settle, "ptp and Cartesian set-point goals are judged this "
              "long after every joint reached (Appendix B)", "s", lo=0.0),
    ParamSpec("settle_strict", REST.strict, "true: a joint outside its band at the end of "
              "the settle window settles the goal outside at once (Appendix B's judgement); "
              "false: a controlled joint has until rest_timeout_s to come back (the "
              "breakaway integral against dry friction)"),
    ParamSpec("ptp_timeout_s", 60.0, "a ptp goal fails when not every joint reached its "
              "set-point this long after its start", "s", check=positive),
    ParamSpec("lock_timeout_s", REST.lock_timeout, "a plan step: lock a passive joint "
              "where it is this long after its reference ended", "s", check=positive),
    ParamSpec("move_lock_timeout_s", REST.move_lock_timeout, "... a move (RestCriterion "
              "says why the two differ)", "s", check=positive),
    ParamSpec("rest_timeout_s", REST.rest_timeout, "goals wait this long for rest once "
              "judged (then settled outside, or failed: not at rest)", "s", check=positive),
    ParamSpec("slip_threshold_deg", math.degrees(0.003), "a braked joint moving this far "
              "from where its brake engaged has slipped", "deg", check=positive),
    ParamSpec("on_slip", "report", "a slip is reported, or fails the goal",
              choices=("report", "fail")),
    plant_spec(),
    ParamSpec("brake_share", HOLD_SHARE, "every cycle the torques are scaled so that no "
              "engaged brake must hold more than this share of the preset's brake torque "
              "(the uarm preset's FB-22: 5.65 N m); 0: no limit", lo=0.0, hi=1.0),
    ParamSpec("stale_cycles", 25, "the joint state is stale when older than this many "
              "control periods (25 ms at 1 kHz, half the actuator's watchdog; one process "
              "per node on a loaded machine delivers states 6-7 ms late now and then, and a "
              "process joining the graph can stall a node about 333 ms (README, 'A process "
              "joining or leaving': raise it to 500 there); keep it above the encoder's "
              "period over the controller's)", lo=2),
    ParamSpec("max_gap_s", 2.0, "a cycle that comes more than this after the previous one "
              "(the controller itself stood still: a frozen process, a stalled host; the "
              "actuator's watchdog braked the arm meanwhile, and the sequencer may have "
              "given the goal up) fails the running goal and holds the arm where it is; "
              "keep it below the sequencer's controller_timeout_s (3 s) and above the 1 s "
              "a dead peer's shared-memory port can block a publisher of this node",
              "s", check=positive),
)
