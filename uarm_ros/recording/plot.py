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
stamps (simulated time in lockstep), or the bag's receive time for a topic whose stamps are
all zero, from the first joint state (or the first sample plotted).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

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

Array = NDArray[np.float64]
_TOPICS = (JOINT_STATES, TRUE_STATE, ACTUATOR_ACTUATION, CONTROLLER_ACTUATION, COUPLING,
           REFERENCE, ROBOT_DESCRIPTION)


@dataclass
class _Series:
    stamps: list[float] = field(default_factory=list)
    bag_times: list[float] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)

    def add(self, stamp: float, bag_time: float, names: list[str], row: list[float]) -> None:
        if not self.names:
            self.names = names
        if names != self.names or len(row) != len(names):
            return          # a message of another shape: not part of this series
        self.stamps.append(stamp)
        self.bag_times.append(bag_time)
        self.rows.append(row)

    def __bool__(self) -> bool:
        return bool(self.rows)

    def times(self) -> Array:
        stamps = np.asarray(self.stamps)
        return stamps if np.any(stamps != 0) else np.asarray(self.bag_times)

    def values(self) -> Array:
        return np.asarray(self.rows, dtype=float)


@dataclass(frozen=True)
class PlotResult:
    path: Path
    drawn: tuple[str, ...]                 # axes with data: motion, q, coupling, tau
    notes: tuple[str, ...]                 # what was missing, per axes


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


def _load(bag: Path) -> dict[str, object]:
    joint: dict[str, _Series] = {t: _Series() for t in (JOINT_STATES, TRUE_STATE)}
    effort: dict[str, _Series] = {t: _Series() for t in (JOINT_STATES, TRUE_STATE,
                                                         ACTUATOR_ACTUATION, CONTROLLER_ACTUATION)}
    coupling, reference = _Series(), _Series()
    description = None
    for m in read_messages(bag, _TOPICS):
        msg = m.msg
        bag_time = m.t_ns * 1e-9
        if m.topic == ROBOT_DESCRIPTION:
            description = msg.data
            continue
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if m.topic == REFERENCE:
            if len(msg.points) == 1 and all(n.startswith("joint") for n in msg.joint_names):
                reference_row = msg.points[0].positions.tolist()
                names = list(msg.joint_names)
                if reference.names and names != reference.names:
                    reference = _Series()        # the controlled joints changed: keep the last
                reference.add(stamp, bag_time, names, reference_row)
            continue
        names = list(msg.name)
        if m.topic == COUPLING:
            if len(msg.position) == 1:
                coupling.add(stamp, bag_time, ["rho_tau"], [float(msg.position[0])])
            continue
        if m.topic in joint and len(msg.position) == len(names):
            joint[m.topic].add(stamp, bag_time, names, msg.position.tolist())
        if len(msg.effort) == len(names) and names:
            effort[m.topic].add(stamp, bag_time, names, msg.effort.tolist())
    return {"joint": joint, "effort": effort, "coupling": coupling, "reference": reference,
            "description": description}


