"""A tour of Cartesian points (Example 4.4) drawn: the points and the arm at each of them in the
workspace (Figure 4.15's kind), and the energy W_i (4.45) of every sequence per motion with
the optimiser's choice marked (Tables 4.15/4.16 as bars)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uarm_ros.model.inverse_kinematics import reach_radii
from uarm_ros.simulation.cartesian_tour import TourResult


def plot_tour(result: TourResult, out: str | Path) -> Path:
    """Draw the tour into ``out`` (PNG): left the workspace, right the energies."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    arm = result.arm
    fig, (ax_w, ax_e) = plt.subplots(1, 2, figsize=(14, 6.5),
                                     gridspec_kw={"width_ratios": [1, 1.4]})
    fig.suptitle(f"tour {result.tour.name!r}: {result.tour.motions} PTP motions of {arm.name} "
                 f"on the {result.plant} plant (dt = {result.dt * 1e3:g} ms); "
                 f"{result.wrong_choices} wrong choice(s) of {result.compared}")

    r_min, r_max = reach_radii(arm)
    ang = np.linspace(0, 2 * np.pi, 361)
    for r, style in ((r_max, "--"), (r_min, ":")):
        if r > 1e-6 * r_max:
            ax_w.plot(r * np.cos(ang), r * np.sin(ang), "k", ls=style, lw=0.8)
    cmap = plt.get_cmap("viridis")
    P = result.tour.points
    for k, q in enumerate(result.configurations):
        joints = arm.forward_kinematics(q)
        ax_w.plot(joints[:, 0], joints[:, 1], "-o", color=cmap(k / max(1, len(P) - 1)),
                  lw=1.0, ms=2.5, alpha=0.45)
    for k in range(len(P) - 1):
        ax_w.annotate("", xy=P[k + 1], xytext=P[k],
                      arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 0.8})
    ax_w.scatter(P[:, 0], P[:, 1], c=[cmap(k / max(1, len(P) - 1)) for k in range(len(P))],
                 zorder=3, s=28, edgecolors="k", linewidths=0.5)
    for k, (x, y) in enumerate(P, start=1):
        ax_w.annotate(str(k), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax_w.plot(0, 0, "ks", ms=6)
    ax_w.set(aspect="equal", xlabel="x (m)", ylabel="y (m)",
             title="points in visiting order, the arm at each (dashed: reach)")
    ax_w.grid(alpha=0.3)

    names = [f"S{k + 1} = {s}" for k, s in enumerate(result.sequences)]
    width = 0.8 / len(result.sequences)
    x = np.arange(len(result.motions))
    top = max([r.energy for m in result.motions for r in m.runs if r.ok] or [1.0])
    for s, label in enumerate(result.sequences):
        heights = np.array([m.run(label).energy if m.run(label).ok else np.nan
                            for m in result.motions])
        xs = x - 0.4 + width * (s + 0.5)
        ax_e.bar(xs, heights, width, color=f"C{s}", label=names[s])
        failed = [i for i, m in enumerate(result.motions) if not m.run(label).ok]
        if failed:
            ax_e.plot(xs[failed], np.full(len(failed), 0.05 * top), "x", color=f"C{s}", ms=9,
                      mew=2, label=f"{label} failed")
        chosen = [i for i, m in enumerate(result.motions) if m.chosen == label and m.run(label).ok]
        ax_e.plot(xs[chosen], heights[chosen] + 0.03 * top, "v", color="k", ms=5,
                  label="chosen (4.42)" if s == 0 else None)
    ax_e.set_xticks(x, [f"{m.index + 1}-{m.index + 2}" for m in result.motions], rotation=60,
                    fontsize=8)
    for tick, m in zip(ax_e.get_xticklabels(), result.motions, strict=True):
        if m.wrong:
            tick.set_color("red")
    ax_e.set(ylabel="W_i (N m)", xlabel="motion (red: the optimiser's choice was not the "
             "cheapest)", title="energy (4.45) per motion and sequence")
    ax_e.legend(fontsize=8)
    ax_e.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
