"""The robustness study of section 4.5: a seeded Monte Carlo over the parameter uncertainty du
of (B.1) for a set of control laws on one PTP example (``python -m uarm_ros.robustness``).

The plant always runs the nominal arm; each sample's controller runs the estimate
``arm.scaled(du)`` (B.1: m, l, lc and I multiplied by du(1..4)), as in the text's simulator.
The factors named in ``vary`` are drawn independently and uniformly in their ranges by
``numpy.random.default_rng(seed)``, one row per sample (in the order m, l, lc, I), the others
are 1; every law runs the same rows. A sample has *converged* when its goal succeeded (every
joint reached its set-point and was within its band and at rest when judged, Appendix B's
0.3 s later). Its *reach time* is the time the last joint reached its set-point; its *final
error* the largest |q^d - q| over the joints (true state, deg).

Samples run in ``jobs`` spawned worker processes (:mod:`~uarm_ros.simulation.workers`: a
worker that crashes makes its sample an error instead of hanging the study); each run is a
pure function of its inputs, so the results do not depend on ``jobs``. Control laws are named
as the gains files name them (``vsc``, ``pid``: the keys of
:data:`~uarm_ros.control.gains.GAIN_KINDS`) or as the control-object library names its
plug-ins; :func:`law_gains` is the one place a name becomes gains.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import GAIN_NAMES, parse_object
from uarm_ros.control.errors import ControlError, GainsError
from uarm_ros.control.gains import GAIN_KINDS, GainSet, default_pid_gains, kind_of, load_gains
from uarm_ros.control.goals import GoalState
from uarm_ros.model import Arm, ArmConfigError, JointRoles
from uarm_ros.plant import PlantError
from uarm_ros.simulation.run import SimulationError, criterion_for, plant_config, simulate_ptp
from uarm_ros.simulation.workers import run_in_processes

Array = NDArray[np.float64]

PARAMETERS = ("m", "l", "lc", "I")
"""The factors of du in (B.1)'s order."""


class RobustnessError(ValueError):
    """A study cannot be set up as asked; the message says what is wrong and what is allowed."""


# ------------------------------------------------------------------ what is varied
@dataclass(frozen=True)
class Variation:
    """The ranges [low, high] of the varied factors of du (the others stay 1)."""

    ranges: Mapping[str, tuple[float, float]]

    def __post_init__(self) -> None:
        if not self.ranges:
            raise RobustnessError(f"vary: nothing to vary; name at least one of {list(PARAMETERS)}")
        for name, (lo, hi) in self.ranges.items():
            if name not in PARAMETERS:
                raise RobustnessError(f"vary: unknown parameter {name!r}; allowed: "
                                      f"{', '.join(PARAMETERS)} (B.1)")
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise RobustnessError(f"vary: {name}={lo:g}:{hi:g}; a range LOW:HIGH of factors "
                                      "with 0 < LOW <= HIGH")

    @classmethod
    def parse(cls, text: str) -> Variation:
        """``"m=0.5:2,I=0.5:2"`` (a factor range per parameter; ``"all=0.5:2"`` for all four)."""
        ranges: dict[str, tuple[float, float]] = {}
        for item in (s.strip() for s in _split_laws(text)):
            name, sep, span = item.partition("=")
            name = name.strip()
            lo_s, sep2, hi_s = span.partition(":")
            if not sep or not sep2:
                raise RobustnessError(f"vary: {item!r}; expected NAME=LOW:HIGH, e.g. m=0.5:2")
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                raise RobustnessError(f"vary: {item!r}; LOW and HIGH must be numbers, e.g. "
                                      "m=0.5:2") from None
            names = PARAMETERS if name == "all" else (name,)
            for n in names:
                if n in ranges:
                    raise RobustnessError(f"vary: {n} given twice")
                ranges[n] = (lo, hi)
        return cls(ranges)

    def draw(self, samples: int, seed: int) -> Array:
        """(samples, 4) factors du: the varied columns uniform in their ranges, drawn by
        ``default_rng(seed)`` row by row, the others 1."""
        if samples < 1:
            raise RobustnessError(f"samples: {samples}; must be >= 1")
        cols = [i for i, n in enumerate(PARAMETERS) if n in self.ranges]
        lo = np.array([self.ranges[PARAMETERS[i]][0] for i in cols])
        hi = np.array([self.ranges[PARAMETERS[i]][1] for i in cols])
        du = np.ones((samples, 4))
        du[:, cols] = np.random.default_rng(seed).uniform(lo, hi, size=(samples, len(cols)))
        return du

    def describe(self) -> str:
        return ",".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in self.ranges.items())


