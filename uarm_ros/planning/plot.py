"""Figures of chapter 5: the sensitivity map (5.1) and a plan (5.5-5.7). matplotlib, no pyplot
(so no GUI backend is ever needed); degrees on every axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Strategy
from uarm_ros.planning.errors import SingularGainError
from uarm_ros.planning.obstacles import Obstacles, link_points
from uarm_ros.planning.planner import Plan, all_motions
from uarm_ros.planning.sensitivity import SensitivityMap
from uarm_ros.planning.surfaces import surface_curve
from uarm_ros.units import deg_to_rad, rad_to_deg

Array = NDArray[np.float64]

_COLOURS = {Strategy.A: "tab:blue", Strategy.P: "tab:red", Strategy.AP: "tab:purple"}


def _save(fig: Figure, path: str | Path) -> None:
    FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=120)


def plot_sensitivity_map(smap: SensitivityMap, path: str | Path,
                         levels: tuple[float, ...] = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2)) -> None:
    """Figure 5.1: contour curves of max |S| vs displacement and average speed."""
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot(1, 1, 1)
    x = rad_to_deg(np.abs(smap.displacements))
    y = rad_to_deg(smap.speeds)
    cs = ax.contour(x, y, smap.max_abs_s.T, levels=list(levels), colors="k", linewidths=1.0)
    ax.clabel(cs, fmt=lambda v: f"{v:g}", fontsize=8)
    joints = ", ".join(str(j) for j in smap.motion.controlled_joints)
    ax.set_xlabel(f"displacement of joint(s) {joints} (deg)")
    ax.set_ylabel("average speed (deg/s)")
    ax.set_title(f"max |S| (N m) along ideal {smap.motion.strategy.value} motions from "
                 f"{np.round(rad_to_deg(smap.q0), 1).tolist()} deg")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def _draw_workspace(ax: Axes, plan: Plan, executed: Array | None = None) -> None:
    obstacles: Obstacles = plan.obstacles
    for k, ob in enumerate(obstacles.items):
        ax.add_patch(Polygon(ob.polygon, closed=True, facecolor="0.75", edgecolor="k"))
        c = ob.polygon.mean(axis=0)
        ax.text(c[0], c[1], ob.name or f"obstacle {k + 1}", ha="center", va="center",
                fontsize=7)
    vias = plan.via_points
    pts = link_points(plan.arm, vias)
    shades = np.linspace(0.15, 0.85, len(vias))
    for i, (p, g) in enumerate(zip(pts, shades, strict=True)):
        colour = (g, g, 1.0 - 0.6 * g)
        ax.plot(p[:, 0], p[:, 1], "-o", color=colour, lw=2.5, ms=3)
        label = "start" if i == 0 else ("goal" if i == len(vias) - 1 else str(i))
        ax.annotate(label, p[-1], fontsize=7, xytext=(3, 3), textcoords="offset points")
    tips = link_points(plan.arm, plan.path)[:, -1]
    ax.plot(tips[:, 0], tips[:, 1], ":", color="0.3", lw=1)
    if executed is not None:
        pts_ex = link_points(plan.arm, executed)
        ax.plot(pts_ex[:, -1, 0], pts_ex[:, -1, 1], "-", color="k", lw=0.8,
                label="executed tip path")
        ax.plot(pts_ex[-1, :, 0], pts_ex[-1, :, 1], "--o", color="k", lw=1.2, ms=2,
                label="executed end")
        ax.legend(fontsize=7, loc="lower left")
    ax.plot([0], [0], "ks", ms=6)
    ax.set_aspect("equal")
    reach = float(np.sum(plan.arm.lengths)) * 1.1
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    letters = " ".join(plan.strategies) or "(no motion)"
    ax.set_title(f"workspace: the arm at the via points ({letters})")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw_cspace(ax: Axes, plan: Plan, spacing_deg: float, executed: Array | None = None) -> None:
    cmap = plan.cspace
    lim = rad_to_deg(plan.arm.joint_limits())
    if cmap is not None:
        ext = (float(rad_to_deg(cmap.axes[0][0])), float(rad_to_deg(cmap.axes[0][-1])),
               float(rad_to_deg(cmap.axes[1][0])), float(rad_to_deg(cmap.axes[1][-1])))
        ax.imshow(cmap.collision.T, origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=1.6,
                  aspect="auto", interpolation="nearest")
    # A and P surfaces through a grid of configurations (Figure 5.2)
    arm = plan.arm
    for motion in all_motions(plan.roles):
        c = motion.controlled[0]
        other = 1 - c
        style = "--" if motion.strategy is Strategy.A else "-"
        ticks = np.arange(-360.0, 360.0 + 1e-9, spacing_deg)
        for k in ticks:
            q = np.zeros(2)
            q[other] = deg_to_rad(k)
            q[c] = deg_to_rad(float(np.clip(0.0, lim[c, 0], lim[c, 1])))   # through q_c = 0
            if not (lim[other, 0] <= k <= lim[other, 1]):
                continue
            try:
                curve = surface_curve(arm, motion, q, step=float(deg_to_rad(1.0)))
            except (SingularGainError, ValueError):
                continue
            d = rad_to_deg(curve.q)
            ax.plot(d[:, 0], d[:, 1], style, color="0.55", lw=0.6)
    for seg in plan.segments:
        d = rad_to_deg(seg.path)
        ax.plot(d[:, 0], d[:, 1], "-", color=_COLOURS[seg.strategy], lw=2.5)
    if executed is not None:
        e = rad_to_deg(executed)
        ax.plot(e[:, 0], e[:, 1], "-", color="k", lw=0.9, label="executed (closed loop)")
        ax.legend(fontsize=7, loc="lower left")
    v = rad_to_deg(plan.via_points)
    ax.plot(v[1:-1, 0], v[1:-1, 1], "o", mfc="none", mec="k", ms=9, mew=1.5)
    ax.plot(v[[0, -1], 0], v[[0, -1], 1], "kx", ms=10, mew=2)
    for seg in plan.segments:
        mid = rad_to_deg(seg.path[len(seg.path) // 2])
        ax.annotate(seg.strategy.value, (float(mid[0]), float(mid[1])), fontsize=9, fontweight="bold",
                    xytext=(4, 4), textcoords="offset points", color=_COLOURS[seg.strategy])
    pad = 15.0
    for j, span in ((0, ax.axvspan), (1, ax.axhspan)):
        span(lim[j, 0] - pad, lim[j, 0], color="tab:orange", alpha=0.25, lw=0)
        span(lim[j, 1], lim[j, 1] + pad, color="tab:orange", alpha=0.25, lw=0)
    ax.text(lim[0, 1] + pad / 2, 0.0, "joint limit", rotation=90, ha="center", va="center",
            fontsize=7)
    ax.set_xlim(lim[0, 0] - pad, lim[0, 1] + pad)
    ax.set_ylim(lim[1, 0] - pad, lim[1, 1] + pad)
    ax.set_xlabel("q1 (deg)")
    ax.set_ylabel("q2 (deg)")
    ax.set_title("CCS: obstacles (grey), joint limits (orange), A (dashed) and P (full)\n"
                 "surfaces, the path (A blue, P red) and its via points (circles)", fontsize=10)


def _arc(path: Array) -> Array:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def _draw_joints(ax: Axes, plan: Plan, executed: Array | None = None) -> None:
    path = plan.path
    s = _arc(path)
    d = rad_to_deg(path)
    for j in range(plan.arm.n):
        ax.plot(rad_to_deg(s), d[:, j], label=f"q{j + 1}")
    if executed is not None:
        se, de = rad_to_deg(_arc(executed)), rad_to_deg(executed)
        for j in range(plan.arm.n):
            ax.plot(se, de[:, j], "--", color="k", lw=0.8,
                    label="executed (against its own path length)" if j == 0 else None)
    ends = np.cumsum([seg.length for seg in plan.segments])
    for e, seg in zip(ends, plan.segments, strict=True):
        ax.axvline(float(rad_to_deg(e)), color="0.7", lw=0.8)
        ax.annotate(seg.strategy.value, (float(rad_to_deg(e - seg.length / 2)), 0.0),
                    ha="center", fontsize=9, color=_COLOURS[seg.strategy])
    ax.set_xlabel("path length (deg)")
    ax.set_ylabel("joint angle (deg)")
    ax.legend(fontsize=8)
    ax.set_title("joint angles along the plan (Figure 5.7)")


def plot_plan(plan: Plan, path: str | Path, surface_spacing_deg: float = 20.0,
              executed: ArrayLike | None = None) -> None:
    """Figures 5.5-5.6 for 2 joints (C-space with obstacles, surfaces and path; the arm at the
    via points among the obstacles); for more joints the joint angles along the plan
    (Figure 5.7) and the workspace. ``executed`` (N, n) rad: an executed path (e.g. the
    closed loop's samples) drawn over both, in black."""
    ex = None
    if executed is not None:
        ex = np.atleast_2d(np.asarray(executed, dtype=float))
        if ex.ndim != 2 or ex.shape[1] != plan.arm.n:
            raise ValueError(f"executed: expected (N, {plan.arm.n}) configurations, got "
                             f"{ex.shape}")
    fig = Figure(figsize=(7.0, 11.0))
    top = fig.add_subplot(2, 1, 1)
    if plan.arm.n == 2:
        _draw_cspace(top, plan, surface_spacing_deg, ex)
    else:
        _draw_joints(top, plan, ex)
    _draw_workspace(fig.add_subplot(2, 1, 2), plan, ex)
    fig.tight_layout()
    _save(fig, path)
