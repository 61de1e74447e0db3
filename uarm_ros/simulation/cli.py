"""``python -m uarm_ros.simulate``: one whole point-to-point motion (or a Cartesian run) on the
simulated plant, as the text's simulator of Appendix B runs it.

    python -m uarm_ros.simulate --arm FILE --active 1 --from DEG,... (--to DEG,... | --to-xy X,Y)
        [--sequence auto|2,3,1] [--gains FILE | --law NAME[(k=v,...)]] [--delta X|m,l,lc,I]
        [--gravity G] [--dt S]
        [--plant ideal|uarm|FILE.yaml] [--sensor true|encoder] [--tol DEG]
        [--lock-velocity DEG/S] [--max-time S] [--wrap JOINTS] [--on-slip report|fail]
        [--json] [--plot FILE.png] [--bag DIR] [--bag-every N]
        [--animate FILE.gif|FILE.mp4 [--animate-speed X] [--animate-fps N]]
    python -m uarm_ros.simulate --arm FILE --active 1 --from DEG,... --cartesian x
        --center M --amplitude M --period S --duration S [...]

The run ends with the goal's verdict, judged 0.3 s (``--settle``) after every joint has
reached its set-point (Appendix B), or at ``--max-time``. Joints are numbered from 1, angles
in degrees. ``--json`` prints ``{"sequence", "reach_time_s", "steady_state_error_deg",
"energy", "final_deg", ...}``: reach times per joint (null if not reached), the final errors
q^d - q of the true state (signed, deg), as the controller measured them
(``measured_error_deg``) and as the encoders read them (``error_counts``), the energy of
(4.45) (sum of |tau| over the steps at --dt), the final angles, plus ``status`` (succeeded,
settled_outside, failed, rejected), ``failure``, ``message``, ``done`` (succeeded),
``reached``, ``slips``, ``events``. Without ``--gains`` every strategy uses Table 4.4's VSC
gains; ``--law`` runs a plug-in law of the control-object library instead (its parameters
written ``name(key=value, ...)``, :mod:`uarm_ros.control.library`).

``--to-xy X,Y`` (m) sets q^d by the inverse kinematics of
:func:`uarm_ros.model.inverse_kinematics` near ``--from`` (its rule and q^d are printed, and
``--json`` adds ``"ik"``: target, rule, q^d, and the final tip and its distance to the
target; every joint within ``--tol`` of q^d puts the tip within
:func:`~uarm_ros.model.cartesian_tolerance` of it). An unreachable point exits 2 with the
reachable radii.

Exit status: 0 every joint within its band and at rest when judged (Cartesian: the run
completed); 1 not every joint reached by --max-time (or not at rest); 2 bad arguments or
files; 3 a motion was refused (not controllable, a singular matrix, outside the joint
limits), the power was cut or the plant diverged; 4 a brake slipped (the result is not what
was asked for); 5 settled outside its band (a joint reached, then left it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from typing import IO, Any

import numpy as np

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import parse_object
from uarm_ros.command_line import CommandLineParser
from uarm_ros.control.errors import GainsError, SequenceError
from uarm_ros.control.gains import GainSet, gains_from_dict, load_gains
from uarm_ros.control.goals import Failure, GoalState
from uarm_ros.control.laws import VariableStructureController
from uarm_ros.control.library import Library, LibraryError
from uarm_ros.control.optimal_sequence import parse_sequence
from uarm_ros.control.trajectories import Sinusoid
from uarm_ros.model import (
    Arm,
    ArmConfigError,
    IKSolution,
    JointRoles,
    JointRolesError,
    UnreachableError,
    cartesian_tolerance,
    inverse_kinematics,
)
from uarm_ros.plant import PlantConfig, PlantConfigError
from uarm_ros.simulation.run import (
    CartesianResult,
    SimulationError,
    SimulationResult,
    criterion_for,
    plant_config,
    simulate_cartesian,
    simulate_ptp,
)
from uarm_ros.units import deg_to_rad, parse_degrees, parse_joint_list

EXIT_DONE, EXIT_NOT_REACHED, EXIT_USAGE, EXIT_REFUSED, EXIT_SLIP, EXIT_SETTLED_OUTSIDE = \
    0, 1, 2, 3, 4, 5

DEFAULT_GAINS = {"description": "Table 4.4's VSC gains for every strategy (the default)",
                 "gains": {s: {"gamma": 10, "p": 20, "eps": 0.2} for s in ("P", "AP", "A")}}


class UsageError(ValueError):
    """A bad argument or input file; the message is the line the user sees."""


class ProgressBar:
    """A progress bar on a terminal, shown only once the run has taken more than ``after`` s of
    wall time (short runs print nothing); ``close()`` erases it."""

    def __init__(self, stream: IO[str], after: float = 1.0, width: int = 30) -> None:
        self.stream, self.after, self.width = stream, after, width
        self.t0 = time.perf_counter()
        self.shown = False
        self._last = 0.0
        self._len = 0

    def __call__(self, t_sim: float, t_max: float) -> None:
        frac = min(1.0, t_sim / t_max) if t_max > 0 else 0.0
        self.show(frac, f"t = {t_sim:7.3f} s of at most {t_max:g} s")

    def show(self, fraction: float, text: str) -> None:
        """Draw ``fraction`` (0-1) done with ``text`` and the wall time (at most 10 times a
        second, and only after ``after`` s)."""
        now = time.perf_counter()
        wall = now - self.t0
        if wall < self.after or now - self._last < 0.1:
            return
        self._last = now
        full = int(min(max(fraction, 0.0), 1.0) * self.width)
        line = f"[{'#' * full}{'.' * (self.width - full)}] {text}, {wall:5.1f} s wall"
        self.shown = True            # first: a Ctrl-C in the write leaves a line to erase
        self._len = max(self._len, len(line))
        self.stream.write("\r" + line.ljust(self._len))
        self.stream.flush()
        self._len = len(line)

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * self._len + "\r")
            self.stream.flush()


def build_parser() -> argparse.ArgumentParser:
    p = CommandLineParser(
        prog="python -m uarm_ros.simulate",
        description="Simulate a point-to-point motion of an underactuated arm with the "
                    "sequential P...P-(AP)-A control of Bergerman (1996), chapter 4, on the "
                    "MuJoCo plant. Angles in degrees, joints numbered from 1.")
    p.add_argument("--arm", required=True, help="arm file (config/arms/*.yaml)")
    p.add_argument("--active", required=True,
                   help="active joints, e.g. '1' or '1,3', or a configuration such as '3APP'")
    p.add_argument("--from", dest="start", required=True, metavar="DEG,...",
                   help="initial configuration q(t0) (deg)")
    p.add_argument("--to", dest="goal", metavar="DEG,...", help="set-point q^d (deg)")
    p.add_argument("--to-xy", dest="goal_xy", metavar="X,Y",
                   help="a Cartesian set-point of the tip (m) instead of --to: q^d by inverse "
                        "kinematics near --from")
    p.add_argument("--sequence", default="auto",
                   help="'auto' (the optimal sequence of section 4.6, the default) or the joints "
                        "in control order, e.g. '2,3,1'")
    p.add_argument("--gains", metavar="FILE",
                   help="gains file (config/gains/*.yaml; default: Table 4.4 for every strategy)")
    p.add_argument("--law", metavar="NAME[(k=v,...)]",
                   help="a plug-in control law of the library (uarm_ros.control_laws entry "
                        "points) for every phase, instead of the gains file's VSC/PID")
    p.add_argument("--delta", default="1", metavar="X|m,l,lc,I",
                   help="parameter uncertainty du of (B.1): the controller's model is the arm "
                        "scaled by it (one factor or four; default 1)")
    p.add_argument("--gravity", type=float, metavar="G",
                   help="gravitational acceleration along -y (m/s^2), overriding the arm file")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S",
                   help="control cycle and plant step (s, default 0.001)")
    p.add_argument("--plant", default="ideal", metavar="ideal|uarm|FILE.yaml",
                   help="the plant: 'ideal' (the text's simulator: no friction, limits or "
                        "slipping brakes; default), 'uarm' (the testbed) or a plant file")
    p.add_argument("--sensor", choices=("true", "encoder"), default="true",
                   help="what the controller reads: the plant's state (default) or the "
                        "4096-count encoders with the velocity filter")
    p.add_argument("--tol", type=float, metavar="DEG",
                   help="a joint has reached its set-point (is locked) within this error (deg; "
                        "default 0.02 on the ideal plant read exactly, half an encoder count "
                        "with encoders or dry friction); it is judged in a band of at least this")
    p.add_argument("--lock-velocity", type=float, metavar="DEG/S",
                   help="... and with a speed below this (deg/s; default: no bound)")
    p.add_argument("--max-time", type=float, default=60.0, metavar="S",
                   help="give up after this simulated time (s, default 60)")
    p.add_argument("--settle", type=float, metavar="S",
                   help="the goal is judged this long after every joint reached (s, default "
                        "0.3, Appendix B)")
    p.add_argument("--wrap", metavar="JOINTS",
                   help="joints whose measured angle is taken modulo 360 into [-180, 180) "
                        "(continuous joints, as the text's simulator did)")
    p.add_argument("--ap-active", metavar="JOINTS",
                   help="the active joints an AP phase controls (default: the lowest-numbered)")
    p.add_argument("--on-slip", choices=("report", "fail"), default="report",
                   help="a slipping brake is reported (default) or stops the run")
    p.add_argument("--guard", action=argparse.BooleanOptionalAction, default=True,
                   help="predict the uncontrolled joints before the motion and choose a "
                        "sequence (or a plan) that keeps every joint inside its range, or "
                        "refuse before moving (default on; uarm_ros/control/guard.py)")
    p.add_argument("--brake-limit", action=argparse.BooleanOptionalAction, default=True,
                   help="the controller scales its torques every cycle so that no engaged "
                        "brake must hold more than 95%% of what it holds (default on where "
                        "the plant's brakes can slip; uarm_ros/control/brake_limit.py); "
                        "--no-brake-limit shows what the brakes do unprotected")
    p.add_argument("--cartesian", choices=("x", "y"), metavar="x|y",
                   help="Cartesian mode (section 4.7): the tip coordinate follows "
                        "center + amplitude sin(2 pi t / period) instead of a PTP motion")
    p.add_argument("--center", type=float, metavar="M", help="Cartesian: sinusoid centre (m; "
                   "default: the coordinate at --from)")
    p.add_argument("--amplitude", type=float, default=0.13, metavar="M",
                   help="Cartesian: amplitude (m, default 0.13)")
    p.add_argument("--period", type=float, default=1.0, metavar="S",
                   help="Cartesian: period (s, default 1)")
    p.add_argument("--duration", type=float, default=3.0, metavar="S",
                   help="Cartesian: simulated time (s, default 3)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw Figure 4.5 (4.16 in Cartesian mode)")
    p.add_argument("--bag", metavar="DIR", help="write the run as a rosbag2 (mcap) directory")
    p.add_argument("--bag-every", type=int, default=1, metavar="N",
                   help="write one control cycle in N to the bag (default 1)")
    p.add_argument("--animate", metavar="FILE.gif|FILE.mp4",
                   help="write the run as an animation (Appendix B's movie: the arm, its "
                        "brakes, the phase, the time), e.g. --animate out/ex4_3.gif")
    from uarm_ros.visualization.cli import add_options

    add_options(p.add_argument_group("animation (with --animate)"), prefix="animate-")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: on a terminal, for runs > 1 s)")
    return p


def _positive(value: float | None, flag: str, allow_zero: bool = False) -> None:
    if value is None:
        return
    ok = value >= 0 if allow_zero else value > 0
    if not (math.isfinite(value) and ok):
        raise UsageError(f"{flag} {value}: expected a finite number {'>= 0' if allow_zero else '> 0'}")


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    try:
        arm = Arm.from_yaml(args.arm)
        if args.gravity is not None:
            arm = arm.replace(gravity=float(args.gravity))
    except ArmConfigError as exc:
        raise UsageError(str(exc)) from None
    except (OSError, ValueError) as exc:
        raise UsageError(f"--arm {args.arm}: {exc}") from None
    try:
        roles = JointRoles.parse(args.active, n=arm.n)
    except JointRolesError as exc:
        raise UsageError(f"--active {args.active!r}: {exc}") from None
    try:
        q0 = parse_degrees(args.start, arm.n, "--from")
        q_goal = parse_degrees(args.goal, arm.n, "--to") if args.goal is not None else None
        du = [float(x) for x in args.delta.split(",")]
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if len(du) not in (1, 4) or not all(math.isfinite(x) and x > 0 for x in du):
        raise UsageError(f"--delta {args.delta!r}: one factor or four (m,l,lc,I), each > 0")
    try:
        gains = load_gains(args.gains) if args.gains else gains_from_dict(DEFAULT_GAINS, "default")
    except GainsError as exc:
        raise UsageError(str(exc)) from None
    if args.law is not None:
        if args.gains or args.cartesian is not None:
            raise UsageError("--law: give it without --gains and --cartesian (the VSC of "
                             "section 4.7)")
        try:
            gains = Library().law_source(parse_object(args.law))
        except (LibraryError, MessageError) as exc:
            raise UsageError(f"--law: {exc}") from None
    try:
        plant: str | PlantConfig = args.plant if args.plant in ("ideal", "uarm") \
            else PlantConfig.from_yaml(args.plant)
    except PlantConfigError as exc:
        raise UsageError(f"--plant: {exc}") from None
    for value, flag in ((args.dt, "--dt"), (args.tol, "--tol"), (args.max_time, "--max-time"),
                        (args.lock_velocity, "--lock-velocity"), (args.period, "--period"),
                        (args.duration, "--duration")):
        _positive(value, flag)
    _positive(args.settle, "--settle", allow_zero=True)
    if args.bag_every < 1:
        raise UsageError(f"--bag-every {args.bag_every}: expected an integer >= 1")
    try:
        wrap = parse_joint_list(args.wrap, arm.n, "--wrap") if args.wrap else ()
        ap_active = parse_joint_list(args.ap_active, arm.n, "--ap-active") \
            if args.ap_active else None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    ik = None
    if args.goal_xy is not None:
        if q_goal is not None or args.cartesian is not None:
            raise UsageError("--to-xy: give one set-point: --to, --to-xy or --cartesian")
        ik = _inverse_kinematics(arm, roles, args.goal_xy, q0)
        q_goal = np.array(ik.q)
    if args.cartesian is None and q_goal is None:
        raise UsageError("--to DEG,...: the set-point is required (or use --to-xy X,Y or "
                         "--cartesian)")
    if roles.n_p == 0 and args.cartesian is None:
        raise UsageError(f"--active {args.active!r}: every joint is active; an underactuated arm "
                         "needs at least one passive joint")
    animation = None
    if args.animate:
        from uarm_ros.visualization import AnimationError
        from uarm_ros.visualization.cli import Options

        try:
            animation = Options(args, args.animate, prefix="animate-")
        except AnimationError as exc:
            raise UsageError(str(exc)) from None
    if args.sequence != "auto" and args.cartesian is None:
        try:
            parse_sequence(roles, args.sequence)
        except SequenceError as exc:
            raise UsageError(f"--sequence: {exc}") from None
    try:
        criterion = criterion_for(plant_config(plant, args.dt), args.sensor)
    except (SimulationError, PlantConfigError) as exc:
        raise UsageError(str(exc)) from None
    if args.tol is not None:
        tol = float(deg_to_rad(args.tol))
        criterion = criterion.replace(lock_tol=tol, tol=max(tol, criterion.band))
    if args.lock_velocity is not None:
        criterion = criterion.replace(lock_velocity=float(deg_to_rad(args.lock_velocity)))
    return {"arm": arm, "roles": roles, "q0": q0, "q_goal": q_goal, "du": du, "gains": gains,
            "plant": plant, "criterion": criterion, "wrap": wrap, "ap_active": ap_active,
            "animation": animation, "ik": ik}


def _inverse_kinematics(arm: Arm, roles: JointRoles, text: str, q0: Any) -> IKSolution:
    try:
        point = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--to-xy {text!r}: expected X,Y in metres, e.g. 0.3,0.4") from None
    if len(point) != 2 or not all(math.isfinite(v) for v in point):
        raise UsageError(f"--to-xy {text!r}: expected two finite numbers X,Y in metres")
    try:
        return inverse_kinematics(arm, roles, point, q0)
    except UnreachableError as exc:
        raise UsageError(f"--to-xy: {exc}") from None


def _ik_json(ik: IKSolution, r: SimulationResult) -> dict[str, Any]:
    tip = r.arm.tip(r.q_final)
    return {"target_m": [float(v) for v in ik.point], "rule": ik.rule, "reason": ik.reason,
            "q_goal_deg": [round(float(v), 9) for v in np.degrees(ik.q)],
            "tip_m": [float(v) for v in tip],
            "tip_error_m": float(np.hypot(*(tip - ik.point))),
            "tip_tolerance_m": cartesian_tolerance(r.arm, r.lock_tol)}


def _ik_text(ik: IKSolution, r: SimulationResult) -> str:
    d = _ik_json(ik, r)
    return (f"target ({ik.point[0]:g}, {ik.point[1]:g}) m: q^d = "
            f"{[round(v, 4) for v in d['q_goal_deg']]} deg by IK ({ik.rule}: {ik.reason})\n"
            f"tip at ({d['tip_m'][0]:.6f}, {d['tip_m'][1]:.6f}) m, {d['tip_error_m'] * 1e3:.4f} mm "
            f"from the target (joints within {math.degrees(r.lock_tol):g} deg: within "
            f"{d['tip_tolerance_m'] * 1e3:.3f} mm)")


def _ptp_text(r: SimulationResult) -> str:
    seq = "{" + ",".join(map(str, r.sequence_joints)) + "}"
    phases = "-".join(s.value for s in r.sequence.strategies) if r.sequence is not None else "-"
    lines = [f"sequence {seq} ({phases}) on the {r.plant} plant, {r.sensor} sensor, "
             f"du = {list(r.du)}, dt = {r.dt * 1e3:g} ms, lock within "
             f"{math.degrees(r.lock_tol):g} deg, judged within "
             f"{math.degrees(r.criterion.band):g} deg",
             "joint  reached (s)   error (deg)  measured (deg)  encoder (counts)   final (deg)"]
    for j in range(1, r.arm.n + 1):
        t = f"{r.reach_time[j]:11.3f}" if j in r.reach_time else "          -"
        lines.append(f"{j:5d}  {t}   {math.degrees(r.steady_state_error[j]):+11.4f}   "
                     f"{math.degrees(r.measured_error[j]):+13.4f}   {r.error_counts[j]:+15.2f}"
                     f"   {math.degrees(r.q_final[j - 1]):11.4f}")
    steps = round(r.t_end / r.dt)
    lines.append(f"energy (4.45): {r.energy:.1f} N m (sum of |tau| over {steps} steps)")
    rtf = r.t_end / r.wall_time if r.wall_time > 0 else math.inf
    lines.append(f"run ended at t = {r.t_end:.3f} s ({r.status.value}); wall {r.wall_time:.2f} s, "
                 f"{rtf:.0f}x real time")
    lines.append(f"  {r.message}")
    for e in r.events:
        if e.kind.value in ("slip", "refused", "aborted", "stale"):
            lines.append(f"  {e}")
    lines += [f"  {s}" for s in r.stalls]
    return "\n".join(lines)


def _cartesian_text(r: CartesianResult) -> str:
    return "\n".join([
        f"Cartesian control of {r.motion.coordinate_names} on the {r.plant} plant, "
        f"du = {list(r.du)}: {len(r.t)} cycles",
        f"max |error| {r.max_error() * 1e3:.4f} mm overall, "
        f"{r.max_error(after=1.0) * 1e3:.4f} mm after t = 1 s",
        f"energy (4.45): {r.energy:.1f} N m" + ("" if r.completed else
                                                  f"\nstopped: {r.error_message}")])


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        inp = _inputs(args)
    except UsageError as exc:
        print(f"simulate: {exc}", file=sys.stderr)
        return EXIT_USAGE
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    bar = ProgressBar(sys.stderr) if show else None
    try:
        if args.cartesian is not None:
            return _run_cartesian(args, inp, bar)
        return _run_ptp(args, inp, bar)
    except (SimulationError, SequenceError, GainsError, PlantConfigError, ValueError) as exc:
        if bar is not None:
            bar.close()
        print(f"simulate: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _outputs(args: argparse.Namespace, result: Any, plot: Any, bag: Any,
             animation: Any = None) -> None:
    if animation is not None:
        from uarm_ros.visualization import AnimationError
        from uarm_ros.visualization.sources import ptp_frames

        try:
            animation.write(ptp_frames(result, **animation.frame_kw()))
        except AnimationError as exc:
            raise SimulationError(f"--animate: {exc}") from None
    if args.plot:
        plot(result, args.plot)
        print(f"plot: {args.plot}", file=sys.stderr)
    if args.bag:
        from uarm_ros.recording.bagfile import BagError

        try:
            bag(result, args.bag, every=args.bag_every)
        except BagError as exc:
            raise SimulationError(f"--bag: {exc}") from None
        print(f"bag: {args.bag}", file=sys.stderr)


def _run_ptp(args: argparse.Namespace, inp: dict[str, Any], bar: ProgressBar | None) -> int:
    from uarm_ros.simulation.bag import write_ptp_bag
    from uarm_ros.simulation.guarded import simulate_guarded_ptp
    from uarm_ros.simulation.plot import plot_ptp

    options = dict(sequence=args.sequence, du=inp["du"], plant=inp["plant"], sensor=args.sensor,
                   criterion=inp["criterion"], dt=args.dt, max_time=args.max_time,
                   ap_active=inp["ap_active"], progress=bar,
                   record=bool(args.plot or args.bag or args.animate), settle=args.settle,
                   on_slip=args.on_slip, wrap=inp["wrap"], brake_limit=args.brake_limit)
    guarded = None
    if args.guard:
        guarded = simulate_guarded_ptp(inp["arm"], inp["roles"], inp["q0"], inp["q_goal"],
                                       inp["gains"], **options)
        if guarded.kind != "sequence":
            return _guarded_outcome(args, guarded, bar, inp["animation"])
        assert guarded.ptp is not None
        result = guarded.ptp
    else:
        result = simulate_ptp(inp["arm"], inp["roles"], inp["q0"], inp["q_goal"], inp["gains"],
                              **options)
    if bar is not None:
        bar.close()
    ik = inp["ik"]
    if args.json:
        out = result.to_json_dict() if guarded is None else guarded.to_json_dict()
        if ik is not None:
            out["ik"] = _ik_json(ik, result)
        print(json.dumps(out, indent=2))
    else:
        text = _ptp_text(result) + ("" if ik is None else "\n" + _ik_text(ik, result))
        print(text if guarded is None else f"guard: {guarded.message}\n" + text)
    _outputs(args, result, plot_ptp, write_ptp_bag, inp["animation"])
    return exit_code(result)


def exit_code(r: SimulationResult) -> int:
    """The exit status of a PTP run (module docstring); the reason on stderr."""
    if r.status is GoalState.REJECTED or (r.status is GoalState.FAILED and r.failure in (
            Failure.REFUSED, Failure.PLANT, Failure.POWER_CUT, Failure.STALE)):
        print(f"simulate: the run failed: {r.message}", file=sys.stderr)
        return EXIT_REFUSED
    if r.slipped or r.failure is Failure.SLIP:
        print(f"simulate: the brake of joint(s) {list(r.slipped)} slipped: the arm did not "
              "stay where the controller locked it; the result is not the motion asked for",
              file=sys.stderr)
        return EXIT_SLIP
    if r.status is GoalState.SETTLED_OUTSIDE:
        print(f"simulate: {r.message}", file=sys.stderr)
        return EXIT_SETTLED_OUTSIDE
    if not r.done:
        stalls = "".join(f"; {x}" for x in r.stalls)
        print(f"simulate: {r.message}{stalls}", file=sys.stderr)
        return EXIT_NOT_REACHED
    return EXIT_DONE


def _guarded_outcome(args: argparse.Namespace, guarded: Any, bar: ProgressBar | None,
                     animation: Any = None) -> int:
    """A refusal (nothing ran) or a plan the guard fell back to (its steps ran)."""
    if bar is not None:
        bar.close()
    if args.json:
        print(json.dumps(guarded.to_json_dict(), indent=2))
    if guarded.kind == "refused":
        print(f"simulate: {guarded.message}", file=sys.stderr)
        return EXIT_REFUSED
    if not args.json:
        print(f"guard: {guarded.message}\n{guarded.plan.describe()}")
    if animation is not None:
        from uarm_ros.visualization import AnimationError
        from uarm_ros.visualization.sources import plan_frames

        try:
            animation.write(plan_frames(guarded.plan, **animation.frame_kw()))
        except AnimationError as exc:
            raise SimulationError(f"--animate: {exc}") from None
    if args.plot or args.bag:
        print("simulate: --plot and --bag draw point-to-point runs; the guard ran a plan "
              "(python -m uarm_ros.plan --execute plots plans)", file=sys.stderr)
    if not guarded.plan.completed:
        print(f"simulate: the plan stopped: {guarded.plan.execution.error}", file=sys.stderr)
        return EXIT_REFUSED
    if guarded.plan.slips:
        print(f"simulate: the brake of joint(s) {list(guarded.plan.slips)} slipped",
              file=sys.stderr)
        return EXIT_SLIP
    if not guarded.reached:
        print("simulate: the plan ended off its goal or off its surfaces: "
              f"{guarded.plan.report.describe()}", file=sys.stderr)
        return EXIT_NOT_REACHED
    return EXIT_DONE


def _run_cartesian(args: argparse.Namespace, inp: dict[str, Any],
                   bar: ProgressBar | None) -> int:
    from uarm_ros.simulation.bag import write_cartesian_bag
    from uarm_ros.simulation.plot import plot_cartesian

    arm, roles = inp["arm"], inp["roles"]
    coord = 0 if args.cartesian == "x" else 1
    center = args.center if args.center is not None else float(arm.tip(inp["q0"])[coord])
    gains: GainSet = inp["gains"]
    g = gains.gains_for("P")
    if not hasattr(g, "gamma"):
        raise UsageError("--cartesian needs VSC gains (gamma, p, eps) in the P entry")
    law = VariableStructureController(g.gamma, g.p, g.eps, n=roles.n_a)  # type: ignore[union-attr]
    traj = Sinusoid([center], args.amplitude, args.period)
    result = simulate_cartesian(arm, roles, inp["q0"], traj, law, coordinates=args.cartesian,
                                du=inp["du"], plant=inp["plant"], sensor=args.sensor,
                                dt=args.dt, duration=args.duration, progress=bar)
    if bar is not None:
        bar.close()
    if args.json:
        print(json.dumps({"coordinates": result.motion.coordinate_names,
                          "max_error_m": result.max_error(),
                          "max_error_after_1s_m": result.max_error(after=1.0),
                          "energy": result.energy, "completed": result.completed,
                          "error": result.error_message,
                          "final_deg": [math.degrees(v) for v in result.q_final]}, indent=2))
    else:
        print(_cartesian_text(result))
    _outputs(args, result, plot_cartesian, write_cartesian_bag, inp["animation"])
    if not result.completed:
        print(f"simulate: the run stopped: {result.error_message}", file=sys.stderr)
        return EXIT_REFUSED
    return EXIT_DONE
