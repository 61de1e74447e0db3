"""Example 4.4: PTP tours of Cartesian points, every candidate sequence against the optimiser's.

A tour is a list of Cartesian points visited in order (``config/tours/*.yaml``). Each point
becomes a configuration by :func:`uarm_ros.model.inverse_kinematics`, each from the one
before (the first from the tour's ``start_deg``, default q = 0), so consecutive
configurations are the family members nearest one another. Each consecutive pair is one PTP
motion, simulated once with every candidate control sequence of section 4.6 (the paths of
the transition tree: {3,2,1} and {2,3,1} on the UARM), every run from the same exact
configuration. Per motion the result holds the energy W_i (4.45) of each sequence, the
truly cheapest (the least W among the runs that reached every set-point without a slip),
the sequence the optimiser chooses (the least cost (4.42), :func:`optimal_sequence`,
computed from the two configurations before any run) and whether that choice was wrong, as
Tables 4.15/4.16 print them; the count of wrong choices sums them up.

Ties: sequences whose W differ by at most ``TIE`` (relative) are all cheapest (Table 4.15's
motion 5 to 6 spends 696.0 N m either way); a choice among them is right.

Each motion is one call of a :data:`MotionSimulator` with the sequence to run, by default
:func:`ptp_simulator` (a :func:`~uarm_ros.simulation.run.simulate_ptp` per run); a guard (or
any check before a motion) wraps that callable and raises :class:`MotionRefused` to refuse a
run, which the tour records as failed (energy NaN) and leaves out of the comparison.

Candidate labels are the text's: 1-based joints in control order, S_1, S_2, ... in
decreasing lexicographic order of the joint lists (S_1 = {3,2,1}, S_2 = {2,3,1}, as in
Tables 4.15/4.16). Energies are sums over the control steps (N m at dt; they scale with 1/dt).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals import GoalState
from uarm_ros.control.optimal_sequence import ControlSequence, optimal_sequence
from uarm_ros.model import Arm, IKSolution, JointRoles, UnreachableError, inverse_kinematics
from uarm_ros.simulation.run import SimulationResult, simulate_ptp
from uarm_ros.units import deg_to_rad, rad_to_deg
from uarm_ros.yaml_files import read_yaml

Array = NDArray[np.float64]
MotionSimulator = Callable[[Array, Array, ControlSequence], SimulationResult]
"""``simulate(q_from, q_to, sequence)``: one PTP motion (rad) run with ``sequence``."""
TourProgress = Callable[[int, int, str], None]
"""``progress(runs_done, runs_total, what)``, called before each run and once at the end."""

TIE = 1e-9
MAX_SEQUENCES = 24
_KEYS = {"name", "description", "points", "start_deg"}


class TourError(ValueError):
    """A tour that cannot be read or run as given; the message says what and where."""


class MotionRefused(Exception):
    """Raised by a :data:`MotionSimulator` that will not run a motion (a guard's verdict): the
    tour records the run as failed with this message and goes on."""


@dataclass(frozen=True, eq=False)
class Tour:
    """Cartesian ``points`` (P, 2), m, in visiting order; ``start`` (rad) the configuration the
    first point's inverse kinematics starts near (None: q = 0)."""

    points: Array
    start: Array | None = None
    name: str = "tour"
    description: str = ""

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise TourError(f"tour {self.name!r}: points: expected at least 2 finite [x, y] (m), "
                            f"got shape {pts.shape}")
        pts.flags.writeable = False
        object.__setattr__(self, "points", pts)

    @property
    def motions(self) -> int:
        return len(self.points) - 1


def load_tour(path: str | Path) -> Tour:
    """A tour file: ``points: [[x, y], ...]`` (m), optional ``name``, ``description`` and
    ``start_deg`` (the configuration IK starts near, deg). Errors name the file and field."""
    p = Path(path)
    data = read_yaml(p, TourError, "tour file")
    if not isinstance(data, dict):
        raise TourError(f"{p}: the file must hold a mapping with a 'points' list")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise TourError(f"{p}: unknown key(s) {unknown}; allowed: {sorted(_KEYS)}")
    raw = data.get("points")
    if not isinstance(raw, list) or len(raw) < 2:
        raise TourError(f"{p}: points: expected a list of at least 2 [x, y] pairs (m)")
    points = []
    for k, pt in enumerate(raw, start=1):
        if (not isinstance(pt, list) or len(pt) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pt)):
            raise TourError(f"{p}: points[{k}]: {pt!r}; expected [x, y] in metres")
        points.append([float(v) for v in pt])
    start = None
    if data.get("start_deg") is not None:
        s = data["start_deg"]
        if not isinstance(s, list) or not all(isinstance(v, int | float) for v in s):
            raise TourError(f"{p}: start_deg: expected a list of joint angles in degrees")
        start = deg_to_rad(s)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise TourError(f"{p}: {key}: {data[key]!r} is not a string")
    return Tour(np.array(points), start, str(data.get("name", p.stem)),
                str(data.get("description", "")).strip())


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class SequenceRun:
    """One motion run with one sequence: its energy W (4.45), N m at the run's dt; ``ok`` =
    every set-point reached without a slip (only such runs compete for the cheapest)."""

    label: str
    energy: float
    ok: bool
    status: str
    error: str | None
    slipped: tuple[int, ...]
    reach_time: dict[int, float]
    t_end: float


