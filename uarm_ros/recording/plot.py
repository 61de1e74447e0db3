"""``bag plot``: Appendix B's four axes from a recorded run.

The Matlab simulator of Appendix B shows a *movie-axes* (the arm moving), *q-axes* (joint
angles), *coupling-axes* (the coupling index) and *tau-axes* (joint torques). From a bag:

- joint angles and torques: ``/uarm/joint_states`` (position, effort), or
  ``/uarm/plant/true_state`` when the bag has no joint states; torques fall back to the
  actuator's (then the controller's) actuation when the joint states carry none;
- references: ``/uarm/trajectory/reference`` joint coordinates, dashed on the q-axes;
- coupling index: ``/uarm/controller/coupling`` (rho_tau, (3.37));
- the arm: stick figures at evenly spaced times and the tip's path, with link lengths from
  ``--arm FILE``, else from ``/uarm/robot_description`` (the URDF in the bag).

Any missing topic leaves its axes with a note saying what was missing. Times are header
stamps (simulated time in lockstep), or the bag's receive time for a message stamped zero,
from the first joint state (or the first sample plotted).

The bag is read once, streaming: each series is kept as a min/max envelope of at most
``capacity`` buckets and the stick figures from at most ``capacity`` evenly thinned samples
(:mod:`uarm_ros.recording.decimate`), so the memory does not grow with the bag's size and
every extreme is still drawn.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uarm_msgs_py.names import (
    ACTUATOR_ACTUATION,
    CONTROLLER_ACTUATION,
    COUPLING,
    JOINT_STATES,
    REFERENCE,
    ROBOT_DESCRIPTION,
    TRUE_STATE,
)
from uarm_ros.model import Arm, Link
from uarm_ros.recording.bagfile import BagError, read_messages
from uarm_ros.recording.decimate import Envelope, Thinned

Array = NDArray[np.float64]
_JOINT_TOPICS = (JOINT_STATES, TRUE_STATE)
_EFFORT_TOPICS = (JOINT_STATES, TRUE_STATE, ACTUATOR_ACTUATION, CONTROLLER_ACTUATION)
_TOPICS = (JOINT_STATES, TRUE_STATE, ACTUATOR_ACTUATION, CONTROLLER_ACTUATION, COUPLING,
           REFERENCE, ROBOT_DESCRIPTION)


@dataclass(frozen=True)
class PlotResult:
    path: Path
    drawn: tuple[str, ...]                 # axes with data: motion, q, coupling, tau
    notes: tuple[str, ...]                 # what was missing, per axes
    references: tuple[str, ...] = ()       # joints whose reference is drawn on the q-axes


def lengths_from_urdf(text: str) -> Array:
    """Link lengths (m) of a URDF written by ``Arm.to_urdf`` (each ``linkK``'s visual box)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise BagError(f"robot_description: not valid URDF ({exc})") from None
    lengths: dict[int, float] = {}
    for link in root.iter("link"):
        name = link.get("name", "")
        box = link.find("visual/geometry/box")
        if name.startswith("link") and name[4:].isdigit() and box is not None:
            lengths[int(name[4:])] = float(box.get("size", "0").split()[0])
    if not lengths or sorted(lengths) != list(range(1, len(lengths) + 1)):
        raise BagError("robot_description: no links link1..linkN with a visual box length")
    return np.array([lengths[k] for k in sorted(lengths)])


def arm_from_description(text: str) -> Arm:
    """A kinematic stand-in for the arm of a ``robot_description`` URDF: its link lengths (the
    masses are not needed to draw it)."""
    lengths = lengths_from_urdf(text)
    return Arm(links=tuple(Link(1.0, 0.0, float(ln), float(ln) / 2) for ln in lengths))


@dataclass
class _Data:
    """The series of a bag, each in bounded memory (:mod:`uarm_ros.recording.decimate`)."""

    joint: dict[str, Envelope]
    effort: dict[str, Envelope]
    names: dict[str, list[str]]
    shapes: dict[str, Thinned]
    coupling: Envelope
    reference: dict[str, Envelope]
    description: str | None


def _time(msg: Any, bag_time: float) -> float:
    s = msg.header.stamp
    t = s.sec + s.nanosec * 1e-9
    return t if t != 0 else bag_time


def _load(bag: Path, capacity: int) -> _Data:
    """One streaming pass over the bag."""
    data = _Data({t: Envelope(capacity) for t in _JOINT_TOPICS},
                 {t: Envelope(capacity) for t in _EFFORT_TOPICS}, {},
                 {t: Thinned(capacity) for t in _JOINT_TOPICS}, Envelope(capacity), {}, None)
    for m in read_messages(bag, _TOPICS):
        msg = m.msg
        bag_time = m.t_ns * 1e-9
        if m.topic == ROBOT_DESCRIPTION:
            data.description = msg.data
            continue
        t = _time(msg, bag_time)
        if m.topic == REFERENCE:
            if len(msg.points) != 1 or not all(n.startswith("joint") for n in msg.joint_names):
                continue
            given = dict(zip(msg.joint_names, msg.points[0].positions.tolist(), strict=False))
            for name in given.keys() - data.reference.keys():
                data.reference[name] = Envelope(capacity)
            for name, env in data.reference.items():
                env.add(t, [given.get(name, math.nan)])      # NaN: a gap while not controlled
            continue
        if m.topic == COUPLING:
            if len(msg.position) == 1:
                data.coupling.add(t, [float(msg.position[0])])
            continue
        names = list(msg.name)
        if not names:
            continue
        known = data.names.setdefault(m.topic, names)
        if names != known:
            continue                    # a message of another shape: not part of this series
        if m.topic in data.joint and len(msg.position) == len(names):
            data.joint[m.topic].add(t, msg.position)
            data.shapes[m.topic].add(t, msg.position)
        if m.topic in data.effort and len(msg.effort) == len(names):
            data.effort[m.topic].add(t, msg.effort)
    return data


def _ref_style(k: int, m: int) -> tuple[float, tuple[float, float]]:
    """Dashes of the k-th of m references: interleaved, so that references lying on one
    another (a ptp's set-points are all 90 deg) all show."""
    return (5.0 * k, (5.0, 5.0 * (m - 1) + 3.0))


def plot_bag(bag: str | Path, out: str | Path, arm: Arm | None = None,
             snapshots: int = 12, capacity: int = 4000) -> PlotResult:
    """Draw the four axes of Appendix B from ``bag`` into ``out`` (PNG), reading the bag
    once in memory bounded by ``capacity`` (samples kept per series, min/max enveloped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import patheffects
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    bag, out = Path(bag), Path(out)
    data = _load(bag, capacity)
    drawn, notes = [], []
    references: tuple[str, ...] = ()

    q_topic = next((t for t in _JOINT_TOPICS if data.joint[t]), None)
    tau_topic = next((t for t in _EFFORT_TOPICS if data.effort[t]), None)
    present = [s for s in (data.joint[q_topic] if q_topic else None,
                           data.effort[tau_topic] if tau_topic else None, data.coupling,
                           *data.reference.values()) if s]
    t0 = present[0].first_time() if q_topic else \
        min((s.first_time() for s in present), default=0.0)

    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax_movie, ax_q, ax_c, ax_tau = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    fig.suptitle(f"{bag.name}: the run as Appendix B shows it")

    def note(ax: Any, text: str) -> None:
        notes.append(text)
        ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, wrap=True,
                color="0.4")

    # q-axes ----------------------------------------------------------------------
    ax_q.set(title="joint angles (dashed, on top: the references)", xlabel="t (s)",
             ylabel="q (deg)")
    if q_topic:
        env, names = data.joint[q_topic], data.names[q_topic]
        colors, handles = {}, []
        for k, name in enumerate(names):
            t, v = env.column(k)
            (line,) = ax_q.plot(t - t0, np.degrees(v), lw=1.5, label=name, zorder=2)
            colors[name] = line.get_color()
            handles.append(line)
        refs = [name for name in names if name in data.reference] + \
            sorted(set(data.reference) - set(names))
        references = tuple(refs)
        outline = [patheffects.withStroke(linewidth=3.2, foreground="white")]
        for k, name in enumerate(refs):
            t, v = data.reference[name].column(0)
            ax_q.plot(t - t0, np.degrees(v), ls=_ref_style(k, len(refs)), lw=1.8,
                      color=colors.get(name, "k"), zorder=3, path_effects=outline)
            handles.append(Line2D([], [], ls="--", lw=1.8, color=colors.get(name, "k"),
                                  label=f"{name} reference"))
        ax_q.legend(handles=handles, fontsize=8)
        ax_q.grid(alpha=0.3)
        drawn.append("q")
    else:
        note(ax_q, f"no joint angles: neither {JOINT_STATES} nor {TRUE_STATE} in the bag")

    # coupling-axes -----------------------------------------------------------------
    ax_c.set(title="coupling index (NaN, not drawn, in A motions)", xlabel="t (s)",
             ylabel="rho_tau (3.37)")
    if data.coupling:
        t, v = data.coupling.column(0)
        ax_c.plot(t - t0, v, color="C4")
        ax_c.grid(alpha=0.3)
        drawn.append("coupling")
    else:
        note(ax_c, f"no coupling index: {COUPLING} not in the bag")

    # tau-axes ------------------------------------------------------------------------
    ax_tau.set(title="joint torques", xlabel="t (s)", ylabel="tau (N m)")
    if tau_topic:
        env = data.effort[tau_topic]
        for k, name in enumerate(data.names[tau_topic]):
            t, v = env.column(k)
            ax_tau.plot(t - t0, v, label=name)
        ax_tau.legend(fontsize=8, title=tau_topic, title_fontsize=7)
        ax_tau.grid(alpha=0.3)
        drawn.append("tau")
    else:
        note(ax_tau, "no torques: no joint states, true state or actuation in the bag")
    if q_topic:
        for ax in (ax_c, ax_tau):
            ax.sharex(ax_q)

    # movie-axes ----------------------------------------------------------------------
    ax_movie.set(title="the arm's motion (colour: time)", xlabel="x (m)", ylabel="y (m)")
    model = arm
    if model is None and data.description:
        try:
            model = arm_from_description(data.description)
        except BagError as exc:
            note(ax_movie, str(exc))
    shape = data.shapes[q_topic] if q_topic else None
    if shape and model is not None and model.n == data.joint[q_topic].columns:  # type: ignore[index]
        ts, Q = shape.arrays()
        t = ts - t0
        picks = np.unique(np.linspace(0, len(t) - 1, max(2, snapshots)).round().astype(int))
        cmap = plt.get_cmap("viridis")
        norm = Normalize(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        tips = np.array([model.tip(q) for q in Q])
        ax_movie.plot(tips[:, 0], tips[:, 1], color="0.6", lw=1, label="tip path")
        for i in picks:
            pts = model.forward_kinematics(Q[i])
            ax_movie.plot(pts[:, 0], pts[:, 1], "-o", color=cmap(norm(t[i])), ms=3, lw=2)
        for i, where in ((picks[0], "start"), (picks[-1], "end")):
            ax_movie.annotate(where, model.tip(Q[i]), fontsize=7, xytext=(-6, 6),
                              textcoords="offset points", ha="right")
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax_movie,
                     label="t (s) of each stick figure", fraction=0.046, pad=0.04)
        reach = float(model.lengths.sum()) * 1.05
        ax_movie.set(xlim=(-reach, reach), ylim=(-reach, reach), aspect="equal")
        ax_movie.plot([0], [0], "ks", ms=6)
        ax_movie.legend(fontsize=8, loc="lower left")
        ax_movie.grid(alpha=0.3)
        drawn.append("motion")
    elif not any(n.startswith("robot_description") for n in notes):
        if not q_topic:
            note(ax_movie, "no motion: the bag has no joint angles")
        elif model is None:
            note(ax_movie, f"no arm description: pass --arm FILE ({ROBOT_DESCRIPTION} is not in "
                           "the bag)")
        else:
            note(ax_movie, f"the arm file has {model.n} joints, the bag "
                           f"{data.joint[q_topic].columns}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return PlotResult(out, tuple(drawn), tuple(notes), references)
