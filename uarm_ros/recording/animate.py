"""``bag animate``: the frames of a recorded run, read from a bag in one streaming pass, with
memory bounded by the number of frames (not by the bag's size). Pure Python (rosbags).

What a frame shows, from the bag's topics (the latest message at or before the frame's
time; times as ``bag plot`` takes them, from the first joint state):

- the arm: ``/uarm/joint_states`` positions (``/uarm/plant/true_state`` when the bag has no
  joint states), link lengths from ``--arm`` or the bag's ``/uarm/robot_description``;
- each joint's brake: ``/uarm/actuator/actuation`` (what the plant was sent), else
  ``/uarm/controller/actuation``;
- the phase: ``/uarm/controller/mode`` (strategy, controlled and locked joints; a key
  missing from a mode message keeps its previous value);
- the ghost: the arm with the joints of ``/uarm/trajectory/reference`` at their reference
  (the set-point of a ``ptp``: every joint), the others where they are; none for a
  Cartesian reference.

Joint roles: ``roles`` when given, else inferred from the run: a joint that was ever locked,
braked or controlled in a P motion is passive, the others active; None (grey joints) when
the run tells nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    CONTROLLER_ACTUATION,
    JOINT_STATES,
    MODE,
    REFERENCE,
    ROBOT_DESCRIPTION,
    TRUE_STATE,
)
from uarm_ros.model import Arm, JointRoles, JointRolesError
from uarm_ros.recording.bagfile import BagError, open_reader, read_messages
from uarm_ros.recording.plot import arm_from_description
from uarm_ros.visualization.animation import DEFAULT_FPS, DEFAULT_MAX_FRAMES, AnimationError, Frames
from uarm_ros.visualization.scene import phase_caption

_EPS = 1e-9


class GridSampler:
    """One series sampled on the frame grid ``origin + k * step`` as its messages stream by
    in time order: frame k takes the latest value at or before its time. Holds only the
    values of the frames emitted so far and the samples since the last one."""

    def __init__(self, step: float) -> None:
        self.step = step
        self.origin: float | None = None
        self.values: list[Any] = []
        self._held: tuple[float, Any] | None = None
        self._recent: list[tuple[float, Any]] = []

    def time(self, k: int) -> float:
        assert self.origin is not None
        return self.origin + k * self.step

    def add(self, t: float, value: Any) -> None:
        if self.origin is not None:
            while self._held is not None and self.time(len(self.values)) < t - _EPS:
                self.values.append(self._held[1])
                self._recent.clear()
        self._held = (t, value)
        self._recent.append(self._held)
        if len(self._recent) > 100_000:           # far more than one frame interval holds
            del self._recent[:-1]

    def finish(self, times: list[float] | np.ndarray) -> list[Any]:
        """The values at every frame time (the grid's, then a last one), None where the
        series had no value yet."""
        out = list(self.values[: len(times)])
        before = out[-1] if out else None
        for ft in times[len(out):]:
            later = [v for t, v in self._recent if t <= ft + _EPS]
            if later:
                before = later[-1]
            out.append(before)
        return out


def _stamp(msg: Any, bag_time: float) -> float:
    s = msg.header.stamp
    t = s.sec + s.nanosec * 1e-9
    return t if t != 0 else bag_time


def _mode_merge(prev: dict[str, Any], text: str) -> dict[str, Any]:
    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError):
        return prev
    if not isinstance(data, dict):
        return prev
    return {**prev, **{k: v for k, v in data.items()
                       if k in ("strategy", "controlled", "locked", "controller")}}


def _caption(mode: dict[str, Any]) -> str | None:
    if "strategy" not in mode:
        return None
    return phase_caption(str(mode["strategy"]), list(mode.get("controlled", [])),
                         list(mode.get("locked", [])))


def _infer_roles(n: int, passive: set[int], active: set[int]) -> JointRoles | None:
    act = tuple(j for j in range(n) if j not in passive)
    if not passive and not active:
        return None
    try:
        return JointRoles(n, act)
    except JointRolesError:
        return None


def bag_frames(bag: str | Path, *, arm: Arm | None = None, roles: JointRoles | None = None,
               obstacles: tuple[np.ndarray, ...] = (), fps: float = DEFAULT_FPS,
               speed: float = 1.0, max_frames: int = DEFAULT_MAX_FRAMES) -> Frames:
    """The frames of the run in ``bag`` (module docstring); BagError when the bag cannot show
    the arm (no joint angles, no arm), AnimationError when it would take too many frames."""
    bag = Path(bag)
    reader = open_reader(bag)
    try:
        present = {c.topic for c in reader.connections if c.msgcount}
        duration = reader.duration * 1e-9
    finally:
        reader.close()
    q_topic = next((t for t in (JOINT_STATES, TRUE_STATE) if t in present), None)
    if q_topic is None:
        raise BagError(f"{bag}: no joint angles to animate: neither {JOINT_STATES} nor "
                       f"{TRUE_STATE} is in the bag")
    brake_topic = next((t for t in (ACTUATOR_ACTUATION, CONTROLLER_ACTUATION) if t in present),
                       None)
    step = speed / fps
    if duration / step + 2 > max_frames:
        raise AnimationError(
            f"the bag lasts {duration:.1f} s: at {fps:g} frames/s and speed {speed:g} that is "
            f"about {int(duration / step) + 2} frames, more than the limit of {max_frames}; "
            f"raise the speed-up (speed {math.ceil(speed * (duration / step + 2) / max_frames)} "
            "fits) or the limit")
    q_s, brake_s, mode_s, ref_s = (GridSampler(step) for _ in range(4))
    description = None
    mode: dict[str, Any] = {}
    passive: set[int] = set()
    active: set[int] = set()
    n: int | None = None
    last_t = -math.inf
    topics = [t for t in (q_topic, brake_topic, MODE, REFERENCE, ROBOT_DESCRIPTION) if t]
    for m in read_messages(bag, topics):
        bag_t = m.t_ns * 1e-9
        if m.topic == ROBOT_DESCRIPTION:
            description = m.msg.data
        elif m.topic == MODE:
            mode = _mode_merge(mode, m.msg.data)
            for j in mode.get("locked", []) or []:
                passive.add(int(j) - 1)
            if mode.get("strategy") == "P":
                passive.update(int(j) - 1 for j in mode.get("controlled", []) or [])
            if mode.get("strategy") == "A":
                active.update(int(j) - 1 for j in mode.get("controlled", []) or [])
            mode_s.add(bag_t, _caption(mode))
        elif m.topic == q_topic:
            pos = m.msg.position
            if n is None:
                n = len(pos)
            if len(pos) != n or n == 0:
                continue
            t = _stamp(m.msg, bag_t)
            if t < last_t:
                continue                        # out of order: the latest value wins
            last_t = t
            if q_s.origin is None:
                for s in (q_s, brake_s, mode_s, ref_s):
                    s.origin = t
            q_s.add(t, np.array(pos, dtype=float))
            if len(q_s.values) > max_frames:
                raise AnimationError(f"more than {max_frames} frames at {fps:g} frames/s and "
                                     f"speed {speed:g}: raise the speed-up or the limit")
        elif m.topic == brake_topic:
            b = np.array(m.msg.position, dtype=float)
            passive.update(int(j) for j in np.flatnonzero(b >= 0.5))
            brake_s.add(_stamp(m.msg, bag_t), b)
        elif m.topic == REFERENCE and len(m.msg.points) == 1:
            ref_s.add(_stamp(m.msg, bag_t), (tuple(m.msg.joint_names),
                                             np.array(m.msg.points[0].positions, dtype=float)))
    if n is None or q_s.origin is None:
        raise BagError(f"{bag}: {q_topic} has no joint angles")
    if arm is None:
        if description is None:
            raise BagError(f"{bag}: no arm description: pass --arm FILE ({ROBOT_DESCRIPTION} "
                           "is not in the bag)")
        arm = arm_from_description(description)
    if arm.n != n:
        raise BagError(f"the arm has {arm.n} joints, the bag's {q_topic} {n}")
    if roles is not None and roles.n != n:
        raise BagError(f"--roles {roles.label()} is for {roles.n} joints, the bag has {n}")
    grid = int(math.floor((last_t - q_s.origin) / step + _EPS)) + 1
    times = [q_s.time(k) for k in range(grid)]
    if times[-1] < last_t - _EPS:
        times.append(last_t)
    qs = np.array(q_s.finish(times))
    t_rel = np.array(times) - q_s.origin
    brakes = np.full((len(times), n), np.nan)
    for k, b in enumerate(brake_s.finish(times)):
        if b is not None and len(b) == n:
            brakes[k] = b
    captions: list[str] = []
    phase = np.full(len(times), -1, dtype=np.intp)
    for k, c in enumerate(mode_s.finish(times)):
        if c is not None:
            if c not in captions:
                captions.append(c)
            phase[k] = captions.index(c)
    ghost = np.full((len(times), n), np.nan)
    for k, r in enumerate(ref_s.finish(times)):
        if r is None:
            continue
        names, pos = r
        joints = [int(nm[5:]) - 1 for nm in names if nm.startswith("joint") and nm[5:].isdigit()]
        if len(joints) != len(names) or len(pos) != len(names) or not all(0 <= j < n for j in joints):
            continue                                # Cartesian or malformed: no ghost
        ghost[k] = qs[k]
        ghost[k, joints] = pos
    if roles is None:
        roles = _infer_roles(n, passive, active)
    return Frames(arm, roles, t_rel, qs, brakes, ghost, phase, tuple(captions), obstacles, fps,
                  speed, bag.name)