# ------------------------------------------------------------------ the example and the laws
@dataclass(frozen=True)
class Example:
    """A PTP motion: the nominal arm, its roles, q0 -> q_goal (rad), the default (VSC) gains."""

    name: str
    arm: Arm
    roles: JointRoles
    q0: tuple[float, ...]
    q_goal: tuple[float, ...]
    gains: GainSet
    sequence: str = "auto"
    max_time: float = 10.0
    plant: str = "ideal"
    settle: float | None = None      # s; None: the rest criterion's 0.3 s (Appendix B)


def example(name: str) -> Example:
    """A named example: ``"4.1"`` is the 2-link UARM, P-A, [0,0] -> [90,90] deg with
    Table 4.4's gains (config/arms/uarm2.yaml, config/gains/table4_4.yaml)."""
    if name != "4.1":
        raise RobustnessError(f"example: {name!r}; known: 4.1 (or give --arm, --active, --from, "
                              "--to)")
    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    return Example("Example 4.1", arm, JointRoles.parse("2AP", n=2), (0.0, 0.0),
                   tuple(np.deg2rad([90.0, 90.0]).tolist()),
                   load_gains("config/gains/table4_4.yaml"))


LAW_NAMES = tuple(GAIN_KINDS)
"""The laws by name: the control objects of the gains files."""


def law_gains(name: str, ex: Example, path: str | None = None) -> GainSet:
    """The gains the law ``name`` runs with: from ``path`` (a gains file whose every entry is of
    that law), else the example's own gains for ``vsc`` and :data:`DEFAULT_PID` for ``pid``
    (every strategy); any other name (``name`` or ``name(key=value, ...)``) is a plug-in law of
    the control-object library (:class:`~uarm_ros.control.library.Library`), its parameters
    checked now. The one lookup from a name to a law; RobustnessError for unknown names."""
    if name not in GAIN_KINDS:
        if path is not None:
            raise RobustnessError(f"laws: {name}: only vsc and pid take a gains file; a plug-in "
                                  "law takes its parameters as name(key=value, ...)")
        return _plugin(name)
    if path is not None:
        try:
            gains = load_gains(path)
        except GainsError as exc:
            raise RobustnessError(str(exc)) from None
    elif name == "pid":
        gains = default_pid_gains()
    else:
        gains = ex.gains
    wrong = sorted(k for k, g in gains.entries.items() if kind_of(g) != name)
    if wrong:
        keys = ", ".join(GAIN_NAMES[name])
        raise RobustnessError(f"laws: {name}: {gains.source} has {wrong} entries of another law; "
                              f"give a gains file of {name} gains ({keys})")
    return gains


def _plugin(text: str) -> GainSet:
    """A plug-in law of the library by its text (built in each worker: it does not pickle)."""
    from uarm_ros.control.library import Library, LibraryError

    try:
        return Library().law_source(parse_object(text))
    except (LibraryError, MessageError) as exc:
        raise RobustnessError(f"laws: {exc}") from None


def _split_laws(text: str) -> list[str]:
    """``"vsc, pid=f.yaml, my_law(k=1, b=[2, 3])"`` split at the commas outside brackets."""
    items, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    return [*items, cur]


def parse_laws(text: str, ex: Example) -> dict[str, GainSet]:
    """``"vsc,pid"`` or ``"vsc,pid=my_pid.yaml"``: the laws in order, each with its gains."""
    out: dict[str, GainSet] = {}
    for item in (s.strip() for s in _split_laws(text)):
        name, sep, path = item.partition("=") if "=" in item.split("(")[0] else (item, "", "")
        name = name.strip()
        if not name:
            raise RobustnessError(f"laws: {text!r}; expected names such as vsc,pid "
                                  "(optionally NAME=GAINS_FILE)")
        if name in out:
            raise RobustnessError(f"laws: {name} given twice")
        out[name] = law_gains(name, ex, path.strip() if sep else None)
    return out


# ------------------------------------------------------------------ one run, all runs
@dataclass(frozen=True)
class Sample:
    """One run: the law, the sample's index and du, the goal's verdict, reach times (1-based
    joint -> s), final errors (deg, signed, true state)."""

    law: str
    index: int
    du: tuple[float, float, float, float]
    status: str
    reach_time: dict[int, float]
    error_deg: dict[int, float]
    message: str
    wall_time: float = field(compare=False)

    @property
    def converged(self) -> bool:
        return self.status == GoalState.SUCCEEDED.value

    @property
    def last_reach(self) -> float | None:
        """When the last joint reached its set-point (None: not every joint reached)."""
        n = len(self.error_deg)
        return max(self.reach_time.values()) if n and len(self.reach_time) == n else None

    @property
    def max_error_deg(self) -> float:
        """max |q^d - q| over the joints (nan for a run that raised)."""
        return max((abs(e) for e in self.error_deg.values()), default=math.nan)

    def to_json_dict(self) -> dict[str, Any]:
        return {"law": self.law, "index": self.index, "du": list(self.du), "status": self.status,
                "converged": self.converged,
                "reach_time_s": {str(j): t for j, t in self.reach_time.items()},
                "error_deg": {str(j): e for j, e in self.error_deg.items()},
                "message": self.message}


