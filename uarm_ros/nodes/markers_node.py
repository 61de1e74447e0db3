"""The ``markers`` node: the arm as RViz2 and Foxglove show it (``/uarm/markers``, a
``visualization_msgs/MarkerArray``, latched) and the tip's pose (``/uarm/tip_pose``).

At ``rate_hz`` (10 Hz by default) it takes the latest joint state, brake command
(``/uarm/actuator/actuation``), mode and reference, builds the
:class:`~uarm_ros.visualization.Scene` (the same one the animations draw) and publishes it
in frame ``frame_id`` (``base_link``, the URDF's root), stamped with the joint state shown.
The layouts: :data:`uarm_msgs_py.names.TOPICS`.

Off the servo path, by construction:

- its inputs are *taken* at its own rate (the latest message of a keep-last-1 reader), not
  delivered by a callback per message: a 500 Hz joint state costs the executor nothing
  between two of its cycles (rclpy's ``take_message`` on subscriptions of a helper node
  that no executor spins);
- an arm at rest is not drawn anew (once a second, so that the caption's ages stay true);
- it never takes part in the lockstep protocol (``LOCKSTEP_MEMBER = False``: it runs on the
  wall clock, the plant never waits for it) and never publishes to the servo nodes.

A joint state older than ``stale_s`` turns the links grey and the caption says how old it is
(a dead encoder is shown as such, never as a moving arm); before the first joint state only
the base, the obstacles and a caption saying what is awaited are shown. A message that does
not follow its topic's layout is dropped, counted and reported once.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from uarm_msgs_py import qos as Q
from uarm_msgs_py.convert import (
    ActuationArrays,
    JointStateArrays,
    ReferenceArrays,
    msg_to_actuation,
    msg_to_joint_state,
    msg_to_reference,
    stamp_from_seconds,
)
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import Mode, parse_mode
from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    FRAME_ID,
    JOINT_STATES,
    MARKERS,
    MODE,
    REFERENCE,
    TIP_POSE,
)
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.common import (
    arm_spec,
    load_arm,
    load_obstacles_file,
    load_roles,
    obstacles_problem,
    roles_spec,
)
from uarm_ros.nodes.params import ParamSpec, non_empty, positive, rate_spec
from uarm_ros.nodes.scene_msgs import SceneMarkers, tip_pose_to_msg
from uarm_ros.visualization.scene import Scene, TipTrace, build_scene, phase_caption

T = TypeVar("T")
REFRESH_S = 1.0
"""An unchanged scene is published again this often (its caption's ages stay true)."""


class LatestInput(Generic[T]):
    """The latest message of a topic, taken when asked (module docstring): ``poll()`` takes
    what arrived since the last poll and keeps the newest, converted; ``value``,
    ``arrival`` (monotonic s), ``refused``/``error`` for messages that did not convert."""

    def __init__(self, owner: UarmNode, host: Node, topic: str, msgtype: type,
                 convert: Callable[[Any], T], qos: Any) -> None:
        self.owner, self.topic, self.convert = owner, topic, convert
        self.sub = host.create_subscription(msgtype, topic, _never_called, qos)
        self.value: T | None = None
        self.arrival = -math.inf
        self.received = 0
        self.refused = 0
        self.error = ""

    def poll(self, now: float) -> bool:
        """True when a new message was taken and converted."""
        newest = None
        handle = self.sub.handle
        with handle:
            while True:
                got = handle.take_message(self.sub.msg_type, False)
                if got is None:
                    break
                newest = got[0]
                self.received += 1
        if newest is None:
            return False
        try:
            self.value = self.convert(newest)
        except MessageError as exc:
            self.refused += 1
            self.error = str(exc)
            self.owner.warn_once(f"refused:{self.topic}", f"{self.topic}: message refused: {exc}")
            return False
        self.arrival = now
        return True

    def age(self, now: float) -> float:
        return now - self.arrival


def _never_called(msg: Any) -> None:  # pragma: no cover - the helper node is never spun
    raise AssertionError("LatestInput subscriptions are taken, never spun")


class MarkersNode(UarmNode):
    """Joint states, brakes, mode and reference in; markers and the tip's pose out."""

    NAME = "markers"
    LOCKSTEP_MEMBER: ClassVar[bool] = False
    PARAMS = (
        rate_spec(10.0, "publishing rate"),
        arm_spec(),
        roles_spec(),
        ParamSpec("obstacles", "", "obstacle file drawn as polygons (config/obstacles/*.yaml; "
                  "'' = none)"),
        ParamSpec("frame_id", FRAME_ID, "frame of every marker and of the tip pose",
                  check=non_empty),
        ParamSpec("trace_s", 10.0, "the tip's trace shows the last trace_s seconds (0: none)",
                  "s", lo=0.0, hi=600.0),
        ParamSpec("stale_s", 0.5, "a joint state older than this is shown as stale (grey links)",
                  "s", check=positive),
    )

    def __init__(self, **kw: Any) -> None:
        kw["lockstep"] = False          # never a lockstep member (module docstring)
        super().__init__(**kw)

    def setup(self) -> None:
        self.arm = load_arm(self.p.arm)
        self.roles = load_roles(self.p.roles, self.arm)
        n = self.n = self.arm.n
        self.obstacles = load_obstacles_file(self.p.obstacles)
        self.trace = TipTrace(self.p.trace_s)
        self.mode = Mode()
        self.published = 0
        self._inputs = Node(f"{self.get_name()}_inputs", context=self.context,
                            start_parameter_services=False, enable_rosout=False)
        host = self._inputs
        self.joint_state: LatestInput[JointStateArrays] = LatestInput(
            self, host, JOINT_STATES, JointState, lambda m: msg_to_joint_state(m, n), Q.STATE_QOS)
        self.actuation: LatestInput[ActuationArrays] = LatestInput(
            self, host, ACTUATOR_ACTUATION, JointState, lambda m: msg_to_actuation(m, n),
            Q.STATE_QOS)
        self.reference: LatestInput[ReferenceArrays] = LatestInput(
            self, host, REFERENCE, JointTrajectory, msg_to_reference, Q.STATE_QOS)
        self.mode_in: LatestInput[Mode] = LatestInput(
            self, host, MODE, String, lambda m: parse_mode(m.data), Q.LATCHED_QOS)
        self.markers = self.output(MARKERS, MarkerArray, lockstep=False)
        self.tip_pose = self.output(TIP_POSE, PoseStamped, lockstep=False)
        self._pose = PoseStamped()
        self._scene_markers = SceneMarkers(n)
        self._last_publish = -math.inf
        self._was_stale: bool | None = None
        self._dirty = True
        self._last_q: np.ndarray | None = None
        self._last_brakes: tuple[bool, ...] = ()
        self._last_ref: tuple[Any, ...] = ()

    def check_parameters(self, values: dict[str, Any]) -> str | None:
        return obstacles_problem(values["obstacles"])

    def on_parameters(self, changed: dict[str, Any]) -> None:
        if "obstacles" in changed:
            self.obstacles = load_obstacles_file(self.p.obstacles)
        if "trace_s" in changed:
            self.trace = TipTrace(self.p.trace_s)
        self._dirty = True

    def destroy_node(self) -> None:
        super().destroy_node()
        self._inputs.destroy_node()

    def diagnostics(self) -> dict[str, Any]:
        ins = (self.joint_state, self.actuation, self.reference, self.mode_in)
        return {"published": self.published,
                "refused": sum(i.refused for i in ins),
                "joint_state_age_s": round(self.joint_state.age(time.monotonic()), 3)}

    # ------------------------------------------------------------ the cycle
    def cycle(self, tick: Tick) -> None:
        now = time.monotonic()
        fresh = self.joint_state.poll(now)
        js = self.joint_state.value
        moved = fresh and js is not None and (self._last_q is None
                                              or not np.array_equal(js.q, self._last_q))
        changed = [moved]
        if self.actuation.poll(now) and self.actuation.value is not None:
            brakes = tuple(self.actuation.value.brakes.tolist())
            changed.append(brakes != self._last_brakes)
            self._last_brakes = brakes
        if self.reference.poll(now) and self.reference.value is not None:
            ref = self.reference.value
            key = (ref.names, tuple(ref.q.tolist()))
            changed.append(key != self._last_ref)
            self._last_ref = key
        if self.mode_in.poll(now) and self.mode_in.value is not None:
            self.mode = _merge(self.mode, self.mode_in.value)
            changed.append(True)
        stale = js is not None and self.joint_state.age(now) > self.p.stale_s
        if fresh and js is not None:
            self.trace.add(js.t, self.arm.tip(js.q))
        if not (any(changed) or self._dirty or stale != self._was_stale
                or now - self._last_publish >= REFRESH_S):
            return                      # at rest: nothing to draw anew
        self._dirty, self._was_stale, self._last_publish = False, stale, now
        scene = self._scene(js, now, stale)
        stamp = stamp_from_seconds(js.t if js is not None else 0.0)
        self.markers.publish(self._scene_markers.update(scene, stamp, self.p.frame_id))
        self.published += 1
        if js is not None:
            self._last_q = js.q
            self.tip_pose.publish(tip_pose_to_msg(scene, stamp, self.p.frame_id, self._pose))

    def _scene(self, js: JointStateArrays | None, now: float, stale: bool) -> Scene:
        polys = tuple(ob.polygon for ob in self.obstacles.items)
        if js is None:
            return Scene(np.zeros((1, 2)), (), 0.0, None, polys,
                         caption=f"waiting for {JOINT_STATES}")
        act = self.actuation.value
        brakes = None if act is None else act.brakes.astype(float)
        ghost = None
        ref = self.reference.value
        if ref is not None and self.reference.arrival >= self.joint_state.arrival - self.p.stale_s \
                and all(nm.startswith("joint") for nm in ref.names):
            joints = [int(nm[5:]) - 1 for nm in ref.names]
            if all(0 <= j < self.n for j in joints):
                ghost = js.q.copy()
                ghost[joints] = ref.q
        m = self.mode
        caption = (phase_caption(m.strategy, [j + 1 for j in m.controlled or ()],
                                 [j + 1 for j in m.locked or ()])
                   if m.strategy else "mode unknown") + f"   t = {js.t:.2f} s"
        if stale:
            caption += f"   (no joint state for {self.joint_state.age(now):.1f} s)"
        return build_scene(self.arm, js.q, roles=self.roles, brakes=brakes, ghost_q=ghost,
                           obstacles=polys, trace=self.trace.points(), caption=caption,
                           stale=stale)


def _merge(old: Mode, new: Mode) -> Mode:
    """A mode state keeps the fields a message leaves out."""
    return Mode(**{k: getattr(new, k) if getattr(new, k) is not None else getattr(old, k)
                   for k in ("id", "controller", "strategy", "controlled", "locked",
                             "trajectory")})
