"""Figures 3.3 and 3.4 of the dissertation (matplotlib, written to a file; Agg-safe)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.analysis.coupling import (
    CouplingStats,
    IndexSweep,
    coupling_stats,
    example_3_3_arm,
    global_index_sweep,
)
from uarm_ros.model import Arm, Link
from uarm_ros.units import rad_to_deg

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Example 3.2: the three placements of two actuators on a 3-link arm (0-based).
PLACEMENTS_3_2: tuple[tuple[tuple[int, ...], tuple[int, ...]], ...] = (
    ((0, 1), (2,)), ((0, 2), (1,)), ((1, 2), (0,)),
)


def _figure(**kw: object) -> Figure:
    """A pyplot-free Figure (no global state, no display needed; saved through Agg)."""
    from matplotlib.figure import Figure

    return Figure(**kw)  # type: ignore[arg-type]


def _sets(idx: Sequence[int]) -> str:
    return "{" + ",".join(str(i + 1) for i in idx) + "}"


def figure_3_3(arm: Arm, path: str | Path, grid: int = 181,
               placements: Sequence[tuple[Sequence[int], Sequence[int]]] = PLACEMENTS_3_2
               ) -> list[CouplingStats]:
    """rho_alpha over (q2, q3) for each actuator placement of Example 3.2 (Figure 3.3).

    One panel per placement (default {1,2}, {1,3}, {2,3}; the remaining joint passive
    and unlocked), one colour scale shared by the panels, axes in degrees. The region
    is the arm's joint limits (else [-180, 180) deg). Returns the statistics drawn.
    """
    if arm.n != 3:
        raise ValueError(f"figure 3.3 is drawn over (q2, q3): needs a 3-link arm, got {arm.n}")
    stats = [coupling_stats(arm, a, u, "acceleration", grid) for a, u in placements]
    vmin = min(s.min for s in stats)
    vmax = max(s.max for s in stats)
    fig = _figure(figsize=(4.2 * len(stats) + 1.2, 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(stats), sharey=True))
    image = None
    for i, (ax, s) in enumerate(zip(axes, stats, strict=True), start=1):
        q2, q3 = (rad_to_deg(x) for x in s.axes)
        image = ax.pcolormesh(q3, q2, s.values, shading="nearest", cmap="viridis",
                              vmin=vmin, vmax=vmax)
        ax.contour(q3, q2, s.values, levels=8, colors="white", linewidths=0.5, alpha=0.6)
        ax.set_title(f"$\\rho_{{\\alpha,{i}}}$: $I_a$={_sets(s.active)}, $I_p$={_sets(s.unlocked)}"
                     f"\nmax {s.max:.4f}, min {s.min:.4f}, avg {s.avg:.4f}", fontsize=10)
        ax.set_xlabel("$q_3$ (deg)")
        ax.set_aspect("equal")
        ax.set_xticks(np.arange(-180, 181, 90))
        ax.set_yticks(np.arange(-180, 181, 90))
    axes[0].set_ylabel("$q_2$ (deg)")
    fig.colorbar(image, ax=list(axes), label=r"acceleration coupling index $\rho_\alpha$ (3.27)",
                 shrink=0.9)
    fig.suptitle(f"Figure 3.3: acceleration coupling index, {arm.name}, grid {grid} per joint")
    out = Path(path)
    fig.savefig(out, dpi=120)
    return stats


def figure_3_4(path: str | Path, lc2: ArrayLike | None = None, grid: int = 72,
               base: Arm | None = None) -> IndexSweep:
    """Global acceleration coupling index (3.28) against lc2 (Example 3.3, Figure 3.4).

    ``base`` is the 2-link arm whose link 2 com is swept (default: Example 3.3's arm,
    :func:`example_3_3_arm`); joint 1 active, joint 2 passive. ``lc2`` defaults to
    0..l2 in 1 mm steps. The best sampled value is marked. Returns the sweep drawn.
    """
    if base is None:
        base = example_3_3_arm()
    if base.n != 2:
        raise ValueError(f"figure 3.4 sweeps a 2-link arm, got {base.n} links")
    l2 = base.links[1].length
    values = np.linspace(0.0, l2, int(round(l2 * 1000)) + 1) if lc2 is None else lc2

    def make(x: float) -> Arm:
        k = base.links[1]
        return base.replace(links=(base.links[0], Link(k.mass, k.inertia, k.length, x)))

    sweep = global_index_sweep(make, values, (0,), (1,), "acceleration", grid)
    fig = _figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(sweep.values, sweep.global_index, color="C0")
    ax.plot([sweep.best_value], [sweep.best_global_index], "o", color="C3")
    ax.annotate(f"max {sweep.best_global_index:.3f}\nat $l_{{c2}}$ = {sweep.best_value:.3f} m",
                (sweep.best_value, sweep.best_global_index), textcoords="offset points",
                xytext=(70, -12), arrowprops={"arrowstyle": "-", "color": "0.4"},
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})
    ax.set_xlabel("$l_{c2}$ (m)")
    ax.set_ylabel(r"global coupling index $\rho_\alpha^g$ (3.28)")
    ax.set_title("Figure 3.4: Example 3.3, joint 1 active, joint 2 passive")
    ax.grid(True, alpha=0.3)
    fig.savefig(Path(path), dpi=120)
    return sweep