@dataclass(frozen=True)
class _Task:
    ex: Example
    law: str
    gains: GainSet | None          # None: the plug-in law ``law``, built where the task runs
    index: int
    du: tuple[float, float, float, float]


ERROR = "error"
"""The status of a run that raised (a model, controller or plant error): not converged, its
message is the exception's."""


def _run(task: _Task) -> Sample:
    ex = task.ex
    try:
        gains = _plugin(task.law) if task.gains is None else task.gains
        r = simulate_ptp(ex.arm, ex.roles, ex.q0, ex.q_goal, gains, sequence=ex.sequence,
                         du=task.du, plant=ex.plant, max_time=ex.max_time, settle=ex.settle,
                         record=False)
    except (ControlError, SimulationError, PlantError, ArmConfigError, np.linalg.LinAlgError) as exc:
        return Sample(task.law, task.index, task.du, ERROR, {}, {},
                      f"{type(exc).__name__}: {exc}", 0.0)
    return Sample(task.law, task.index, task.du, r.status.value, dict(r.reach_time),
                  {j: math.degrees(e) for j, e in r.steady_state_error.items()}, r.message,
                  r.wall_time)


@dataclass(frozen=True)
class LawSummary:
    """Per law: runs, converged fraction, reach times (s, of the runs that reached every
    set-point) and final errors (deg, max over joints, of every run that did not raise)."""

    law: str
    runs: int
    converged: int
    reach_worst: float | None
    reach_median: float | None
    error_worst: float | None
    error_median: float | None
    statuses: dict[str, int]

    @property
    def fraction(self) -> float:
        return self.converged / self.runs

    @classmethod
    def of(cls, law: str, samples: Sequence[Sample]) -> LawSummary:
        reach = [s.last_reach for s in samples if s.last_reach is not None]
        errors = [s.max_error_deg for s in samples if s.error_deg]
        statuses: dict[str, int] = {}
        for s in samples:
            statuses[s.status] = statuses.get(s.status, 0) + 1
        return cls(law, len(samples), sum(s.converged for s in samples),
                   max(reach) if reach else None,
                   float(np.median(reach)) if reach else None,
                   max(errors) if errors else None,
                   float(np.median(errors)) if errors else None, dict(sorted(statuses.items())))

    def to_json_dict(self) -> dict[str, Any]:
        return {"runs": self.runs, "converged": self.converged, "fraction": self.fraction,
                "reach_time_worst_s": self.reach_worst, "reach_time_median_s": self.reach_median,
                "final_error_worst_deg": self.error_worst,
                "final_error_median_deg": self.error_median, "statuses": self.statuses}


