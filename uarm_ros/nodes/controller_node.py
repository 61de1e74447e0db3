"""The ``controller`` node: the controller module of Figures 4.20-4.21 (section 4.8.2).

Every cycle (``rate_hz``, 1 kHz) it reads the measured joint state and the trajectory
node's reference, runs the control objects of the core -- feedback linearisation of the
current motion (strategy A, P or AP, Table 4.1) on the estimated model ``arm.scaled(du)``
(B.1), the VSC (4.38)-(4.41) or PID (4.9) outer loop, the torque limiter -- and publishes
the actuation (motor torques and brake commands) and the torque coupling index rho_tau
(3.37) of the current motion. What it runs is chosen at run time by goals and mode
requests (:mod:`uarm_msgs_py.controller_msgs`, :mod:`uarm_msgs_py.mode`), applied at the start
of the next cycle, so the switch costs no cycle (:meth:`JointController.switch`).

What it does (one *task* at a time; a new goal replaces the running one, which fails
"replaced by goal N")

- *rest* (at start, after a goal, after ``cancel``): every passive joint the motion keeps
  locked braked, the controlled joints held where they were when the rest began (the A
  motion of the active joints unless a mode request chose another motion).
- ``ptp``: the sequential point-to-point runner of the core
  (:class:`~uarm_ros.control.PointToPoint`: P...P-(AP)-A with the optimal sequence or the
  one given), at this node's own rate: the lock decisions are taken every control cycle
  on the measured angles with the criterion |q^d - q| <= ``lock_tol_deg`` (default half an
  encoder count). Its phases, locks, reaches and slips are ``running`` statuses; it
  succeeds ``settle_s`` after every joint reached (Appendix B runs 0.3 s more), with the
  reach times (from the goal's start) and the final errors, and then goes on holding; it
  fails when that has not happened within ``ptp_timeout_s`` (a joint stalled short of its
  set-point: dry friction can hold one a count or two away).
- ``follow``: the motion of the goal (its controlled joints; every other passive joint
  braked) tracks the trajectory node's reference of those joints from the cycle at which
  that node started the goal's trajectory goal (until then, and whenever the reference
  does not name the controlled joints, they are held where they were). Between two
  reference samples the reference is extrapolated with its velocity and acceleration
  (second-order hold). When the trajectory goal has finished: each unlocked passive joint
  is locked at the first cycle its error is within ``lock_tol_deg`` (after
  ``lock_timeout_s`` it is locked where it is, reported), then the active joints are held
  by the A motion at their target (or where they are); the goal succeeds once every joint
  is slower than ``rest_velocity_deg_s`` and the held targets are within ``rest_tol_deg``
  (one count: the encoder reads an angle between two counts up to a count low),
  for 20 ms. ``rest_timeout_s`` after the hold began it succeeds anyway when the held
  targets are within the tolerance (the active joints hunting between two encoder counts,
  said in the message) and fails otherwise; it fails too when the trajectory node rejects
  or replaces the trajectory goal, or does not start or finish it in time.
- ``cartesian`` (section 4.7): the tip coordinate tracks the trajectory node's tip
  reference (set-point form; succeeds ``settle_s`` after that reference ends) or a
  sinusoid of its own (Example 4.5; succeeds at the end of ``duration``); the result gives
  the final and largest tracking errors; then rest.
- ``cancel``: the goal named stops (failed "cancelled"); rest with every brake engaged.
- ``hold`` (``abort()``): the running goal fails; every brake engaged, zero torque (the
  safe state, as the actuator's watchdog's) until the next goal.
- ``gains``: one entry of the gains table replaced (used from the next motion on);
  published on the latched ``/uarm/controller/gains``.

Mode requests: ``controller`` (vsc | pid) switches the control object, at once for the
running follow/rest motion and for every later motion; ``controlled``/``locked`` (and
``strategy``, which must agree) make a new rest motion (the running goal is replaced);
``trajectory`` is the trajectory node's (echoed here). The motion running now is published
on the latched ``/uarm/controller/mode`` on every change. A request with an ``id`` gets a
status of kind ``mode``.

Safety: an active joint measured outside its joint limits (the UARM's hardware cuts the
motor's power there, section 4.8.1) fails the running goal and commands the safe state; so
does a refused motion (controllability, a singular matrix, a non-finite torque). A slip (a
braked joint moving more than ``slip_threshold_deg`` from where its brake engaged) is
reported in the goal's status (``on_slip = fail``: it fails the goal).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from uarm_msgs_py.controller_msgs import (
    ControllerGoal,
    ControllerStatus,
    gains_table_to_json,
    parse_controller_goal,
)
from uarm_msgs_py.convert import (
    JointStateArrays,
    ReferenceArrays,
    actuation_to_msg,
    coupling_to_msg,
    msg_to_joint_state,
    msg_to_reference,
)
from uarm_msgs_py.mode import CONTROLLERS, Mode, parse_mode
from uarm_msgs_py.names import (
    CONTROLLER_ACTUATION,
    CONTROLLER_GAINS,
    CONTROLLER_GOAL,
    CONTROLLER_STATUS,
    COUPLING,
    JOINT_STATES,
    MODE,
    MODE_REQUEST,
    REFERENCE,
    TRAJECTORY_STATUS,
)
from uarm_msgs_py.trajectory_goal import parse_goal_status
from uarm_ros.analysis.controllability import NotControllableError
from uarm_ros.control import (
    CartesianController,
    ControlError,
    GainsError,
    JointController,
    LockCriterion,
    PointToPoint,
    PTPEventKind,
    PTPStatus,
    Reference,
    SequenceError,
    SetPoint,
    Sinusoid,
    TorqueLimiter,
    Trajectory,
    VariableStructureController,
)
from uarm_ros.control.gains import VSCGains
from uarm_ros.control.motions import GainsTable, cartesian_motion
from uarm_ros.model import Arm, JointRolesError, Motion
from uarm_ros.nodes.base import Tick, UarmNode, ns_to_stamp
from uarm_ros.nodes.common import arm_spec, load_arm, load_roles, per_joint, roles_spec
from uarm_ros.nodes.param_file import ConfigError, resolve_path
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec, trigger_spec
from uarm_ros.units import rad_to_deg

Array = NDArray[np.float64]
_NS = 1_000_000_000
HALF_COUNT_DEG = 360.0 / 4096 / 2
"""Half a count of the UARM's 4096-count encoders, in degrees: the default lock tolerance."""
REST_HOLD_S = 0.02
"""s the rest criterion must hold before a follow goal succeeds."""
MAX_EXTRAPOLATION_S = 0.05
"""The reference is extrapolated at most this long past its stamp (then held)."""
REFUSALS = (ControlError, NotControllableError, GainsError, SequenceError, JointRolesError,
            ValueError)


