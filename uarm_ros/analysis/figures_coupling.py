"""Figures 3.3 and 3.4 of the dissertation, and a plot of any CouplingStats (matplotlib;
written to a file through a pyplot-free Figure, so no display is needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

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


_SYMBOL = {"acceleration": r"\rho_\alpha", "torque": r"\rho_\tau"}
_EQUATION = {"acceleration": "(3.27)", "torque": "(3.37)"}


def _image_panel(ax: Any, s: CouplingStats, vmin: float, vmax: float, title: str,
                 fixed: str = "") -> Any:
    """The index over (q2, q3) in degrees; for n > 3 the slice through s.q_max."""
    from matplotlib.ticker import MultipleLocator

    values = s.values
    if values.ndim > 2:
        rest = tuple(int(np.argmin(np.abs(ax_ - s.q_max[k + 3])))
                     for k, ax_ in enumerate(s.axes[2:]))
        values = values[(slice(None), slice(None), *rest)]  # type: ignore[arg-type]
    q2, q3 = (rad_to_deg(x) for x in s.axes[:2])
    image = ax.pcolormesh(q3, q2, values, shading="nearest", cmap="viridis",
                          vmin=vmin, vmax=vmax)
    if np.ptp(values) > 0:
        ax.contour(q3, q2, values, levels=8, colors="white", linewidths=0.5, alpha=0.6)
    ax.set_title(f"{title}\nmax {s.max:.4f}, min {s.min:.4f}, avg {s.avg:.4f}{fixed}",
                 fontsize=10)
    ax.set_xlabel("$q_3$ (deg)")
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(MultipleLocator(90))
    ax.yaxis.set_major_locator(MultipleLocator(90))
    return image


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
        title = (f"$\\rho_{{\\alpha,{i}}}$: $I_a$={_sets(s.active)},"
                 f" $I_p$={_sets(s.unlocked)}")
        image = _image_panel(ax, s, vmin, vmax, title)
    axes[0].set_ylabel("$q_2$ (deg)")
    assert image is not None
    fig.colorbar(image, ax=list(axes), label=r"acceleration coupling index $\rho_\alpha$ (3.27)",
                 shrink=0.9)
    fig.suptitle(f"Figure 3.3: acceleration coupling index, {arm.name}, grid {grid} per joint")
    fig.savefig(Path(path), dpi=120)
    return stats


def plot_stats(stats: CouplingStats, path: str | Path) -> Path:
    """Draw one CouplingStats over the joint space: a curve over q2 (2 links), an image
    over (q2, q3) (3 links; for more links the slice through the maximum). Degrees."""
    fig = _figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.subplots()
    sym, eq = _SYMBOL[stats.kind], _EQUATION[stats.kind]
    title = f"${sym}$: $I_a$={_sets(stats.active)}, $I_u$={_sets(stats.unlocked)}"
    if stats.values.ndim == 1:
        ax.plot(rad_to_deg(stats.axes[0]), stats.values)
        ax.set_xlabel("$q_2$ (deg)")
        ax.set_ylabel(f"${sym}$ {eq}")
        ax.set_title(f"{title}\nmax {stats.max:.4f}, min {stats.min:.4f}, avg {stats.avg:.4f}",
                     fontsize=10)
        ax.grid(True, alpha=0.3)
    else:
        fixed = ""
        if stats.values.ndim > 2:
            fixed = "\nslice at " + ", ".join(
                f"q{k + 1} = {v:.0f} deg" for k, v in enumerate(rad_to_deg(stats.q_max))
                if k >= 3)
        image = _image_panel(ax, stats, stats.min, stats.max, title, fixed)
        ax.set_ylabel("$q_2$ (deg)")
        fig.colorbar(image, ax=ax, label=f"${sym}$ {eq}", shrink=0.9)
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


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