@dataclass(frozen=True)
class TourMotion:
    """Motion ``index`` (0-based: from point index to index + 1): its ``runs`` (one per
    candidate, in the tour's order), the optimiser's ``costs`` (4.42) and ``chosen`` label,
    the ``cheapest`` labels (ties included; empty when no run succeeded)."""

    index: int
    q_from: Array
    q_to: Array
    runs: tuple[SequenceRun, ...]
    costs: dict[str, float]
    chosen: str
    cheapest: tuple[str, ...]

    @property
    def wrong(self) -> bool | None:
        """The optimiser chose a sequence that was not the cheapest (None: nothing to compare)."""
        return None if not self.cheapest else self.chosen not in self.cheapest

    def run(self, label: str) -> SequenceRun:
        return next(r for r in self.runs if r.label == label)


@dataclass(frozen=True, eq=False)
class TourResult:
    """A whole tour: the IK solutions per point, the motions, and the labels S_1, S_2, ...."""

    tour: Tour
    arm: Arm
    roles: JointRoles
    ik: tuple[IKSolution, ...]
    sequences: tuple[str, ...]
    motions: tuple[TourMotion, ...]
    dt: float
    plant: str

    @property
    def configurations(self) -> Array:
        return np.array([s.q for s in self.ik])

    @property
    def wrong_choices(self) -> int:
        return sum(1 for m in self.motions if m.wrong)

    @property
    def compared(self) -> int:
        """Motions where at least one run succeeded (the others cannot judge a choice)."""
        return sum(1 for m in self.motions if m.wrong is not None)

    def totals(self) -> dict[str, float]:
        """The long run of section 4.6's claim: W summed over the motions where every run
        succeeded, for the optimiser's choices ("chosen"), for each sequence always, and for
        the cheapest each time ("cheapest")."""
        full = [m for m in self.motions if all(r.ok for r in m.runs)]
        out = {"chosen": sum(m.run(m.chosen).energy for m in full)}
        out.update({label: sum(m.run(label).energy for m in full) for label in self.sequences})
        out["cheapest"] = sum(min(r.energy for r in m.runs) for m in full)
        return out

    def to_json_dict(self) -> dict[str, Any]:
        """The CLI's ``--json``: points 1-based, degrees, energies in N m at ``dt_s``."""
        return {
            "tour": self.tour.name,
            "arm": self.arm.name,
            "active": self.roles.active_joints,
            "plant": self.plant,
            "dt_s": self.dt,
            "sequences": {f"S{k + 1}": s for k, s in enumerate(self.sequences)},
            "points_m": self.tour.points.tolist(),
            "configurations_deg": [[round(float(v), 6) for v in rad_to_deg(s.q)]
                                   for s in self.ik],
            "ik_rule": sorted({s.rule for s in self.ik}),
            "motions": [{
                "from": m.index + 1, "to": m.index + 2,
                "energy": {r.label: round(r.energy, 3) if math.isfinite(r.energy) else None
                           for r in m.runs},
                "ok": {r.label: r.ok for r in m.runs},
                "errors": {r.label: r.error for r in m.runs if not r.ok},
                "cost": {k: round(v, 6) for k, v in m.costs.items()},
                "cheapest": list(m.cheapest), "chosen": m.chosen, "wrong": m.wrong,
            } for m in self.motions],
            "wrong_choices": self.wrong_choices,
            "motions_compared": self.compared,
            "totals": {k: round(v, 3) for k, v in self.totals().items()},
            "totals_over_motions": sum(1 for m in self.motions if all(r.ok for r in m.runs)),
        }