def _deg(q: Any) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in np.atleast_1d(rad_to_deg(np.asarray(q)))) + "] deg"


class _Command:
    """One cycle's output."""

    __slots__ = ("tau", "brakes", "rho")

    def __init__(self, tau: Array, brakes: NDArray[np.bool_], rho: float) -> None:
        self.tau, self.brakes, self.rho = tau, brakes, rho


# ---------------------------------------------------------------- tasks
class _Task:
    """What the controller does now. ``goal`` is None for rest and safe states."""

    name = "task"

    def __init__(self, node: ControllerNode, goal: ControllerGoal | None) -> None:
        self.node = node
        self.goal = goal
        self.active = goal is not None     # the goal has not ended yet

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        raise NotImplementedError

    def on_trajectory_status(self, tid: int, state: str, message: str, t_end: float | None
                             ) -> None:
        """A status of the trajectory node about its goal ``tid``."""

    def motion_mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        """(strategy, controlled, locked) for the mode topic."""
        return None, None, None

    def start_message(self) -> str:
        return f"{self.name} started"


class _Safe(_Task):
    """Every brake engaged, zero torque."""

    name = "safe"

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        n = self.node
        return _Command(n.zero_tau, n.all_brakes, math.nan)

    def motion_mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        return None, (), self.node.roles.passive


class _Joint(_Task):
    """A motion of the joint controller following a reference (rest and follow)."""

    def __init__(self, node: ControllerNode, goal: ControllerGoal | None, motion: Motion,
                 q: Array) -> None:
        super().__init__(node, goal)
        node.install(motion, q)             # raises when refused: the caller reports it
        self.motion = motion
        self.c = np.asarray(motion.controlled, dtype=np.intp)
        self.hold_ref = SetPoint(q[self.c])
        self.brakes = node.brakes_for(motion.locked)
        node.slips.restart(self.brakes, q)

    def motion_mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        m = self.motion
        return m.strategy.value, m.controlled, m.locked

    def reference(self, t: float) -> Reference:
        return self.hold_ref.sample(t)

    def compute(self, t: float, q: Array, qd: Array) -> _Command:
        out = self.node.ctl_compute(t, q, qd, self.reference(t))
        return _Command(out.tau, self.brakes, out.rho_tau)


class _Rest(_Joint):
    name = "rest"

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        return self.compute(t, q, qd)