@dataclass(frozen=True)
class Study:
    """The samples of every law (law order, then sample order) and their summaries."""

    example: str
    variation: Variation
    seed: int
    du: Array
    samples: dict[str, tuple[Sample, ...]]
    band_deg: float = math.nan       # the band a run is judged in (deg), the plant's default
    settle: float = math.nan         # s after every joint reached

    @property
    def summaries(self) -> dict[str, LawSummary]:
        return {law: LawSummary.of(law, s) for law, s in self.samples.items()}

    def to_json_dict(self, runs: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {
            "example": self.example, "vary": self.variation.describe(), "seed": self.seed,
            "samples": int(self.du.shape[0]), "band_deg": self.band_deg,
            "settle_s": self.settle,
            "laws": {law: s.to_json_dict() for law, s in self.summaries.items()}}
        if runs:
            out["runs"] = [s.to_json_dict() for ss in self.samples.values() for s in ss]
        return out

    def table(self) -> str:
        """The summaries, one line per law, and for the runs that did not converge the
        first message of each verdict."""
        head = (f"{'law':6s} {'converged':>14s} {'reach worst':>12s} {'reach median':>13s} "
                f"{'error worst':>12s} {'error median':>13s}")
        n = self.du.shape[0]
        lines = [f"{self.example}: {n} sample{'' if n == 1 else 's'} of du "
                 f"({self.variation.describe()}), seed {self.seed}; converged: within "
                 f"+-{self.band_deg:.4g} deg and at rest {self.settle:g} s after reaching", head]

        def t(v: float | None) -> str:
            return "-" if v is None else f"{v:.3f} s"

        def e(v: float | None) -> str:
            return "-" if v is None else f"{v:.4g} deg"

        for law, s in self.summaries.items():
            conv = f"{s.converged}/{s.runs} ({s.fraction:.0%})"
            lines.append(f"{law:6s} {conv:>14s} {t(s.reach_worst):>12s} {t(s.reach_median):>13s} "
                         f"{e(s.error_worst):>12s} {e(s.error_median):>13s}")
            others = {k: v for k, v in s.statuses.items() if k != GoalState.SUCCEEDED.value}
            if others:
                lines.append("       not converged: " + ", ".join(f"{v} {k}" for k, v in
                                                                 others.items()))
                for status in others:
                    first = next(x for x in self.samples[law] if x.status == status)
                    lines.append(f"         e.g. row {first.index}, du = "
                                 f"{[round(d, 3) for d in first.du]}: {first.message}")
        return "\n".join(lines)


def _died(task: _Task, reason: str) -> Sample:
    """The sample of a run whose worker process died (a crash, not a result): an error."""
    return Sample(task.law, task.index, task.du, ERROR, {}, {},
                  f"its worker process {reason} during the run (rerun with --jobs 1 to see it "
                  "fail in one process)", 0.0)


def default_jobs() -> int:
    return os.cpu_count() or 1


def run_study(ex: Example, laws: Mapping[str, GainSet], variation: Variation, samples: int,
              seed: int, jobs: int | None = None,
              progress: Callable[[int, int], None] | None = None) -> Study:
    """Every law on the same ``samples`` rows of du (:meth:`Variation.draw`), in ``jobs``
    processes (default: the machine's cores; 1 runs in this process). ``progress(done,
    total)`` after every run. The result does not depend on ``jobs``."""
    if not laws:
        raise RobustnessError("laws: none given; known: " + ", ".join(LAW_NAMES)
                              + " and the plug-ins of the control-object library")
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise RobustnessError(f"jobs: {jobs}; must be >= 1")
    du = variation.draw(samples, seed)
    tasks = [_Task(ex, law, None if law not in GAIN_KINDS else g, i,
                   (float(d[0]), float(d[1]), float(d[2]), float(d[3])))
             for law, g in laws.items() for i, d in enumerate(du)]
    total = len(tasks)
    results: list[Sample] = []
    if jobs == 1:
        for k, task in enumerate(tasks):
            results.append(_run(task))
            if progress is not None:
                progress(k + 1, total)
    else:
        results = run_in_processes(_run, tasks, jobs, _died, progress)
    by_law: dict[str, tuple[Sample, ...]] = {
        law: tuple(s for s in results if s.law == law) for law in laws}
    crit = criterion_for(plant_config(ex.plant, 1e-3), "true")
    settle = crit.settle if ex.settle is None else ex.settle
    return Study(ex.name, variation, seed, du, by_law, math.degrees(crit.band), settle)


def plot_study(study: Study, out: str | Path) -> Path:
    """Per law, the distributions of the reach time (runs that reached every set-point) and
    of the final error (every run, log scale) into ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    laws = list(study.samples)
    fig, (ax_t, ax_e) = plt.subplots(1, 2, figsize=(12, 4.5))
    every = [x.last_reach for ss in study.samples.values() for x in ss if x.last_reach is not None]
    bins = np.linspace(min(every), max(every), 31) if every and max(every) > min(every) else 10
    for k, law in enumerate(laws):
        ss = study.samples[law]
        s = LawSummary.of(law, ss)
        label = f"{law}: {s.converged}/{s.runs} converged"
        reach = [x.last_reach for x in ss if x.last_reach is not None]
        errors = [max(x.max_error_deg, 1e-6) for x in ss]
        conv = [x.converged for x in ss]
        jitter = k + np.linspace(-0.25, 0.25, len(ss)) if len(ss) > 1 else np.array([k])
        if reach:
            ax_t.hist(reach, bins=bins, alpha=0.6, label=label)
        ax_e.scatter(jitter, errors, s=12, c=["tab:green" if c else "tab:red" for c in conv])
    ax_t.set_xlabel("time the last joint reached its set-point (s)")
    ax_t.set_ylabel("runs")
    ax_t.legend()
    ax_e.set_yscale("log")
    ax_e.set_xticks(range(len(laws)), laws)
    ax_e.set_ylabel("final error, max over joints (deg)")
    ax_e.axhline(study.band_deg, color="k", linestyle="--", linewidth=0.8)
    ax_e.set_title(f"green: converged, red: not; dashed: the +-{study.band_deg:.4g} deg band")
    fig.suptitle(f"{study.example}: {study.du.shape[0]} samples of du "
                 f"({study.variation.describe()}), seed {study.seed}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