# ------------------------------------------------------------------ running
def ptp_simulator(arm: Arm, roles: JointRoles, gains: GainSet, **options: Any) -> MotionSimulator:
    """Each motion one :func:`simulate_ptp` of ``arm`` with the given sequence; ``options`` are
    its keywords (dt, plant, sensor, criterion, max_time, du, ...); no trace is recorded."""
    options.setdefault("record", False)

    def simulate(q_from: Array, q_to: Array, sequence: ControlSequence) -> SimulationResult:
        return simulate_ptp(arm, roles, q_from, q_to, gains, sequence=sequence, **options)

    return simulate


def tour_configurations(arm: Arm, roles: JointRoles, tour: Tour) -> tuple[IKSolution, ...]:
    """Each point's IK, from the configuration of the point before (the first from
    ``tour.start``)."""
    out: list[IKSolution] = []
    q = tour.start
    for k, x in enumerate(tour.points, start=1):
        try:
            sol = inverse_kinematics(arm, roles, x, q)
        except UnreachableError as exc:
            raise TourError(f"tour {tour.name!r}, point {k}: {exc}") from None
        except ValueError as exc:
            raise TourError(f"tour {tour.name!r}: {exc}") from None
        out.append(sol)
        q = sol.q
    return tuple(out)


def run_tour(arm: Arm, roles: JointRoles, tour: Tour, simulate: MotionSimulator, *,
             progress: TourProgress | None = None, dt: float = 1e-3, plant: str = "ideal",
             max_sequences: int = MAX_SEQUENCES) -> TourResult:
    """Run every motion of ``tour`` with every candidate sequence through ``simulate`` and
    compare the optimiser's choice (module docstring). ``dt`` and ``plant`` are recorded in
    the result as the simulator's (pass the same ones to :func:`ptp_simulator`)."""
    if roles.n != arm.n:
        raise TourError(f"roles {roles.label()} are for {roles.n} joints, the arm has {arm.n}")
    if roles.n_p == 0:
        raise TourError("every joint is active: there is no control sequence to choose")
    ik = tour_configurations(arm, roles, tour)
    Q = np.array([s.q for s in ik])
    plans = [optimal_sequence(arm, roles, Q[k], Q[k + 1], max_alternatives=max_sequences)
             for k in range(tour.motions)]
    if not plans[0].complete:
        raise TourError(f"{plans[0].counts.ways} candidate sequences per motion; the tour runs "
                        f"at most {max_sequences} (max_sequences)")
    candidates = sorted(plans[0].alternatives, key=lambda s: s.joints, reverse=True)
    labels = tuple(s.label() for s in candidates)
    total = tour.motions * len(candidates)
    done = 0
    motions = []
    for k, plan in enumerate(plans):
        costs = {s.label(): float(s.cost) for s in plan.alternatives}
        runs = []
        for seq in candidates:
            if progress is not None:
                progress(done, total, f"motion {k + 1} to {k + 2} of {tour.motions}, "
                                      f"{seq.label()}")
            done += 1
            try:
                r = simulate(Q[k], Q[k + 1], seq)
            except MotionRefused as exc:
                runs.append(SequenceRun(seq.label(), math.nan, False, "refused", str(exc), (),
                                        {}, 0.0))
                continue
            ok = r.done and not r.slipped and r.status is not GoalState.FAILED
            runs.append(SequenceRun(seq.label(), float(r.energy), ok, r.status.value, r.error,
                                    tuple(r.slipped), dict(r.reach_time), float(r.t_end)))
        good = [r for r in runs if r.ok]
        cheapest: tuple[str, ...] = ()
        if good:
            least = min(r.energy for r in good)
            cheapest = tuple(r.label for r in good if r.energy <= least * (1.0 + TIE))
        motions.append(TourMotion(k, Q[k], Q[k + 1], tuple(runs), costs, plan.best.label(),
                                  cheapest))
    if progress is not None:
        progress(total, total, "done")
    return TourResult(tour, arm, roles, ik, labels, tuple(motions), dt, plant)