class _Follow(_Joint):
    """A follow goal: wait, move along the reference, lock, hold, rest (module docstring)."""

    name = "follow"

    def __init__(self, node: ControllerNode, goal: ControllerGoal, motion: Motion, q: Array,
                 t: float) -> None:
        super().__init__(node, goal, motion, q)
        self.t0 = t
        self.tid = goal.trajectory_goal
        self.follow_from_ns: int | None = None if self.tid is not None else -1
        self.finished_at: float | None = None
        self.t_end: float | None = None
        self.targets: dict[int, float] = {}
        if goal.target:
            if len(goal.target) != len(self.c):
                raise ValueError(f"target: {len(goal.target)} values for the controlled joints "
                                 f"{motion.controlled_joints}")
            self.targets = {int(j): float(v) for j, v in zip(self.c, goal.target, strict=True)}
        self.pending = list(motion.unlocked)
        self.hold_since: float | None = None
        self.rest_since: float | None = None
        self.names = tuple(f"joint{j + 1}" for j in motion.controlled)
        self._order: NDArray[np.intp] | None = None
        self._order_names: tuple[str, ...] = ()
        self.reach: dict[int, float] = {}

    def on_trajectory_status(self, tid: int, state: str, message: str, t_end: float | None
                             ) -> None:
        if tid != self.tid or not self.active:
            return
        if state == "running" and self.follow_from_ns is None:
            self.t_end = t_end if t_end is not None else self.node.now
            start = self.t_end - (self.goal.duration if self.goal else 0.0)
            self.follow_from_ns = round(start * _NS) - 1000
        elif state == "finished":
            if self.follow_from_ns is None:
                self.follow_from_ns = -1
            self.finished_at = self.node.now
        elif state in ("rejected", "replaced"):
            self.node.fail_task(f"the trajectory node {state} trajectory goal {tid}: {message}")

    def reference(self, t: float) -> Reference:
        if self.hold_since is not None or self.follow_from_ns is None:
            return self.hold_ref.sample(t)
        ref = self.node.reference.value
        if ref is None or ref.names != self.names and not self._reorder(ref.names):
            return self.hold_ref.sample(t)
        if round(ref.t * _NS) < self.follow_from_ns:
            return self.hold_ref.sample(t)
        return _extrapolate(ref, t, self._order if ref.names != self.names else None)

    def _reorder(self, names: tuple[str, ...]) -> bool:
        if names == self._order_names:
            return self._order is not None
        self._order_names = names
        try:
            self._order = np.array([names.index(x) for x in self.names], dtype=np.intp) \
                if len(names) == len(self.names) else None
        except ValueError:
            self._order = None
        return self._order is not None

    def start_message(self) -> str:
        what = (f"trajectory goal {self.tid}" if self.tid is not None
                else "the reference of its joints")
        return f"{self.motion.describe()} follows {what}"

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        if self.active:
            if self.finished_at is not None:
                self._settle(t, q, qd)
            elif self.tid is not None:
                _check_trajectory(self.node, self.tid, self.t0, self.t_end, t)
            if self.node.task is not self:      # it failed: the next task computes the cycle
                return self.node.task.cycle(t, q, qd)  # type: ignore[union-attr]
        return self.compute(t, q, qd)

    def _settle(self, t: float, q: Array, qd: Array) -> None:
        node = self.node
        assert self.finished_at is not None and self.goal is not None
        if not self.targets:          # no target given: where the reference ended
            self.targets = {int(j): float(v) for j, v in zip(self.c, self.reference(t).q,
                                                                strict=True)}
        tol = node.tol
        if self.pending:
            late = t >= self.finished_at + node.p.lock_timeout_s - 1e-12
            newly = [j for j in self.pending if late or abs(self.targets[j] - q[j]) <= tol]
            if not newly:
                return
            for j in newly:
                self.pending.remove(j)
                e = self.targets[j] - q[j]
                self.reach[j + 1] = t - self.t0
                if abs(e) <= tol:
                    node.progress(f"joint {j + 1} locked: error {math.degrees(e):+.4f} deg")
                else:
                    node.progress(f"joint {j + 1} locked where it is {node.p.lock_timeout_s:g} s "
                                  f"after its reference ended: error {math.degrees(e):+.4f} deg "
                                  f"(tolerance {math.degrees(tol):.4f} deg)")
            self._rest_motion(t, q)
            return
        if self.hold_since is None:
            self._rest_motion(t, q)
            return
        held = [int(j) for j in self.c if int(j) in self.targets]
        rtol = node.rest_tol
        ok = bool(np.all(np.abs(qd) <= node.rest_velocity)) and all(
            abs(self.targets[j] - q[j]) <= rtol for j in held)
        if ok:
            if self.rest_since is None:
                self.rest_since = t
            if t - self.rest_since >= REST_HOLD_S - 1e-12:
                for j in held:
                    self.reach.setdefault(j + 1, self.rest_since - self.t0)
                errors = {j + 1: self.targets[j] - float(q[j]) for j in self.targets}
                node.finish(f"at rest: errors {_errors_deg(errors)}", reach=self.reach,
                            errors=errors)
        else:
            self.rest_since = None
            if t >= self.hold_since + node.p.rest_timeout_s - 1e-12:
                err = {j + 1: self.targets[j] - float(q[j]) for j in self.targets}
                speed = math.degrees(float(np.max(np.abs(qd))))
                why = (f"errors {_errors_deg(err)}, largest speed {speed:.3f} deg/s (tolerance "
                       f"{math.degrees(rtol):.4f} deg, {math.degrees(node.rest_velocity):.3f} "
                       "deg/s)")
                if all(abs(self.targets[j] - q[j]) <= rtol for j in held):
                    # at the targets, hunting between encoder counts: done, and said so
                    for j in held:
                        self.reach.setdefault(j + 1, t - self.t0)
                    node.finish(f"at its target but not at rest {node.p.rest_timeout_s:g} s "
                                f"after the hold began: {why}", reach=self.reach, errors=err)
                else:
                    node.fail_task(f"not at its target {node.p.rest_timeout_s:g} s after the "
                                   f"hold began: {why}", hold=True)

    def _rest_motion(self, t: float, q: Array) -> None:
        """Lock what is locked; control the rest of the group with enough active joints, or
        hold the active joints by the A motion (at their targets, or where they are)."""
        node, roles = self.node, self.node.roles
        k = roles.n_a - len(self.pending)
        mine = [int(j) for j in self.motion.controlled if j in roles.active]
        extra = (mine + [j for j in roles.active if j not in mine])[:k]
        motion = roles.motion(controlled=(*extra, *self.pending))
        node.install(motion, q)
        self.motion = motion
        self.c = np.asarray(motion.controlled, dtype=np.intp)
        self.hold_ref = SetPoint(np.array([self.targets.get(int(j), float(q[j]))
                                           for j in motion.controlled]))
        self.brakes = node.brakes_for(motion.locked)
        node.slips.engage(self.brakes, q)
        node.publish_mode()
        if not self.pending:
            self.hold_since = t


def _check_trajectory(node: ControllerNode, tid: int, t0: float, t_end: float | None,
                      t: float) -> None:
    """Fail the goal when the trajectory node does not start, or does not finish, its goal
    ``tid`` in time (a trajectory node missing or restarted)."""
    wait = node.p.rest_timeout_s
    if t_end is None and t > t0 + wait:
        node.fail_task(f"the trajectory node did not start trajectory goal {tid} within "
                       f"{wait:g} s: is it running?", hold=True)
    elif t_end is not None and t > t_end + wait:
        node.fail_task(f"trajectory goal {tid} did not finish by {wait:g} s after its end at "
                       f"{t_end:.3f} s: was the trajectory node restarted?", hold=True)


def _errors_deg(errors: dict[int, float]) -> str:
    return "{" + ", ".join(f"{j}: {math.degrees(e):+.4f}" for j, e in sorted(errors.items())) \
        + "} deg"