def plot_bag(bag: str | Path, out: str | Path, arm: Arm | None = None,
             snapshots: int = 12) -> PlotResult:
    """Draw the four axes of Appendix B from ``bag`` into ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bag, out = Path(bag), Path(out)
    data = _load(bag)
    joint: dict[str, _Series] = data["joint"]  # type: ignore[assignment]
    effort: dict[str, _Series] = data["effort"]  # type: ignore[assignment]
    coupling: _Series = data["coupling"]  # type: ignore[assignment]
    reference: _Series = data["reference"]  # type: ignore[assignment]
    drawn, notes = [], []

    q_topic = next((t for t in (JOINT_STATES, TRUE_STATE) if joint[t]), None)
    tau_topic = next((t for t in (JOINT_STATES, TRUE_STATE, ACTUATOR_ACTUATION,
                                  CONTROLLER_ACTUATION) if effort[t]), None)
    present = [s for s in (joint[q_topic] if q_topic else None,
                           effort[tau_topic] if tau_topic else None, coupling, reference) if s]
    t0 = float(present[0].times()[0]) if q_topic else \
        min((float(s.times()[0]) for s in present), default=0.0)

    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax_movie, ax_q, ax_c, ax_tau = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    fig.suptitle(f"{bag.name}: the run as Appendix B shows it")

    def note(ax, text: str) -> None:
        notes.append(text)
        ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, wrap=True,
                color="0.4")

    # q-axes ----------------------------------------------------------------------
    ax_q.set(title="joint angles", xlabel="t (s)", ylabel="q (deg)")
    if q_topic:
        s = joint[q_topic]
        t, q = s.times() - t0, np.degrees(s.values())
        lines = ax_q.plot(t, q)
        for line, name in zip(lines, s.names, strict=True):
            line.set_label(name)
        if reference:
            colors = {n: ln.get_color() for n, ln in zip(s.names, lines, strict=True)}
            tr, qr = reference.times() - t0, np.degrees(reference.values())
            for k, name in enumerate(reference.names):
                ax_q.plot(tr, qr[:, k], "--", color=colors.get(name, "k"), lw=1,
                          label=f"{name} reference")
        ax_q.legend(fontsize=8)
        ax_q.grid(alpha=0.3)
        drawn.append("q")
    else:
        note(ax_q, f"no joint angles: neither {JOINT_STATES} nor {TRUE_STATE} in the bag")

    # coupling-axes -----------------------------------------------------------------
    ax_c.set(title="coupling index", xlabel="t (s)", ylabel="rho_tau (3.37)")
    if coupling:
        ax_c.plot(coupling.times() - t0, coupling.values()[:, 0], color="C4")
        ax_c.grid(alpha=0.3)
        drawn.append("coupling")
    else:
        note(ax_c, f"no coupling index: {COUPLING} not in the bag")

    # tau-axes ------------------------------------------------------------------------
    ax_tau.set(title="joint torques", xlabel="t (s)", ylabel="tau (N m)")
    if tau_topic:
        s = effort[tau_topic]
        for k, name in enumerate(s.names):
            ax_tau.plot(s.times() - t0, s.values()[:, k], label=name)
        ax_tau.legend(fontsize=8, title=tau_topic, title_fontsize=7)
        ax_tau.grid(alpha=0.3)
        drawn.append("tau")
    else:
        note(ax_tau, "no torques: no joint states, true state or actuation in the bag")

    # movie-axes ----------------------------------------------------------------------
    ax_movie.set(title="the arm's motion", xlabel="x (m)", ylabel="y (m)")
    model = arm
    if model is None and data["description"]:
        try:
            lengths = lengths_from_urdf(str(data["description"]))
            model = Arm(links=tuple(Link(1.0, 0.0, float(ln), float(ln) / 2) for ln in lengths))
        except BagError as exc:
            note(ax_movie, str(exc))
    if q_topic and model is not None and model.n == joint[q_topic].values().shape[1]:
        s = joint[q_topic]
        t, Q = s.times() - t0, s.values()
        picks = np.unique(np.linspace(0, len(t) - 1, max(2, snapshots)).round().astype(int))
        cmap = plt.get_cmap("viridis")
        tips = np.array([model.tip(q) for q in Q[:: max(1, len(Q) // 2000)]])
        ax_movie.plot(tips[:, 0], tips[:, 1], color="0.6", lw=1, label="tip path")
        for k, i in enumerate(picks):
            pts = model.forward_kinematics(Q[i])
            color = cmap(k / max(1, len(picks) - 1))
            ax_movie.plot(pts[:, 0], pts[:, 1], "-o", color=color, ms=3, lw=2,
                          label=f"t = {t[i]:.2f} s" if k in (0, len(picks) - 1) else None)
        reach = float(model.lengths.sum()) * 1.05
        ax_movie.set(xlim=(-reach, reach), ylim=(-reach, reach), aspect="equal")
        ax_movie.plot([0], [0], "ks", ms=6)
        ax_movie.legend(fontsize=8)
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
                           f"{joint[q_topic].values().shape[1]}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return PlotResult(out, tuple(drawn), tuple(notes))
