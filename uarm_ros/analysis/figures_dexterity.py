"""Figures 2.2, 2.4, 2.5 and 2.8 of the dissertation, and a plot of any DexterityResult
(matplotlib, written to a file through a pyplot-free Figure: no display needed). Angles
are drawn in degrees (the user edge); joints are numbered 1-based."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uarm_ros.analysis.dexterity import DexterityError, DexterityResult, optimal_lock
from uarm_ros.model import Arm
from uarm_ros.units import rad_to_deg

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Example 2.2: the Cartesian points of Figures 2.4 and 2.5 (m).
POINTS_2_4: tuple[tuple[float, float], ...] = ((0.3, 0.3),)
POINTS_2_5: tuple[tuple[float, float], ...] = ((-0.3, 0.3), (-0.3, 0.6), (-0.6, 0.3), (-0.6, 0.6))

_LABEL = {
    "workspace": r"relative workspace loss $\tilde V_{I_p}$ (2.4)",
    "reachability": r"relative reachability loss $\tilde d_{I_p}$ (2.10)",
    "manipulability": r"averaged manipulability loss $\bar J_{w_{I_p}}$ (2.3)",
}
_FIGURE = {"workspace": "as Figure 2.2", "reachability": "as Figures 2.4/2.5",
           "manipulability": "as Figure 2.8"}


def _figure(**kw: object) -> Figure:
    from matplotlib.figure import Figure

    return Figure(**kw)  # type: ignore[arg-type]


def _joints(p: Sequence[int]) -> str:
    return ",".join(str(j + 1) for j in p)


def _angle_axis(ax: Any, lo_deg: float, hi_deg: float, label: str) -> None:
    from matplotlib.ticker import MultipleLocator

    ax.set_xlim(lo_deg, hi_deg)
    ax.set_xlabel(label)
    ax.xaxis.set_major_locator(MultipleLocator(45 if hi_deg - lo_deg > 180 else 30))
    ax.grid(True, alpha=0.3)


_STYLES = ("-", "--", ":", "-.")


def _curve(ax: Any, result: DexterityResult, label: str | None = None,
           mark_reachable: bool = True, style: int = 0) -> None:
    """One passive joint: the loss against its locking angle, the optimum marked.
    Successive curves get their own dash style so that coinciding curves stay visible."""
    x = rad_to_deg(result.grid[0])
    assert result.loss is not None
    line = ax.plot(x, result.loss, label=label, ls=_STYLES[style % len(_STYLES)],
                   lw=2.2 - 0.4 * (style % 3))[0]
    opt = float(rad_to_deg(result.optimal_lock[0]))
    ax.plot([opt], [result.loss_at_optimum], "o", color=line.get_color())
    if result.indifferent:
        text = "any angle (constant)"
    else:
        text = f"$q^*$ = {opt:.1f} deg"
    ax.annotate(text, (opt, result.loss_at_optimum), textcoords="offset points",
                xytext=(6, 8), fontsize=8, color=line.get_color(),
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    if mark_reachable and result.reachable is not None:
        for k, (lo, hi) in enumerate(result.reachable):
            lo_d, hi_d = float(rad_to_deg(lo)), float(rad_to_deg(hi))
            ax.axvspan(lo_d, hi_d, color="C2", alpha=0.12,
                       label="all points reachable" if k == 0 else None)
            for edge in (lo_d, hi_d):
                ax.axvline(edge, color="C2", lw=0.8, ls="--")
            ax.annotate(f"[{lo_d:.1f}, {hi_d:.1f}] deg", ((lo_d + hi_d) / 2, 1.02),
                        ha="center", fontsize=8, color="C2")


def plot_result(arm: Arm, result: DexterityResult, path: str | Path, *,
                title: str | None = None) -> Path:
    """Draw a DexterityResult: the loss against the locking angle (one passive joint,
    with the optimum and, for reachability, the reachable ranges) or over the two
    locking angles (an image with the optimum marked). Returns the path written."""
    n_p = len(result.passive)
    if result.loss is None or n_p > 2:
        raise DexterityError(
            f"{n_p} passive joints were searched without a grid; only one or two can be drawn")
    fig = _figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    label = _LABEL[result.measure]
    head = title or (f"{_FIGURE[result.measure]}: {result.measure} loss, joint(s) "
                     f"{_joints(result.passive)} passive, {arm.name}")
    if n_p == 1:
        _curve(ax, result)
        lo, hi = (float(v) for v in rad_to_deg(result.grid[0][[0, -1]]))
        _angle_axis(ax, lo, hi, f"locking angle $q_{result.passive[0] + 1}$ (deg)")
        ax.set_ylabel(label)
        ax.set_ylim(-0.02, 1.08)
        if result.reachable is not None:
            ax.legend(loc="center left", fontsize=8)
    else:
        gx, gy = (rad_to_deg(g) for g in result.grid)
        image = ax.pcolormesh(gy, gx, result.loss, shading="nearest", cmap="viridis")
        if result.reachable_mask is not None and not result.reachable_mask.all():
            ax.contour(gy, gx, result.reachable_mask.astype(float), levels=[0.5], colors="white",
                       linewidths=0.8)
        opt = rad_to_deg(result.optimal_lock)
        ax.plot([opt[1]], [opt[0]], "o", color="C3")
        ax.set_xlabel(f"locking angle $q_{result.passive[1] + 1}$ (deg)")
        ax.set_ylabel(f"locking angle $q_{result.passive[0] + 1}$ (deg)")
        fig.colorbar(image, ax=ax, label=label)
    ax.set_title(f"{head}\nloss at optimum {result.loss_at_optimum:.4f}", fontsize=10)
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def plot_reachability(result: DexterityResult, path: str | Path, *,
                      title: str | None = None, arm_name: str = "") -> Path:
    """Figures 2.4/2.5 style: the relative reachability loss against the one passive
    joint's locking angle, with the optimum and the reachable ranges marked."""
    if result.measure != "reachability" or len(result.passive) != 1:
        raise DexterityError(
            f"plot_reachability draws a reachability result with one passive joint, got "
            f"{result.measure!r} with {len(result.passive)}")
    assert result.points is not None
    pts = "; ".join(f"({x:g}, {y:g})" for x, y in result.points)
    fig = _figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    _curve(ax, result)
    lo, hi = (float(v) for v in rad_to_deg(result.grid[0][[0, -1]]))
    _angle_axis(ax, lo, hi, f"locking angle $q_{result.passive[0] + 1}$ (deg)")
    ax.set_ylabel(_LABEL["reachability"])
    ax.set_ylim(-0.02, 1.1)
    ax.legend(loc="center left", fontsize=8)
    head = title or "reachability loss"
    ax.set_title(f"{head}{', ' + arm_name if arm_name else ''}\nX = {{{pts}}} m, "
                 f"joint {result.passive[0] + 1} passive", fontsize=10)
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out