def _extrapolate(ref: ReferenceArrays, t: float, order: NDArray[np.intp] | None) -> Reference:
    q, qd, qdd = ref.q, ref.qd, ref.qdd
    if order is not None:
        q, qd, qdd = q[order], qd[order], qdd[order]
    dt = min(max(t - ref.t, 0.0), MAX_EXTRAPOLATION_S)
    if dt == 0.0:
        return Reference(q, qd, qdd)
    return Reference(q + dt * (qd + 0.5 * dt * qdd), qd + dt * qdd, qdd)


class _Ptp(_Task):
    """A ptp goal: the core's runner, every cycle."""

    name = "ptp"

    def __init__(self, node: ControllerNode, goal: ControllerGoal, q: Array, t: float) -> None:
        super().__init__(node, goal)
        target = np.array(goal.target, dtype=float)
        if target.shape != (node.n,):
            raise ValueError(f"target: {target.size} angles for the {node.n}-joint arm")
        lim = node.arm.joint_limits()
        for j in range(node.n):
            if not lim[j, 0] - 1e-9 <= target[j] <= lim[j, 1] + 1e-9:
                raise ValueError(f"joint {j + 1} target {math.degrees(target[j]):.3f} deg is "
                                 f"outside its limits [{math.degrees(lim[j, 0]):.1f}, "
                                 f"{math.degrees(lim[j, 1]):.1f}] deg")
        seq: Any = "auto" if goal.sequence is None else [j + 1 for j in goal.sequence]
        self.runner = PointToPoint(node.estimate, node.roles, target, node.gain_set(),
                                   sequence=seq, q0=q, criterion=node.criterion,
                                   limiter=node.limiter, slip_threshold=node.slip_threshold,
                                   on_slip=node.p.on_slip)
        self.t0 = t
        self.done_at: float | None = None
        self.motion: Motion | None = None
        self._brakes = np.zeros(node.n, dtype=bool)
        self._ptp_brakes: Any = None
        self._passive = np.asarray(node.roles.passive, dtype=np.intp)
        assert self.runner.sequence is not None
        order = [j for g in self.runner.sequence.joints for j in g]
        self._start = f"ptp to {_deg(target)}, sequence {order}"

    def start_message(self) -> str:
        return self._start

    def motion_mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        m = self.motion
        if m is None:
            return None, None, None
        return m.strategy.value, m.controlled, m.locked

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        node, r = self.node, self.runner
        cmd = r.update(t, q, qd)
        if cmd.motion is not self.motion:
            self.motion = cmd.motion
            node.publish_mode()
        if cmd.brakes is not self._ptp_brakes:
            self._ptp_brakes = cmd.brakes
            self._brakes = np.zeros(node.n, dtype=bool)
            self._brakes[self._passive] = cmd.brakes
        if self.active:
            for ev in cmd.events:
                if ev.kind in (PTPEventKind.REFUSED, PTPEventKind.ABORTED):
                    node.fail_task(ev.message)
                    break
                if ev.kind is not PTPEventKind.DONE:
                    node.progress(f"t={ev.t - self.t0:.3f} s phase {ev.phase + 1}: "
                                  f"{ev.message}", slipped=r.slipped)
            if self.active and r.status is PTPStatus.RUNNING and \
                    t - self.t0 > node.p.ptp_timeout_s:
                errs = {j + 1: float(r.q_goal[j] - q[j]) for j in range(node.n)
                        if j not in r.reach_times}
                node.fail_task(f"not every joint reached its set-point within "
                               f"{node.p.ptp_timeout_s:g} s: joints {sorted(errs)} short by "
                               f"{_errors_deg(errs)} (tolerance {math.degrees(node.tol):.4f} "
                               "deg): stalled (dry friction against the last counts?)")
            if self.active and r.status is PTPStatus.DONE:
                if self.done_at is None:
                    self.done_at = t
                if t >= self.done_at + node.p.settle_s - 1e-12:
                    reach = {j + 1: v - self.t0 for j, v in r.reach_times.items()}
                    errors = {j + 1: float(r.q_goal[j] - q[j]) for j in range(node.n)}
                    times = ", ".join(f"{j}: {v:.3f}" for j, v in sorted(reach.items()))
                    node.finish(f"every joint reached its set-point; times to set-point "
                                f"{{{times}}} s, final errors {_errors_deg(errors)}",
                                reach=reach, errors=errors, slipped=r.slipped)
        return _Command(cmd.tau, self._brakes, cmd.rho_tau)

    def stop(self, t: float, reason: str) -> None:
        self.runner.abort(t, reason)


