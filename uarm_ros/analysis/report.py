"""The design report of an arm: where to put actuators and where to lock passive joints.

For every placement of ``n_a`` actuators (and, with more passive joints than
actuators, every choice of n_a unlocked passive joints, the rest locked) the
coupling indices rho_alpha (3.27) and rho_tau (3.37) over the joint space; for
every single passive joint the optimal locking angles of chapter 2. Plots of
Figures 2.2, 2.8, 3.3-style maps go to a folder.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from uarm_ros.analysis import coupling, dexterity
from uarm_ros.model import Arm
from uarm_ros.units import rad_to_deg


@dataclass(frozen=True)
class CouplingRow:
    active: tuple[int, ...]     # 1-based, for display
    unlocked: tuple[int, ...]
    locked: tuple[int, ...]
    kind: str
    max: float
    min: float
    avg: float
    global_index: float


@dataclass(frozen=True)
class DexterityRow:
    passive: int                # 1-based
    measure: str
    optimal_lock_deg: float
    loss_at_optimum: float
    indifferent: bool


@dataclass(frozen=True)
class DesignReport:
    arm: str
    n_a: int
    grid: int
    coupling: tuple[CouplingRow, ...]
    dexterity: tuple[DexterityRow, ...]
    plots: tuple[Path, ...]
    seconds: float

    def best_placement(self, kind: str = "torque") -> CouplingRow:
        """The row with the largest global index of ``kind`` (3.28)/(3.38)."""
        return max((r for r in self.coupling if r.kind == kind), key=lambda r: r.global_index)

    def render(self) -> str:
        lines = [f"Design report of {self.arm} with {self.n_a} actuator(s)", ""]
        lines.append(f"Coupling over the joint space (grid {self.grid} per joint): acceleration = "
                     "rho_alpha (3.27), dimensionless;")
        lines.append("  torque = rho_tau (3.37), (rad/s^2)/(N m); global = mean of rho^2 (3.28)/(3.38)")
        head = f"{'active':>8} {'unlocked':>9} {'locked':>7} {'kind':>13} {'max':>9} {'min':>9} " \
               f"{'avg':>9} {'global':>10}"
        lines += [head, "-" * len(head)]
        for r in self.coupling:
            lines.append(f"{_set(r.active):>8} {_set(r.unlocked):>9} {_set(r.locked):>7} {r.kind:>13} "
                         f"{r.max:>9.4f} {r.min:>9.4f} {r.avg:>9.4f} {r.global_index:>10.4f}")
        for kind in ("acceleration", "torque"):
            b = self.best_placement(kind)
            lines.append(f"largest global {kind} coupling: actuators at {_set(b.active)}, "
                         f"joint(s) {_set(b.unlocked)} unlocked")
        lines += ["", "Optimal locking angle of a single passive joint (chapter 2; relative loss 0..1)"]
        head = f"{'passive':>8} {'measure':>15} {'lock (deg)':>11} {'loss':>8}"
        lines += [head, "-" * len(head)]
        for d in self.dexterity:
            lock = "any" if d.indifferent else f"{d.optimal_lock_deg:.2f}"
            lines.append(f"{d.passive:>8} {d.measure:>15} {lock:>11} {d.loss_at_optimum:>8.4f}")
        if self.plots:
            lines += ["", f"plots ({len(self.plots)}) in {self.plots[0].parent}/:"]
            lines += [f"  {p.name}" for p in self.plots]
        lines.append(f"\n({self.seconds:.1f} s)")
        return "\n".join(lines)


def _set(joints: tuple[int, ...]) -> str:
    return "{" + ",".join(str(j) for j in joints) + "}" if joints else "-"


def design_report(arm: Arm, n_a: int = 1, grid: int = 120, out_dir: Path | None = None,
                  progress: Callable[[str], None] | None = None) -> DesignReport:
    """Coupling of every actuator placement and dexterity of every single passive joint."""
    if not 1 <= n_a < arm.n:
        raise ValueError(f"n_a = {n_a}: an underactuated {arm.n}-link arm has 1..{arm.n - 1} actuators")
    start = time.perf_counter()
    say = progress or (lambda _msg: None)
    rows = []
    joints = range(arm.n)
    for active in itertools.combinations(joints, n_a):
        passive = [j for j in joints if j not in active]
        for unlocked in itertools.combinations(passive, min(n_a, len(passive))):
            locked = tuple(j for j in passive if j not in unlocked)
            for kind in ("acceleration", "torque"):
                s = coupling.coupling_stats(arm, active, unlocked, kind=kind, grid=grid)
                rows.append(CouplingRow(tuple(a + 1 for a in active), tuple(u + 1 for u in unlocked),
                                        tuple(k + 1 for k in locked), kind, float(s.max),
                                        float(s.min), float(s.avg), float(s.global_index)))
        say(f"coupling: actuators at {_set(tuple(a + 1 for a in active))} done")
    dex = []
    results = {}
    for p in joints:
        for measure in ("workspace", "manipulability"):
            r = dexterity.optimal_lock(arm, (p,), measure)
            results[(p, measure)] = r
            dex.append(DexterityRow(p + 1, measure, float(rad_to_deg(r.optimal_lock[0])),
                                    float(r.loss_at_optimum), bool(r.indifferent)))
        say(f"dexterity: joint {p + 1} passive done")
    plots: list[Path] = []
    if out_dir is not None:
        from uarm_ros.analysis import figures_coupling, figures_dexterity

        out_dir.mkdir(parents=True, exist_ok=True)
        best = max((r for r in rows if r.kind == "torque"), key=lambda r: r.global_index)
        stats = coupling.coupling_stats(arm, tuple(a - 1 for a in best.active),
                                        tuple(u - 1 for u in best.unlocked), kind="torque", grid=grid)
        plots.append(out_dir / "coupling_rho_tau_best_placement.png")
        figures_coupling.plot_stats(stats, plots[-1])
        plots.append(out_dir / "figure_2_2_workspace_loss.png")
        figures_dexterity.figure_2_2(arm, plots[-1])
        if arm.n >= 3:
            plots.append(out_dir / "figure_2_8_manipulability_loss.png")
            figures_dexterity.figure_2_8(arm, plots[-1])
        for p in joints:
            plots.append(out_dir / f"manipulability_joint{p + 1}_passive.png")
            figures_dexterity.plot_result(arm, results[(p, "manipulability")], plots[-1])
        say(f"plots written to {out_dir}")
    return DesignReport(arm=arm.name, n_a=n_a, grid=grid, coupling=tuple(rows), dexterity=tuple(dex),
                        plots=tuple(plots), seconds=time.perf_counter() - start)


def best_lock(report: DesignReport, passive: int, measure: str) -> float:
    """The optimal locking angle (deg) of 1-based ``passive`` for ``measure`` in a report."""
    for d in report.dexterity:
        if d.passive == passive and d.measure == measure:
            return d.optimal_lock_deg
    raise KeyError(f"no {measure} row for passive joint {passive}")


__all__ = ["CouplingRow", "DesignReport", "DexterityRow", "best_lock", "design_report"]