def figure_2_2(arm: Arm, path: str | Path, *, grid: int | None = None) -> list[DexterityResult]:
    """Relative workspace loss (2.4) against the locking angle, one curve for each choice
    of the single passive joint (Figure 2.2). Returns the results drawn."""
    results = [optimal_lock(arm, (j,), "workspace", grid=grid) for j in range(arm.n)]
    fig = _figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    for k, r in enumerate(results):
        _curve(ax, r, label=f"joint {r.passive[0] + 1} passive", style=k)
    lo = min(float(rad_to_deg(r.grid[0][0])) for r in results)
    hi = max(float(rad_to_deg(r.grid[0][-1])) for r in results)
    _angle_axis(ax, lo, hi, "locking angle of the passive joint $q_p$ (deg)")
    ax.set_ylabel(_LABEL["workspace"])
    ax.set_ylim(-0.02, 1.05)
    ax.legend(loc="upper center", fontsize=9)
    ax.set_title(f"Figure 2.2: relative workspace loss, one passive joint, {arm.name}",
                 fontsize=10)
    fig.savefig(Path(path), dpi=120)
    return results


def figure_2_4(arm: Arm, path: str | Path) -> DexterityResult:
    """Example 2.2, Figure 2.4: X = (0.3, 0.3), joint 1 passive."""
    result = optimal_lock(arm, (0,), "reachability", POINTS_2_4)
    plot_reachability(result, path, title="Figure 2.4: relative reachability loss",
                      arm_name=arm.name)
    return result


def figure_2_5(arm: Arm, path: str | Path) -> DexterityResult:
    """Example 2.2, Figure 2.5: four points, joint 1 passive."""
    result = optimal_lock(arm, (0,), "reachability", POINTS_2_5)
    plot_reachability(result, path, title="Figure 2.5: relative reachability loss",
                      arm_name=arm.name)
    return result


def figure_2_8(arm: Arm, path: str | Path, *, passive_joints: Sequence[int] = (1, 2),
               grid: int | None = None, points_per_joint: int | None = None
               ) -> list[DexterityResult]:
    """Averaged relative manipulability loss (2.3), (2.24) against the locking angle for
    joint 2 or joint 3 passive (0-based ``passive_joints``; Figure 2.8)."""
    bad = [j for j in passive_joints if not 0 <= j < arm.n]
    if bad:
        raise DexterityError(
            f"passive_joints: {bad} out of range; 0-based indices 0..{arm.n - 1}")
    results = [optimal_lock(arm, (j,), "manipulability", grid=grid,
                            points_per_joint=points_per_joint) for j in passive_joints]
    fig = _figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    for k, r in enumerate(results):
        _curve(ax, r, label=f"joint {r.passive[0] + 1} passive", style=k)
    lo = min(float(rad_to_deg(r.grid[0][0])) for r in results)
    hi = max(float(rad_to_deg(r.grid[0][-1])) for r in results)
    _angle_axis(ax, lo, hi, "locking angle of the passive joint $q_p$ (deg)")
    ax.set_ylabel(_LABEL["manipulability"])
    ax.set_ylim(-0.02, 1.05)
    ax.legend(loc="upper center", fontsize=9)
    n_avg = results[0].average_grid
    ax.set_title(f"Figure 2.8: average relative manipulability loss, {arm.name}\n"
                 f"midpoint grid of {n_avg} angles per averaged joint", fontsize=10)
    fig.savefig(Path(path), dpi=120)
    return results