class _Cartesian(_Task):
    """A cartesian goal (section 4.7)."""

    name = "cartesian"

    def __init__(self, node: ControllerNode, goal: ControllerGoal, q: Array, qd: Array,
                 t: float) -> None:
        super().__init__(node, goal)
        self.motion = cartesian_motion(node.roles, goal.axis, goal.unlocked)
        vsc = node.gains.gain_set("vsc").gains_for("P", phase=1) if node.kind == "vsc" else None
        if vsc is None or not isinstance(vsc, VSCGains):
            raise GainsError("Cartesian control uses the VSC gains of the P entry (Example 4.5; "
                             "m, m/s and m/s^2 units); select controller(vsc) and set them")
        law = VariableStructureController(vsc.gamma, vsc.p, vsc.eps, n=1)
        self.ctl = CartesianController(node.estimate, self.motion, law, node.limiter,
                                       kinematics=node.arm)
        self.coord = self.motion.coordinates[0]
        self.t0 = t
        self.tid = goal.trajectory_goal
        self.follow_from_ns: int | None = None
        self.end_at: float | None = None
        self.t_end: float | None = None
        x0 = float(node.arm.tip(q)[self.coord])
        self.hold_ref: Trajectory = SetPoint([x0])
        if goal.sinusoid is not None:
            s = goal.sinusoid
            center = x0 if s.center is None else s.center
            self.own: Trajectory | None = Sinusoid([center], s.amplitude, s.period, t_start=t)
            self.end_at = t + goal.duration
        else:
            self.own = None
        self.brakes = node.brakes_for(tuple(j for j in node.roles.passive
                                            if j not in self.motion.unlocked))
        node.slips.restart(self.brakes, q)
        self.max_error = 0.0
        self.last_error = 0.0
        self.ctl.open_loop(q, qd)          # refused here (singular) rather than at a cycle

    def start_message(self) -> str:
        what = (f"a sinusoid of {self.goal.duration:g} s" if self.own is not None and self.goal
                else f"trajectory goal {self.tid}")
        return f"{self.motion.describe()} follows {what}"

    def motion_mode(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        locked = tuple(j for j in self.node.roles.passive if j not in self.motion.unlocked)
        return "cartesian", (), locked

    def on_trajectory_status(self, tid: int, state: str, message: str, t_end: float | None
                             ) -> None:
        if tid != self.tid or not self.active or self.goal is None:
            return
        if state == "running":
            self.t_end = t_end if t_end is not None else self.node.now
            start = self.t_end - self.goal.duration
            self.follow_from_ns = round(start * _NS) - 1000
        elif state == "finished":
            self.end_at = self.node.now + self.node.p.settle_s
        elif state in ("rejected", "replaced"):
            self.node.fail_task(f"the trajectory node {state} trajectory goal {tid}: {message}")

    def _reference(self, t: float) -> Reference:
        if self.own is not None:
            return self.own.sample(t)
        ref = self.node.reference.value
        name = ("x", "y")[self.coord]
        if self.follow_from_ns is None or ref is None or ref.names != (name,) or \
                round(ref.t * _NS) < self.follow_from_ns:
            return self.hold_ref.sample(t)
        return _extrapolate(ref, t, None)

    def cycle(self, t: float, q: Array, qd: Array) -> _Command:
        node = self.node
        if self.active and self.end_at is None and self.tid is not None:
            _check_trajectory(node, self.tid, self.t0, self.t_end, t)
            if node.task is not self:
                return node.task.cycle(t, q, qd)  # type: ignore[union-attr]
        ref = self._reference(t)
        out = self.ctl.compute(t, q, qd, ref)
        err = float(ref.q[0] - out.x[0])
        self.last_error = err
        self.max_error = max(self.max_error, abs(err))
        if self.active and self.end_at is not None and t >= self.end_at - 1e-12:
            node.finish(f"{('x', 'y')[self.coord]} error at the end {1e3 * err:+.3f} mm, largest "
                        f"{1e3 * self.max_error:.3f} mm", rest=True)
        return _Command(out.tau, self.brakes, math.nan)


class _Slips:
    """Braked joints moving from where their brake engaged (outside ptp goals)."""

    def __init__(self, node: ControllerNode) -> None:
        self.node = node
        self.q_lock: dict[int, float] = {}
        self.seen: set[int] = set()

    def restart(self, brakes: NDArray[np.bool_], q: Array) -> None:
        """A new task: its engaged brakes hold from where the joints are now."""
        self.q_lock.clear()
        self.engage(brakes, q)

    def engage(self, brakes: NDArray[np.bool_], q: Array) -> None:
        for j in self.node.roles.passive:
            if brakes[j]:
                self.q_lock.setdefault(j, float(q[j]))
            else:
                self.q_lock.pop(j, None)

    def reset(self) -> None:
        self.q_lock.clear()
        self.seen.clear()

    def check(self, q: Array) -> list[str]:
        out = []
        for j, ql in list(self.q_lock.items()):
            d = float(q[j]) - ql
            if abs(d) > self.node.slip_threshold and j not in self.seen:
                self.seen.add(j)
                out.append(f"joint {j + 1} slipped: its brake is engaged but it moved "
                           f"{math.degrees(d):+.4f} deg; the brake cannot hold the load")
        return out


# ---------------------------------------------------------------- the node
def _gains_table(values: dict[str, Any]) -> GainsTable:
    """The gains of the ``gains`` and ``pid_gains`` files; ConfigError naming the parameter."""
    try:
        vsc = str(resolve_path(values["gains"]))
    except ConfigError as exc:
        raise ConfigError(f"gains: {exc}") from None
    try:
        pid = str(resolve_path(values["pid_gains"])) if values["pid_gains"] else ""
    except ConfigError as exc:
        raise ConfigError(f"pid_gains: {exc}") from None
    try:
        return GainsTable.from_files(vsc, pid)
    except GainsError as exc:
        raise ConfigError(f"gains: {exc}") from None


class ControllerNode(UarmNode):
    """Control objects chosen at run time -> motor torques, brakes, coupling index."""

    NAME = "controller"
    PARAMS = (
        rate_spec(1000.0),
        trigger_spec(),
        arm_spec(),
        roles_spec(),
        ParamSpec("gains", "config/gains/table4_11.yaml", "gains file (config/gains/*.yaml): "
                  "VSC entries per strategy (P1, P2, ... per P phase), Table 4.11 by default"),
        ParamSpec("pid_gains", "", "PID gains file ('' = kp 100, kd 20, ki 0 for A, P and AP, "
                  "our choice)"),
        ParamSpec("controller", "vsc", "control object at start", choices=CONTROLLERS),
        ParamSpec("du", (1.0,), "the estimated model is arm.scaled(du) (B.1): one factor or "
                  "four (m, l, lc, I)", check=positive),
        ParamSpec("torque_limit", (15.0,), "torque limiter: most torque commanded at an active "
                  "joint, one for every active joint or one per active joint", "N m",
                  check=positive),
        ParamSpec("lock_tol_deg", HALF_COUNT_DEG, "lock criterion |q^d - q| <= tol on the "
                  "measured (encoder) angles; default half an encoder count", "deg",
                  check=positive),
        ParamSpec("rest_tol_deg", 2 * HALF_COUNT_DEG, "follow goals: the held joints are at "
                  "their targets within this (one encoder count: an angle between two counts "
                  "reads up to a count low)", "deg", check=positive),
        ParamSpec("rest_velocity_deg_s", 1.0, "follow goals: at rest when every joint is "
                  "slower", "deg/s", check=positive),
        ParamSpec("settle_s", 0.3, "ptp and Cartesian set-point goals succeed this long after "
                  "every joint reached (Appendix B)", "s", lo=0.0),
        ParamSpec("ptp_timeout_s", 60.0, "a ptp goal fails when not every joint reached its "
                  "set-point this long after its start", "s", check=positive),
        ParamSpec("lock_timeout_s", 0.5, "follow goals: lock a passive joint where it is this "
                  "long after its reference ended", "s", check=positive),
        ParamSpec("rest_timeout_s", 2.0, "follow goals: end this long after the hold began "
                  "when not at rest (failed unless at the targets)", "s", check=positive),
        ParamSpec("slip_threshold_deg", math.degrees(0.003), "a braked joint moving this far "
                  "from where its brake engaged has slipped", "deg", check=positive),
        ParamSpec("on_slip", "report", "a slip is reported, or fails the goal",
                  choices=("report", "fail")),
    )

    # ------------------------------------------------------------ setup
    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        self.n = self.arm.n
        self._configure(self.p.as_dict())
        self.kind: str = self.p.controller
        self.profile: str | None = None
        self.zero_tau = np.zeros(self.n)
        self.all_brakes = self.brakes_for(self.roles.passive)
        self._active = np.asarray(self.roles.active, dtype=np.intp)
        lim = self.arm.joint_limits(default=(-math.inf, math.inf))
        self._power = lim[self._active]
        self.ctl: JointController | None = None
        self.task: _Task | None = None
        self.slips = _Slips(self)
        self.now = 0.0
        self.mode_id: int | None = None
        self._last_mode = ""
        self._q: Array | None = None
        self._pending_goals: list[ControllerGoal] = []
        self._pending_modes: list[Mode] = []
        self._pending_traj: list[Any] = []
        self.goals_done = 0
        self._act_msg = JointState()
        self._rho_msg = JointState()
        self.joints = self.state_input(JOINT_STATES, JointState, self._convert, delay=0,
                                       trigger=True)
        self.reference = self.state_input(REFERENCE, JointTrajectory, msg_to_reference, delay=0)
        self.mode_in = self.event_input(MODE_REQUEST, String, self._on_mode)
        self.goal_in = self.event_input(CONTROLLER_GOAL, String, self._on_goal)
        self.traj_in = self.event_input(TRAJECTORY_STATUS, String, self._on_trajectory_status)
        self.actuation = self.output(CONTROLLER_ACTUATION, JointState)
        self.coupling = self.output(COUPLING, JointState)
        self.status = self.output(CONTROLLER_STATUS, String, event=True)
        self.mode_out = self.output(MODE, String, lockstep=False)
        self.gains_out = self.output(CONTROLLER_GAINS, String, lockstep=False)
        self.publish_gains()

    def _configure(self, values: dict[str, Any]) -> None:
        """Everything made from parameters (setup and changes); ConfigError on a bad file."""
        self.gains = _gains_table(values)
        du = per_joint(values["du"], 4, "du", "uncertainty factor (m, l, lc, I)")
        self.du = tuple(float(v) for v in du)
        self.estimate: Arm = self.arm if self.du == (1.0,) * 4 else self.arm.scaled(self.du)
        lim = per_joint(values["torque_limit"], self.roles.n_a, "torque_limit", "active joint")
        self.limiter = TorqueLimiter(lim if lim.size > 1 else float(lim[0]))
        self.tol = math.radians(values["lock_tol_deg"])
        self.criterion = LockCriterion(tol=self.tol)
        self.rest_velocity = math.radians(values["rest_velocity_deg_s"])
        self.rest_tol = math.radians(values["rest_tol_deg"])
        self.slip_threshold = math.radians(values["slip_threshold_deg"])

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        try:
            _gains_table(values)
            per_joint(values["du"], 4, "du", "uncertainty factor (m, l, lc, I)")
            per_joint(values["torque_limit"], self.roles.n_a, "torque_limit", "active joint")
        except (ConfigError, GainsError) as exc:
            return str(exc)
        return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        self._configure(self.p.as_dict())
        if "gains" in changed or "pid_gains" in changed:
            self.publish_gains()

    def _convert(self, msg: JointState) -> JointStateArrays:
        return msg_to_joint_state(msg, self.n)

    # ------------------------------------------------------------ helpers for tasks
    def brakes_for(self, locked: tuple[int, ...]) -> NDArray[np.bool_]:
        b = np.zeros(self.n, dtype=bool)
        b[list(locked)] = True
        b.flags.writeable = False
        return b

    def gain_set(self) -> Any:
        return self.gains.gain_set(self.kind)

    def law_for(self, motion: Motion) -> Any:
        gs = self.gain_set()
        return gs.law(motion, phase=1) if motion.strategy.value == "P" else gs.law(motion)

    def install(self, motion: Motion, q: Array) -> None:
        """Make ``motion`` the joint controller's (checked at q; raises when refused)."""
        law = self.law_for(motion)
        if self.ctl is None:
            self.ctl = JointController(self.estimate, motion, law, self.limiter, q=q)
        else:
            self.ctl.switch(motion, law, q=q)

    def ctl_compute(self, t: float, q: Array, qd: Array, ref: Reference) -> Any:
        assert self.ctl is not None
        return self.ctl.compute(t, q, qd, ref)

    def _publish_status(self, goal: ControllerGoal | Mode | None, kind: str, state: str,
                        message: str, **extra: Any) -> None:
        gid = goal.id if goal is not None else None
        if gid is None:
            return
        st = ControllerStatus(gid, kind, state, message, round(self.now, 9), **extra)
        self.status.publish(String(data=st.to_json()))

    def progress(self, message: str, slipped: tuple[int, ...] = ()) -> None:
        """A ``running`` status of the running goal."""
        task = self.task
        if task is not None and task.active and task.goal is not None:
            self._publish_status(task.goal, task.goal.kind, "running", message,
                                 slipped=tuple(slipped))

    def finish(self, message: str, *, reach: dict[int, float] | None = None,
               errors: dict[int, float] | None = None, slipped: tuple[int, ...] = (),
               rest: bool = False) -> None:
        """The running goal succeeded (``rest``: then rest where the arm is)."""
        task = self.task
        if task is None or not task.active or task.goal is None:
            return
        task.active = False
        self.goals_done += 1
        slipped = tuple(sorted(set(slipped) | {j + 1 for j in self.slips.seen}))
        self._publish_status(task.goal, task.goal.kind, "succeeded", message,
                             reach_times=reach or {}, errors=errors or {}, slipped=slipped)
        if rest and self._q is not None:
            self._rest(self._q)

    def fail_task(self, reason: str, *, hold: bool = False, safe: bool = False) -> None:
        """The running goal failed; ``safe``: the safe state, ``hold``: rest (brakes on)."""
        task = self.task
        if task is not None and task.active and task.goal is not None:
            task.active = False
            self._publish_status(task.goal, task.goal.kind, "failed", reason,
                                 slipped=tuple(sorted(j + 1 for j in self.slips.seen)))
            self.get_logger().warning(f"goal {task.goal.id} ({task.goal.kind}) failed: {reason}")
        if isinstance(task, _Ptp):
            task.stop(self.now, reason)
        if safe or (hold and self._q is None):
            self._set_task(_Safe(self, None))
        elif hold and self._q is not None:
            self._rest(self._q)

    def _rest(self, q: Array, motion: Motion | None = None) -> None:
        m = motion if motion is not None else self.roles.motion(controlled=self.roles.active)
        try:
            self._set_task(_Rest(self, None, m, q))
        except REFUSALS as exc:
            self.get_logger().error(f"rest: {m.describe()} refused ({exc}); safe state")
            self._set_task(_Safe(self, None))

    def _set_task(self, task: _Task) -> None:
        self.task = task
        self.publish_mode()

    def publish_mode(self) -> None:
        strategy, controlled, locked = (self.task.motion_mode() if self.task is not None
                                        else (None, None, None))
        text = Mode(self.mode_id, self.kind, strategy if strategy in ("A", "P", "AP") else None,
                    controlled, locked, self.profile).to_json()
        if text != self._last_mode:
            self._last_mode = text
            self.mode_out.publish(String(data=text))

    def publish_gains(self) -> None:
        self.gains_out.publish(String(data=gains_table_to_json(self.gains.to_json_table(),
                                                               self.gains.source)))

    # ------------------------------------------------------------ events
    def _on_goal(self, msg: String) -> None:
        self._pending_goals.append(parse_controller_goal(msg.data))   # MessageError: dropped

    def _on_mode(self, msg: String) -> None:
        self._pending_modes.append(parse_mode(msg.data))

    def _on_trajectory_status(self, msg: String) -> None:
        self._pending_traj.append(parse_goal_status(msg.data))

    def _apply_mode(self, mode: Mode, q: Array) -> None:
        why = ""
        if mode.controller is not None and mode.controller != self.kind:
            old = self.kind
            self.kind = mode.controller
            if isinstance(self.task, _Joint):
                try:
                    self.install(self.task.motion, q)
                except REFUSALS as exc:
                    self.kind = old
                    why = f"controller {mode.controller}: {exc}"
        if mode.trajectory is not None:
            self.profile = mode.trajectory
        if not why and (mode.controlled is not None or mode.locked is not None):
            try:
                motion = self._mode_motion(mode)
                task = _Rest(self, None, motion, q)
            except REFUSALS as exc:
                why = str(exc)
            else:
                if self.task is not None and self.task.active:
                    self.fail_task(f"replaced by mode request {mode.id}")
                self._set_task(task)
        if mode.id is not None:
            self.mode_id = mode.id
        self.publish_mode()
        self._publish_status(mode, "mode", "failed" if why else "succeeded",
                             why or "mode changed")

    def _mode_motion(self, mode: Mode) -> Motion:
        roles = self.roles
        current = self.task.motion_mode() if self.task is not None else (None, None, None)
        controlled = mode.controlled if mode.controlled is not None else current[1]
        locked = mode.locked if mode.locked is not None else current[2]
        if locked is None:
            locked = roles.passive
        unlocked = tuple(j for j in roles.passive if j not in locked)
        if not controlled:
            controlled = (*unlocked, *roles.active[:roles.n_a - len(unlocked)])
        motion = roles.motion(controlled=tuple(controlled), unlocked=unlocked)
        if mode.strategy is not None and mode.strategy != motion.strategy.value:
            raise ValueError(f"strategy {mode.strategy} does not match {motion.describe()}")
        return motion

    def _apply_goal(self, goal: ControllerGoal, t: float, q: Array, qd: Array) -> None:
        k = goal.kind
        if k == "gains":
            try:
                entry = self.gains.merged(goal.controller, goal.strategy, goal.values)
                self.gains.set(goal.controller, goal.strategy, entry)
            except (GainsError, ValueError) as exc:
                self._publish_status(goal, k, "failed", str(exc))
                return
            self.publish_gains()
            self._publish_status(goal, k, "succeeded", f"{goal.controller} gains of "
                                 f"{goal.strategy} set (used from the next motion on)")
            return
        running = self.task.goal if self.task is not None and self.task.active else None
        self.mode_id = goal.id
        if k == "cancel":
            if running is not None and running.id == goal.goal:
                self.fail_task(f"cancelled (request {goal.id})", hold=True)
                self._publish_status(goal, k, "succeeded", f"goal {goal.goal} cancelled; "
                                     "holding where it is on the brakes")
            else:
                self._publish_status(goal, k, "succeeded", f"goal {goal.goal} is not running")
            return
        if k == "hold":
            if running is not None:
                self.fail_task(f"aborted (hold request {goal.id}): every brake engaged, "
                               "torque zero", safe=True)
            self._set_task(_Safe(self, None))
            self._publish_status(goal, k, "succeeded", "every brake engaged, torque zero")
            return
        seen = set(self.slips.seen)
        self.slips.seen.clear()
        try:
            task: _Task
            if k == "ptp":
                task = _Ptp(self, goal, q, t)
            elif k == "follow":
                unlocked = tuple(j for j in goal.controlled if j in self.roles.passive)
                motion = self.roles.motion(controlled=goal.controlled, unlocked=unlocked)
                if goal.target and len(goal.target) != len(motion.controlled):
                    raise ValueError(f"target: {len(goal.target)} values for the controlled "
                                     f"joints {motion.controlled_joints}")
                task = _Follow(self, goal, motion, q, t)
            else:
                task = _Cartesian(self, goal, q, qd, t)
        except REFUSALS as exc:
            self.slips.seen |= seen
            self._publish_status(goal, k, "failed", f"refused: {exc}")
            if isinstance(self.task, _Follow) and running is None:
                self._rest(q)        # its motion may have been switched: rest where it is
            return
        if running is not None:
            self.fail_task(f"replaced by goal {goal.id}")
        self.task = task
        self._publish_status(goal, k, "running", task.start_message())
        self.publish_mode()

    # ------------------------------------------------------------ the cycle
    def cycle(self, tick: Tick) -> None:
        js = self.joints.value
        if js is None:                      # goals wait for the first measured state
            return
        t, q, qd = tick.t, js.q, js.qd
        self.now = t
        self._q = q
        if self.task is None:
            self._rest(q)
        for mode in self._pending_modes:
            self._apply_mode(mode, q)
        self._pending_modes.clear()
        for goal in self._pending_goals:
            self._apply_goal(goal, t, q, qd)
        self._pending_goals.clear()
        for st in self._pending_traj:
            if self.task is not None:
                self.task.on_trajectory_status(st.id, st.state, st.message, st.t_end)
        self._pending_traj.clear()
        self._check_power(q)
        task = self.task
        assert task is not None
        if not isinstance(task, _Ptp | _Safe):
            for why in self.slips.check(q):
                if task.active and self.p.on_slip == "fail":
                    self.fail_task(why, safe=True)
                else:
                    self.progress(why, slipped=tuple(sorted(j + 1 for j in self.slips.seen)))
                    self.get_logger().warning(why)
            assert self.task is not None
            task = self.task
        try:
            cmd = task.cycle(t, q, qd)
        except REFUSALS as exc:
            self.fail_task(f"{task.name}: refused at {_deg(q)}: {exc}", safe=True)
            self.warn_once(f"refused:{type(exc).__name__}", str(exc))
            cmd = _Command(self.zero_tau, self.all_brakes, math.nan)
        stamp = ns_to_stamp(tick.t_ns if self.lockstep else self.joints.stamp_ns)
        self.actuation.publish(actuation_to_msg(cmd.tau, cmd.brakes, stamp, self._act_msg))
        self.coupling.publish(coupling_to_msg(cmd.rho, stamp, self._rho_msg))

    def _check_power(self, q: Array) -> None:
        qa = q[self._active]
        out = (qa < self._power[:, 0] - 1e-9) | (qa > self._power[:, 1] + 1e-9)
        if not out.any() or isinstance(self.task, _Safe):
            return
        i = int(np.argmax(out))
        j = self.roles.active[i]
        lo, hi = np.degrees(self._power[i])
        self.fail_task(f"joint {j + 1} at {math.degrees(qa[i]):+.3f} deg left its power range "
                       f"[{lo:g}, {hi:g}] deg: the motor is off and the arm coasts; every brake "
                       "engaged", safe=True)
        if not isinstance(self.task, _Safe):
            self._set_task(_Safe(self, None))

    def on_stop(self) -> None:
        """A last safe command before the node goes (the actuator's watchdog would too)."""
        task = getattr(self, "task", None)        # None: stopped before its setup ended
        if task is not None and task.active:
            self.fail_task("the controller node stopped", safe=True)

    def diagnostics(self) -> dict[str, Any]:
        task = self.task
        return {"task": task.name if task is not None else "none",
                "goal": task.goal.id if task is not None and task.goal is not None else "none",
                "controller": self.kind, "limited_cycles": self.limiter.count,
                "goals_done": self.goals_done}