# ------------------------------------------------------------------ text
def tour_table(result: TourResult) -> str:
    """Tables 4.15/4.16's layout: per motion W_i of each sequence, the truly cheapest and the
    chosen one, then the count of wrong choices."""
    names = {s: f"S{k + 1}" for k, s in enumerate(result.sequences)}
    head = (f"tour {result.tour.name!r}: {result.tour.motions} PTP motions of {result.arm.name} "
            f"(active {result.roles.active_joints}) on the {result.plant} plant, W_i of (4.45) "
            f"in N m at dt = {result.dt * 1e3:g} ms; "
            + ", ".join(f"{n} = {s}" for s, n in names.items()))
    cols = "".join(f"{'W ' + s:>16}" for s in result.sequences)
    lines = [head, f"{'points':>10}{cols}{'cheapest':>10}{'chosen':>8}"]
    footnotes = []
    for m in result.motions:
        cells = ""
        for r in m.runs:
            mark = "" if r.ok else "*"
            value = f"{r.energy:.1f}" if math.isfinite(r.energy) else "-"
            cells += f"{value:>15}{mark or ' '}"
            if not r.ok:
                footnotes.append(f"  * motion {m.index + 1} to {m.index + 2}, {r.label}: "
                                 f"{r.status}" + (f" ({r.error})" if r.error else
                                                  ", not every set-point reached"
                                                  if not r.slipped else
                                                  f", joint(s) {list(r.slipped)} slipped"))
        cheap = "/".join(names[c] for c in m.cheapest) or "-"
        flag = "  <- wrong" if m.wrong else ""
        lines.append(f"{f'{m.index + 1} to {m.index + 2}':>10}{cells}{cheap:>10}"
                     f"{names[m.chosen]:>8}{flag}")
    wrong = [f"{m.index + 1} to {m.index + 2}" for m in result.motions if m.wrong]
    lines.append(f"wrong choices: {result.wrong_choices} of {result.compared} motions compared"
                 + (f" ({', '.join(wrong)})" if wrong else ""))
    totals = result.totals()
    full = sum(1 for m in result.motions if all(r.ok for r in m.runs))
    lines.append(f"long run over the {full} motions every sequence completed: chosen "
                 f"{totals['chosen']:.1f}, " + ", ".join(
                     f"always {names[s]} {totals[s]:.1f}" for s in result.sequences)
                 + f", cheapest each time {totals['cheapest']:.1f} N m")
    if result.compared < len(result.motions):
        lines.append(f"{len(result.motions) - result.compared} motion(s) where no sequence "
                     "succeeded are not compared")
    return "\n".join(lines + footnotes)


__all__ = ["MAX_SEQUENCES", "TIE", "MotionRefused", "MotionSimulator", "SequenceRun", "Tour", "TourError",
           "TourMotion", "TourProgress", "TourResult", "load_tour", "ptp_simulator", "run_tour",
           "tour_configurations", "tour_table"]
