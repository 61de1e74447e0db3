"""The controller's wire (:mod:`uarm_msgs_py.controller_msgs`, :mod:`uarm_msgs_py.mode`) on
the goal runner: what the controller node does with its messages, without ROS.

:class:`MessageDriver` applies goal messages and mode requests at the start of a cycle and
turns the runner's reports into statuses:

- ``ptp``, ``follow``, ``cartesian``: the goal of :func:`goal_of` started (a new goal
  replaces the running one; a goal refused before anything moved is ``rejected``);
- ``cancel``: the goal named fails (cancelled) and the arm is held where it is;
  ``hold`` (``abort()``): the running goal fails and the safe state is commanded;
- ``gains``: one entry of the gains table replaced (used from the next motion on);
- mode requests: ``controller`` (a law of the library, vsc | pid | a plug-in, with its
  ``params``) and ``elements`` (the chain after the law) at once for a running follow or
  rest motion and every later one (:meth:`MessageDriver.select`: built and probed first,
  refused with the reason, the running chain staying in force); ``controlled``/``locked``
  (and ``strategy``, which must agree) rest with that motion (:func:`mode_motion`; the
  running goal is replaced); ``trajectory`` is echoed in the mode. A request with an
  ``id`` gets a status of kind ``mode``.

:func:`status_of` is a goal's status for one of its events: ``running`` with the event's
text, or the verdict with the reach times and the final errors, measured, in encoder counts,
and true when the simulator's true state is known.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from numpy.typing import ArrayLike

from uarm_msgs_py.controller_msgs import ControllerGoal, ControllerStatus
from uarm_msgs_py.mode import Mode, ObjectItem
from uarm_msgs_py.trajectory_goal import GoalStatus
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import GainsTable
from uarm_ros.control.goals.base import REFUSALS, Goal
from uarm_ros.control.goals.cartesian import CartesianGoal
from uarm_ros.control.goals.events import EventKind, FinalErrors, GoalEvent
from uarm_ros.control.goals.external import ExternalReference, Sample
from uarm_ros.control.goals.follow import FollowGoal
from uarm_ros.control.goals.ptp import PtpGoal
from uarm_ros.control.goals.runner import GoalRunner, Report
from uarm_ros.control.library import Chain, Library, PluginLaws, probe
from uarm_ros.control.motions import cartesian_motion
from uarm_ros.model import Arm, JointRoles, Motion

VERDICTS = (EventKind.SUCCEEDED, EventKind.SETTLED_OUTSIDE, EventKind.FAILED,
            EventKind.REJECTED)


def goal_of(msg: ControllerGoal, arm: Arm, roles: JointRoles,
            latest: Callable[[], Sample | None], *, ptp_timeout: float, wait: float) -> Goal:
    """The goal of a ``ptp``, ``follow`` or ``cartesian`` message. ``latest()``: the newest
    sample of the trajectory node's reference; ``wait`` (s): how long a follow or Cartesian
    goal waits for its trajectory goal to start or end (ExternalReference); ``arm``: the
    nominal arm (the Cartesian goal measures the tip with it)."""
    if msg.kind == "ptp":
        return PtpGoal(msg.target, id=msg.id, timeout=ptp_timeout,
                       sequence="auto" if msg.sequence is None else [j + 1 for j in msg.sequence])
    if msg.kind == "follow":
        unlocked = tuple(j for j in msg.controlled if j in roles.passive)
        motion = roles.motion(controlled=msg.controlled, unlocked=unlocked)
        ref = ExternalReference(tuple(f"joint{j + 1}" for j in motion.controlled), latest,
                                trajectory_goal=msg.trajectory_goal, duration=msg.duration,
                                wait=wait)
        return FollowGoal(motion, ref, targets=msg.target or None, step=msg.step, id=msg.id)
    if msg.kind != "cartesian":
        raise ValueError(f"controller goal {msg.kind}: not a goal of motion")
    tip = cartesian_motion(roles, msg.axis, msg.unlocked)
    if msg.sinusoid is not None:
        s = msg.sinusoid
        return CartesianGoal(tip, amplitude=s.amplitude, period=s.period, center=s.center,
                             duration=msg.duration, kinematics=arm, id=msg.id)
    ref = ExternalReference((msg.axis,), latest, trajectory_goal=msg.trajectory_goal,
                            duration=msg.duration, wait=wait)
    return CartesianGoal(tip, reference=ref, kinematics=arm, id=msg.id)


def status_of(goal: Goal, event: GoalEvent, t: float, q: ArrayLike,
              q_true: ArrayLike | None, counts_per_rev: int,
              slipped: tuple[int, ...]) -> ControllerStatus:
    """The status of ``goal`` for ``event`` (module docstring); ``q`` the measured angles,
    ``q_true`` the true ones (None: not available), ``slipped`` the joints slipped so far."""
    assert goal.id is not None
    t = round(t, 9)
    if event.kind not in VERDICTS:
        text = goal.describe() if event.kind is EventKind.START else goal.progress(event)
        return ControllerStatus(goal.id, goal.kind, "running", text, t, slipped=slipped)
    res = goal.result
    assert res is not None
    extra: dict[str, Any] = {}
    message = res.message
    if res.state.value != "rejected":
        fe = FinalErrors.of(res.targets, q, q_true, counts_per_rev)
        extra = {"errors": fe.measured, "error_counts": fe.counts or {},
                 "true_errors": fe.true}
        message = f"{message}; final errors {fe.describe()}"
    return ControllerStatus(goal.id, goal.kind, res.state.value, message, t,
                            reach_times=res.reach_times, slipped=res.slipped,
                            failure=None if res.failure is None else res.failure.value, **extra)


def mode_motion(roles: JointRoles, mode: Mode,
                current: tuple[Any, tuple[int, ...] | None, tuple[int, ...] | None]) -> Motion:
    """The motion a mode request asks for: its ``controlled`` and ``locked`` joints (absent:
    the ``current`` motion's (strategy, controlled, locked)); with no controlled joints,
    the unlocked ones with the lowest-numbered active joints. ValueError when its
    ``strategy`` does not match."""
    _, now_c, now_l = current
    controlled = mode.controlled if mode.controlled is not None else now_c
    locked = mode.locked if mode.locked is not None else (now_l or roles.passive)
    unlocked = tuple(j for j in roles.passive if j not in locked)
    if not controlled:
        controlled = (*unlocked, *roles.active[:roles.n_a - len(unlocked)])
    motion = roles.motion(controlled=tuple(controlled), unlocked=unlocked)
    if mode.strategy is not None and mode.strategy != motion.strategy.value:
        raise ValueError(f"strategy {mode.strategy} does not match {motion.describe()}")
    return motion


DUPLICATE_WINDOW_S = 5.0
"""s: a request equal to one received this recently is a resend (the sequencer resends for at
most its ack timeout, 1 s by default; a restarted sequencer, whose ids start again at 1, takes
longer than this to start and send again)."""


class MessageDriver:
    """The controller's messages on ``runner`` (module docstring). ``arm``: the nominal arm;
    ``gains``: the run-time gains table; ``library``: the control objects; ``law`` and
    ``elements``: the chain at start (``kind`` the law's name; the elements make the
    context's one :class:`~uarm_ros.control.library.Chain`); ``latest()``: the newest sample
    of the trajectory node's reference. ``ptp_timeout``, ``wait`` (s) and ``counts_per_rev``
    are the node's parameters (set again when they change). LibraryError when the chain at
    start is refused."""

    def __init__(self, runner: GoalRunner, arm: Arm, gains: GainsTable, library: Library,
                 law: ObjectItem, elements: tuple[ObjectItem, ...],
                 latest: Callable[[], Sample | None]) -> None:
        self.runner, self.arm, self.roles = runner, arm, runner.ctx.roles
        self.gains, self.library, self.latest = gains, library, latest
        self.law, self.kind = law, law.name
        self.chain = Chain(library.elements(elements, self.roles.n_a), elements)
        runner.ctx.limiter = self.chain
        runner.ctx.gains = library.law_source(law, gains)
        self.ptp_timeout, self.wait, self.counts_per_rev = 60.0, 2.0, 4096
        self.profile: str | None = None
        self.mode_id: int | None = None
        self.gains_changed = False
        self.goals_done = 0
        self._t = 0.0
        self._out: list[ControllerStatus | Report] = []     # in the order they happened
        self._mode_seen: Any = None
        self._recent: deque[tuple[float, ControllerGoal]] = deque(maxlen=32)

    def duplicate(self, g: ControllerGoal, t: float) -> bool:
        """``g`` is a resend of a request seen within :data:`DUPLICATE_WINDOW_S` (the same
        id and content: the sequencer repeats a request not answered yet, in case it went out
        before this node's reader matched; it is applied once). Records ``g`` otherwise."""
        if any(seen == g and t - at <= DUPLICATE_WINDOW_S for at, seen in self._recent):
            return True
        self._recent.append((t, g))
        return False

    def set_gains(self, gains: GainsTable) -> None:
        """A new table (the gains files changed): used from the next motion on."""
        self.gains = gains
        self.runner.ctx.gains = self.library.law_source(self.law, gains)
        self.gains_changed = True

    # ------------------------------------------------------------ messages in
    def _status(self, gid: int | None, kind: str, state: str, message: str,
                **extra: Any) -> None:
        if gid is not None:
            self._out.extend(self.runner.take())           # what the request did comes first
            self._out.append(ControllerStatus(gid, kind, state, message, round(self._t, 9),
                                              **extra))

    def goal(self, g: ControllerGoal, t: float, q: Any, qd: Any) -> None:
        """Apply one goal message at the start of the cycle at ``t`` (measured q, qd); a
        resend of one already applied (:meth:`duplicate`) changes nothing."""
        if self.duplicate(g, t):
            return
        self._t = t
        runner, k = self.runner, g.kind
        if k == "gains":
            try:
                self.gains.set(g.controller, g.strategy,
                               self.gains.merged(g.controller, g.strategy, g.values))
            except (GainsError, ValueError) as exc:
                self._status(g.id, k, "failed", str(exc))
                return
            self.set_gains(self.gains)
            self._status(g.id, k, "succeeded", f"{g.controller} gains of {g.strategy} set "
                         "(used from the next motion on)")
            return
        self.mode_id = g.id
        if k == "cancel":
            assert g.goal is not None
            done = runner.cancel(g.goal, f"cancelled (request {g.id})", t, q)
            self._status(g.id, k, "succeeded", f"goal {g.goal} cancelled; holding where it is "
                         "on the brakes" if done else f"goal {g.goal} is not running")
        elif k == "hold":
            runner.hold(f"aborted (hold request {g.id}): every brake engaged, torque zero", t, q)
            self._status(g.id, k, "succeeded", "every brake engaged, torque zero")
        else:
            try:
                goal = goal_of(g, self.arm, self.roles, self.latest,
                               ptp_timeout=self.ptp_timeout, wait=self.wait)
            except REFUSALS as exc:
                self._status(g.id, k, "rejected", f"refused: {exc}", failure="refused")
                return
            runner.start(goal, t, q, qd)

    def mode(self, mode: Mode, t: float, q: Any, qd: Any) -> None:
        """Apply one mode request at the start of the cycle at ``t``."""
        self._t = t
        why = ""
        if mode.controller is not None or mode.elements is not None:
            law = self.law if mode.controller is None else ObjectItem(mode.controller,
                                                                      mode.params or ())
            why = self.select(law, mode.elements, t, q, qd)
        if mode.trajectory is not None:
            self.profile = mode.trajectory
        if not why and (mode.controlled is not None or mode.locked is not None):
            try:
                motion = mode_motion(self.roles, mode, self._motion())
                self.runner.rest(motion, f"replaced by mode request {mode.id}", t, q, qd)
            except REFUSALS as exc:
                why = str(exc)
        if mode.id is not None:
            self.mode_id = mode.id
        self._status(mode.id, "mode", "failed" if why else "succeeded", why or "mode changed")

    def prepare(self, mode: Mode) -> None:
        """Look up (and load) the objects a mode request names, off the servo path (when it
        arrives): :meth:`select` at the cycle then builds from loaded classes. A bad name is
        refused there, with the reason."""
        names = [("control_laws", mode.controller)] if mode.controller is not None else []
        names += [("chain", e.name) for e in mode.elements or ()]
        for kind, name in names:
            try:
                self.library.spec(kind, name)
            except REFUSALS:
                pass

    def select(self, law: ObjectItem, elements: tuple[ObjectItem, ...] | None, t: float,
               q: Any, qd: Any) -> str:
        """Make ``law`` and ``elements`` (None: the ones in force) the chain from this cycle
        on: built, probed on the measured state (:func:`~uarm_ros.control.library.probe`),
        then installed; '' or the reason it was refused (the running chain stays)."""
        items = self.chain.items if elements is None else elements
        if law == self.law and items == self.chain.items:
            return ""
        ctl = self.runner.ctx.ctl
        motion = ctl.motion if ctl is not None else self.roles.motion(controlled=self.roles.active)
        try:
            laws = self.library.law_source(law, self.gains)
            built = self.library.elements(items, self.roles.n_a)
            probe(laws if isinstance(laws, PluginLaws) else None, built, motion, t, q, qd)
            self.runner.change_gains(laws, q)
        except REFUSALS as exc:
            return f"controller {', '.join(i.text() for i in (law, *items))} refused: {exc}"
        self.chain.replace(built, items)
        self.gains_changed = True         # the latched gains say the chain's torque limit
        self.law, self.kind = law, law.name
        return ""

    def trajectory_status(self, st: GoalStatus, t: float) -> None:
        """A status of the trajectory node: for the running goal's reference."""
        ref = getattr(self.runner.goal, "reference", None)
        if isinstance(ref, ExternalReference):
            ref.on_status(st.id, st.state, st.message, st.t_end, t)

    # ------------------------------------------------------------ statuses and mode out
    def _motion(self) -> tuple[str | None, tuple[int, ...] | None, tuple[int, ...] | None]:
        g = self.runner.goal
        return g.mode() if g is not None else (None, None, None)

    def statuses(self, t: float, q: Any, q_true: Any | None,
                 log: Callable[[str], None]) -> list[ControllerStatus]:
        """The statuses since the last call (the requests' and the goals'); ``log`` gets the
        runner's own faults and every verdict but success."""
        items, self._out = self._out + self.runner.take(), []
        out: list[ControllerStatus] = []
        for item in items:
            if isinstance(item, ControllerStatus):
                out.append(item)
                continue
            goal, ev = item
            if goal is None or goal.id is None:
                if ev.kind in (EventKind.STALE, EventKind.FRESH, EventKind.ABORTED,
                               EventKind.REFUSED):
                    log(ev.message)
                continue
            st = status_of(goal, ev, t, q, q_true, self.counts_per_rev,
                           self.runner.ctx.slips.slipped)
            if st.terminal:
                self.goals_done += st.state == "succeeded"
                if st.state != "succeeded":
                    log(f"goal {st.id} ({st.kind}) {st.state}: {st.message}")
            out.append(st)
        return out

    def mode_changed(self) -> Mode | None:
        """The mode now when it changed since the last call, else None."""
        strategy, controlled, locked = self._motion()
        key = (self.mode_id, self.law, self.chain.items, strategy, controlled, locked,
               self.profile)
        if key == self._mode_seen:
            return None
        self._mode_seen = key
        return Mode(self.mode_id, self.kind, strategy if strategy in ("A", "P", "AP") else None,
                    controlled, locked, self.profile, self.law.params or None, self.chain.items)
