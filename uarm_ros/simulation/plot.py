"""Figure 4.5 for a simulated run: joint angles history, torque history, the configuration
space trajectory and the phase plane trajectory, with 'X' marks at the initial and final
states (as the text's figure), dashed set-points and a dotted line at each lock.

The configuration space path is the plane q1 x q2 for two joints and a 3-D path for three
(every pair otherwise: q1 x qk). The phase plane is the error q^d - q against its rate for
every joint (deg, deg/s): the reaching phase and the sliding mode of each (Figure 4.4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uarm_ros.control.goals import EventKind
from uarm_ros.simulation.run import CartesianResult, SimulationResult


def plot_ptp(result: SimulationResult, out: str | Path, title: str | None = None) -> Path:
    """Draw Figure 4.5's four graphs of ``result`` (recorded with its trace) into ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trace
    if tr is None:
        raise ValueError("the result has no trace: simulate with record=True to plot it")
    out = Path(out)
    n = result.arm.n
    t = tr.t
    q = np.degrees(tr.q)
    goal = np.degrees(result.q_goal)
    fig = plt.figure(figsize=(12, 9))
    gs = fig.add_gridspec(3, 2, height_ratios=[1, 1, 1.35])
    ax_q = fig.add_subplot(gs[0, :])
    ax_tau = fig.add_subplot(gs[1, :], sharex=ax_q)
    three_d = n == 3
    ax_c = fig.add_subplot(gs[2, 0], projection="3d" if three_d else None)
    ax_p = fig.add_subplot(gs[2, 1])
    colors = [f"C{j}" for j in range(n)]
    seq = "{" + ",".join(str(j) for j in result.sequence_joints) + "}"
    fig.suptitle(title or (
        f"{result.arm.name} {result.roles.label()}, sequence {seq}, du = {list(result.du)}, "
        f"{result.plant} plant, {result.sensor} sensor"))

    locks = [e for e in result.events if e.kind in (EventKind.LOCK, EventKind.REACHED)]
    for j in range(n):
        ax_q.plot(t, q[:, j], color=colors[j], label=f"joint {j + 1}")
        ax_q.axhline(goal[j], color=colors[j], ls="--", lw=0.8)
    for e in locks:
        if e.joint is not None:
            ax_q.axvline(e.t, color=colors[e.joint - 1], ls=":", lw=1)
    ax_q.set(ylabel="q (deg)", title="joint angles (dashed: set-points; dotted: reached/locked)")
    ax_q.legend(fontsize=8, loc="best")
    ax_q.grid(alpha=0.3)

    for j in result.roles.active:
        ax_tau.plot(t, tr.tau[:, j], color=colors[j], label=f"joint {j + 1} (applied)")
    ax_tau.set(xlabel="t (s)", ylabel="tau (N m)", title="torques")
    ax_tau.legend(fontsize=8)
    ax_tau.grid(alpha=0.3)

    if three_d:
        ax_c.plot(q[:, 0], q[:, 1], q[:, 2], color="C7")
        ax_c.plot([q[0, 0]], [q[0, 1]], [q[0, 2]], "kx", ms=9, mew=2)
        ax_c.plot([q[-1, 0]], [q[-1, 1]], [q[-1, 2]], "rx", ms=9, mew=2)
        ax_c.set(xlabel="q1 (deg)", ylabel="q2 (deg)", zlabel="q3 (deg)")
    else:
        for k in range(1, n):
            ax_c.plot(q[:, 0], q[:, k], color=colors[k], label=f"q1 x q{k + 1}" if n > 2 else None)
            ax_c.plot(q[0, 0], q[0, k], "kx", ms=10, mew=2)
            ax_c.plot(q[-1, 0], q[-1, k], "rx", ms=10, mew=2)
        ax_c.set(xlabel="q1 (deg)", ylabel="q2 (deg)" if n == 2 else "qk (deg)")
        ax_c.grid(alpha=0.3)
        if n > 2:
            ax_c.legend(fontsize=8)
    ax_c.set_title("configuration space (x: start black, end red)")

    err = goal[None, :] - q
    derr = -np.degrees(tr.qd)
    for j in range(n):
        ax_p.plot(err[:, j], derr[:, j], color=colors[j], label=f"joint {j + 1}")
        ax_p.plot(err[0, j], derr[0, j], "kx", ms=9, mew=2)
        ax_p.plot(err[-1, j], derr[-1, j], "rx", ms=9, mew=2)
    ax_p.set(xlabel="error q^d - q (deg)", ylabel="error rate (deg/s)", title="phase plane")
    ax_p.legend(fontsize=8)
    ax_p.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_cartesian(result: CartesianResult, out: str | Path, title: str | None = None) -> Path:
    """Figures 4.16/4.17: the active Cartesian coordinate desired and simulated, and the error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig, (ax_x, ax_e) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    names = result.motion.coordinate_names
    fig.suptitle(title or f"{result.arm.name}: Cartesian control of {names}, du = {list(result.du)}")
    for k, name in enumerate(names):
        ax_x.plot(result.t, result.x_d[:, k], "--", color="k", lw=1, label=f"{name} desired")
        ax_x.plot(result.t, result.x[:, k], color=f"C{k}", label=f"{name} simulated")
        ax_e.plot(result.t, result.error[:, k] * 1e3, color=f"C{k}", label=f"{name}_d - {name}")
    ax_x.set(ylabel="m", title="active Cartesian coordinate")
    ax_e.set(xlabel="t (s)", ylabel="mm", title="error along the trajectory")
    for ax in (ax_x, ax_e):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
