"""The guard before every motion that leaves joints uncontrolled (uarm_ros/control/guard.py):
its prediction against the simulated plant, the margin it keeps, the sequence it chooses, the
plan it falls back to, its refusals (before anything moves) and issue 9's scenario."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from uarm_ros.control import load_gains
from uarm_ros.control.gains import gains_from_dict
from uarm_ros.control.goals import RestCriterion
from uarm_ros.control.guard import (
    AllowedSpace,
    GuardMargins,
    MotionRefused,
    Prediction,
    guard_steps,
    guarded_ptp,
    predict_ptp,
    predict_steps,
    required_torque,
)
from uarm_ros.model import Arm, JointRoles
from uarm_ros.planning import load_obstacles
from uarm_ros.planning.execution import ExecutionStep
from uarm_ros.plant import EventKind
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.guarded import (
    guarded_limits,
    plant_brake_torque,
    plant_friction,
    plant_torque_limit,
    simulate_guarded_ptp,
)
from uarm_ros.simulation.plan_execution import ClosedLoopRunner

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES = JointRoles.parse("3APP")
G411 = load_gains("config/gains/table4_11.yaml")
HALF = RestCriterion.for_sensor("encoder")
FRICTION = plant_friction(UARM3, ROLES, "uarm")
D = np.deg2rad


def test_plant_friction_and_limits_are_the_plants():
    assert FRICTION is not None
    assert FRICTION.coulomb == (0.05, 0.001, 0.001) and FRICTION.viscous == (0.05, 0.0, 0.0)
    assert plant_friction(UARM3, ROLES, "ideal") is None
    assert guarded_limits(UARM3, ROLES, "ideal").limits == (None, None, None)
    assert guarded_limits(UARM3, ROLES, "uarm").limits == UARM3.limits


@pytest.mark.parametrize("sequence", ["3,2,1", "2,3,1"])
def test_the_rollout_is_the_ideal_simulation(sequence):
    """Example 4.3 on the frictionless model at 5 ms against simulate_ptp on the ideal plant at
    1 ms (MuJoCo, RK4): every joint's extremes within 0.3 deg (measured <= 0.15 deg)."""
    p = predict_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411, sequence=sequence)
    s = simulate_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411, sequence=sequence)
    assert p.reached and s.trace is not None
    sim = np.stack([s.trace.q.min(axis=0), s.trace.q.max(axis=0)], axis=1)
    assert np.max(np.abs(p.extremes() - sim)) < D(0.3)


def test_the_drift_of_joint_1_needs_the_friction_in_the_model():
    """A motion whose P phases end with joint 1 still turning: the bearings' 0.001 N m takes
    the passive rows' momentum, so joint 1 ends each P motion at 8-10 deg/s and drifts until
    the lock. On the "uarm" plant with encoders it peaks at 114.9 deg; the frictionless model
    says 83.2 deg, the model with the plant's friction 112.8 deg (asserted: more than 25 deg
    short without friction, within 4 deg with it)."""
    q0, goal = D([-27.8, -5.6, 73.1]), D([35.5, -28.9, -87.0])
    real = simulate_ptp(UARM3, ROLES, q0, goal, G411, sequence="3,2,1", plant="uarm",
                        sensor="encoder", criterion=HALF, max_time=20.0)
    assert real.done and real.trace is not None
    peak = real.trace.q[:, 0].max()
    ideal = predict_ptp(UARM3, ROLES, q0, goal, G411, sequence="3,2,1", criterion=HALF)
    model = predict_ptp(UARM3, ROLES, q0, goal, G411, sequence="3,2,1", criterion=HALF,
                        friction=FRICTION)
    assert peak - ideal.q[:, 0].max() > D(25.0)
    assert abs(peak - model.q[:, 0].max()) < D(4.0)


def test_issue_9s_scenario_stays_inside_every_range():
    """ptp(0, 45, -30) from [0, 0, 0], which cut joint 1's power at +120.4 deg on the graph:
    the guard picks the optimal {2,3,1} (joint 1 predicted within [-28.3, 0] deg) and on the
    "uarm" plant with encoders the motion reaches its goal with every joint inside its range
    throughout, within 1 deg of the predicted excursion."""
    r = simulate_guarded_ptp(UARM3, ROLES, np.zeros(3), D([0.0, 45.0, -30.0]), G411,
                             plant="uarm", sensor="encoder", criterion=HALF, record=True)
    assert r.kind == "sequence" and r.message == "sequence {2,3,1}"
    assert r.ptp is not None and r.ptp.trace is not None and r.reached
    assert not [e for e in r.ptp.plant_events if e.kind in (EventKind.POWER_CUT,
                                                            EventKind.LIMIT)]
    q = r.ptp.trace.q
    assert np.all(np.abs(q) < D(120.0))
    assert np.max(np.abs(np.stack([q.min(axis=0), q.max(axis=0)], axis=1)
                         - r.guarded.chosen.extremes())) < D(1.0)   # type: ignore[union-attr]


def test_a_sequence_that_leaves_the_power_range_is_refused_with_what_would_work():
    """Example 4.3's {2,3,1} turns joint 1 to -140 deg: on the UARM that is the power cut."""
    with pytest.raises(MotionRefused) as info:
        guarded_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411, sequence="2,3,1")
    reason = info.value.reason
    assert reason.startswith("the sequence asked for leaves the allowed space: {2,3,1}: joint 1 "
                             "would reach -139.9")
    assert "its power range [-120, +120] deg less the guard's 5 deg margin" in reason
    assert reason.endswith("sequence {3,2,1} would stay inside")
    v = info.value.predictions[0].violation
    assert v is not None and v.joint == 1 and v.kind == "power range"
    assert v.limit == pytest.approx(D(-120.0)) and v.allowed == pytest.approx(D(-115.0))
    assert math.degrees(v.extreme) == pytest.approx(-139.98, abs=0.3)


def test_the_cheapest_sequence_inside_is_chosen():
    g = guarded_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411)
    assert g.kind == "sequence" and g.sequence is not None and g.sequence.label() == "{3,2,1}"
    assert len(g.predictions) == 1 and g.chosen.ok


@pytest.mark.parametrize("q0, goal, match", [
    ([0, 0, 0], [0, 130, 0], r"the goal \[0, 130, 0\] deg: joint 2 at \+130.00 deg is outside "
                             r"its limits \[-120, \+120\] deg"),
    ([125, 0, 0], [0, 10, 0], r"the start \[125, 0, 0\] deg: joint 1 at \+125.00 deg is "
                              r"outside its power range"),
])
def test_start_and_goal_outside_the_ranges_are_refused(q0, goal, match):
    with pytest.raises(MotionRefused, match=match):
        guarded_ptp(UARM3, ROLES, D(q0), D(goal), G411)


FALLBACK = (D([57.0, 8.8, 86.6]), D([-53.2, 9.7, -2.9]))


def test_no_sequence_inside_falls_back_to_a_plan_inside():
    """Both sequences swing joint 1 past +115 deg (+127.8, +126.1 on the model with the plant's
    friction); the planner, with the ranges less the margins as its joint limits, turns joint 1
    first (A-P-P), and the plan's steps predicted on the model with friction stay inside."""
    g = guarded_ptp(UARM3, ROLES, *FALLBACK, G411, criterion=HALF, friction=FRICTION)
    assert g.kind == "plan" and g.plan is not None and g.sequence is None
    assert g.plan.strategies == ["A", "P", "P"] and len(g.steps) > 3
    assert [p.label for p in g.predictions] == ["{3,2,1}", "{2,3,1}", "plan"]
    assert all(p.violation is not None and p.violation.joint == 1 for p in g.predictions[:2])
    assert g.chosen.ok and g.chosen.q[:, 0].max() <= D(115.0) + 1e-9
    assert g.message.startswith("plan A-P-P (2 switches, ")
    assert "{3,2,1}: joint 1 would reach +127.7" in g.message


def test_without_a_plan_the_refusal_proposes_a_via_point_that_works():
    """P motions do not depend on q1: turning joint 1 first moves their whole joint-1 path;
    the proposed via point (joint 1 turned, the others where they are) is a pure A motion away,
    and from it the guard accepts a sequence."""
    with pytest.raises(MotionRefused) as info:
        guarded_ptp(UARM3, ROLES, *FALLBACK, G411, criterion=HALF, friction=FRICTION,
                    plan=False)
    via = info.value.via
    assert via is not None and np.array_equal(via[1:], FALLBACK[0][1:])
    assert D(-115.0) <= via[0] < FALLBACK[0][0]
    g = guarded_ptp(UARM3, ROLES, via, FALLBACK[1], G411, criterion=HALF, friction=FRICTION)
    assert g.kind == "sequence"


def test_obstacles_are_checked_along_the_prediction():
    """Section 5.3's bins: [0, 0] -> [90, 0] deg by P-A would swing link 2 into the upper bin
    (the A motion); the guard falls back to the fold-swing-unfold plan P-A-P."""
    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    roles = JointRoles.parse("2AP")
    g = guarded_ptp(arm, roles, D([0.0, 0.0]), D([90.0, 0.0]),
                    load_gains("config/gains/table4_4.yaml"),
                    obstacles=load_obstacles("config/obstacles/bins.yaml"))
    v = g.predictions[0].violation
    assert v is not None and v.kind == "obstacle" and v.joint == 2
    assert "link 2 would come within 0.01 m of an obstacle" in v.message
    assert g.kind == "plan" and g.plan is not None and g.plan.strategies == ["P", "A", "P"]


def test_the_allowed_space_keeps_the_margins_but_not_from_the_motions_own_ends():
    space = AllowedSpace(UARM3, ROLES, GuardMargins(), q0=D([118.0, 0.0, 0.0]),
                         q_goal=D([0.0, -119.5, 0.0]))
    assert np.allclose(np.degrees(space.bounds), [[-115, 118], [-119.5, 119], [-119, 119]])
    t = np.array([0.0, 1.0, 2.0])
    q = D([[0.0, 0.0, 0.0], [0.0, 119.2, 0.0], [-117.0, 0.0, 0.0]])
    p = Prediction("x", None, t, q, np.array([0, 0, 1]), True, motions=("P", "A"))
    v = space.check(p)
    assert v is not None and v.joint == 1 and v.kind == "power range"       # 2 deg > 0.2 deg
    assert v.phase == 1 and math.degrees(v.excess) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="guard margin power_range: -1"):
        GuardMargins(power_range=-1)


def test_a_diverged_prediction_is_never_allowed_and_says_so():
    """A rollout that goes non-finite (NaN compares false with every bound) is refused,
    naming the joint and when, instead of passing the bounds or quoting "nan deg"."""
    space = AllowedSpace(UARM3, ROLES, GuardMargins())
    t = np.array([0.0, 1.0, 2.0])
    q = D([[0.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 0.0]])
    q[2, 2] = np.nan
    v = space.check(Prediction("x", None, t, q, np.array([0, 0, 1]), True, motions=("P", "A")))
    assert v is not None and v.joint == 3 and v.phase == 1 and v.excess == math.inf
    assert v.message == "the predicted motion diverges: joint 3 is not finite from t = 2.00 s " \
        "in phase 2 (A)"


def _joint_ranges_kept(run) -> bool:
    if run.ptp is not None:
        assert run.ptp.trace is not None
        q = run.ptp.trace.q
        cut = [e for e in run.ptp.plant_events if e.kind in (EventKind.POWER_CUT,
                                                             EventKind.LIMIT)]
    else:
        q = run.plan.execution.q
        cut = [e for e in run.plan.events if e.kind.value in ("limit", "aborted")]
    return not cut and bool(np.all(np.abs(q) <= D(120.0)))


@pytest.mark.slow
def test_property_accepted_motions_keep_their_ranges_and_reach_refusals_move_nothing(
        monkeypatch):
    """Seeded random start/goal pairs of the 3-link UARM inside its limits, on the "uarm" plant
    with encoders: a motion the guard accepts never cuts joint 1's power nor meets a limiter,
    keeps every joint inside +-120 deg, and reaches its goal; a sequence's excursions are within
    2 deg of the prediction (the 5 deg margin's use; measured <= 0.93 deg over 28 pairs); a
    refusal happens before the first torque (no plant is stepped)."""
    from uarm_ros.plant import Plant

    steps = [0]
    step = Plant.step

    def counted(self, *a, **k):
        steps[0] += 1
        return step(self, *a, **k)

    monkeypatch.setattr(Plant, "step", counted)
    rng = np.random.default_rng(2026)
    kinds = []
    for _ in range(10):
        q0, goal = D(rng.uniform(-115.0, 115.0, 3)), D(rng.uniform(-115.0, 115.0, 3))
        before = steps[0]
        run = simulate_guarded_ptp(UARM3, ROLES, q0, goal, G411, plant="uarm", sensor="encoder",
                                   criterion=HALF, record=True, max_time=40.0)
        kinds.append(run.kind)
        what = f"{np.round(np.degrees(q0), 1)} -> {np.round(np.degrees(goal), 1)}: {run.message}"
        if run.kind == "refused":
            assert steps[0] == before, what
            continue
        assert run.reached and _joint_ranges_kept(run), what
        if run.ptp is not None:
            q = run.ptp.trace.q     # type: ignore[union-attr]
            ext = np.stack([q.min(axis=0), q.max(axis=0)], axis=1)
            assert np.max(np.abs(ext - run.guarded.chosen.extremes())) < D(2.0), what
    assert {"sequence", "plan"} <= set(kinds), kinds


# ------------------------------------------------------------------ the motors' torque
def _step(joint: int, target_deg: float, duration: float, q0: np.ndarray) -> ExecutionStep:
    """A move of ``joint`` (0-based) to ``target_deg`` in ``duration`` s from q0."""
    end = q0.copy()
    end[joint] = D(target_deg)
    return ExecutionStep(0, ROLES.motion(controlled=(joint,)), np.array([D(target_deg)]),
                         duration, q0.copy(), end, 0.0, None)


def test_the_torque_of_an_a_move_is_the_quintics_peak_acceleration_times_m11():
    """Joint 1 alone (the others braked, at rest): tau_1 = M_11(q) qdd_1, the quintic's peak
    acceleration 10 sqrt(3) / 3 * d / T^2 (independent of the differences the guard takes)."""
    q0 = D(np.array([0.0, 40.0, -20.0]))
    step = _step(0, 60.0, 0.5, q0)
    p = predict_steps(UARM3, [step], q0)
    tau = required_torque(UARM3, ROLES, p)
    expected = UARM3.inertia(q0)[0, 0] * 10 * math.sqrt(3) / 3 * D(60.0) / 0.5**2
    assert np.max(np.abs(tau)) == pytest.approx(expected, rel=0.01)


def test_a_p_moves_torque_scales_with_one_over_the_duration_squared():
    """Without friction (and no gravity: the arm is planar) the same path taken twice as
    slowly needs a quarter of the torque."""
    q0 = D(np.array([0.0, 10.0, 0.0]))
    peaks = [np.max(np.abs(required_torque(UARM3, ROLES, predict_steps(
        UARM3, [_step(2, 30.0, T, q0)], q0)))) for T in (1.0, 2.0)]
    assert peaks[0] / peaks[1] == pytest.approx(4.0, rel=0.02)


def test_a_move_faster_than_the_motor_is_refused_with_a_duration_that_works():
    """move(3, 30, 0.01 s): the ideal prediction tracks it, needing thousands of N m at
    joint 1 against 15 (on the graph the controller saturated and joint 3 overshot by
    48 deg); the duration the refusal proposes is accepted."""
    q0 = D(np.array([0.0, 10.0, 0.0]))
    with pytest.raises(MotionRefused) as info:
        guard_steps(UARM3, ROLES, [_step(2, 30.0, 0.01, q0)], q0, friction=FRICTION,
                    torque_limit=(15.0,), what="move joint 3")
    found = re.match(r"move joint 3: too fast for the motor: the model needs ([0-9.e+]+) N m at "
                     r"joint 1 \(t = [0-9.]+ s\), beyond its torque limit 15 N m; a duration of "
                     r"about ([0-9.]+) s instead of 0.01 s keeps within it", info.value.reason)
    assert found, info.value.reason
    assert float(found.group(1)) > 1000.0
    longer = float(found.group(2))
    p = guard_steps(UARM3, ROLES, [_step(2, 30.0, longer, q0)], q0, friction=FRICTION,
                    torque_limit=(15.0,))
    peak = np.max(np.abs(required_torque(UARM3, ROLES, p, FRICTION)))
    assert 10.0 < peak <= 15.0                # the margin (10 % longer) kept, not much more
    # without a limit (a chain without a torque limiter) it is not checked
    guard_steps(UARM3, ROLES, [_step(2, 30.0, 0.01, q0)], q0, friction=FRICTION)


def test_a_ptp_rollout_saturates_as_the_motor_does():
    """A ptp has no duration to refuse: with gains stiffer than the motor (VSC P = 300 rad/s^2,
    peak torque about 70 N m asked) the controller saturates at 15 N m and the uncontrolled
    joints swing otherwise. Unclipped, the rollout of Example 4.3 ({3,2,1}) put joint 1 at
    +158.7 deg (outside its power range: refused wrongly); clipped as the plant clips, joint 1's
    extremes are the plant's within 6 deg (measured -57.7/+90.0 against -52.8/+90.0)."""
    stiff = gains_from_dict({"gains": {k: {"gamma": 10.0, "p": 300.0, "eps": 0.2}
                                       for k in ("P1", "P2", "A")}})
    goal = D([90.0] * 3)
    free = predict_ptp(UARM3, ROLES, np.zeros(3), goal, stiff, sequence="3,2,1",
                       friction=FRICTION)
    clipped = predict_ptp(UARM3, ROLES, np.zeros(3), goal, stiff, sequence="3,2,1",
                          friction=FRICTION, torque_limit=plant_torque_limit("uarm"))
    s = simulate_ptp(UARM3, ROLES, np.zeros(3), goal, stiff, sequence="3,2,1", plant="uarm",
                     max_time=30.0)
    assert s.trace is not None and free.reached and clipped.reached
    plant = np.degrees([s.trace.q[:, 0].min(), s.trace.q[:, 0].max()])
    assert np.max(np.abs(np.degrees(clipped.extremes()[0]) - plant)) <= 6.0
    assert np.degrees(free.extremes()[0, 1]) - plant[1] >= 50.0
    assert plant_torque_limit("ideal") is None and plant_torque_limit("uarm") == 15.0
    with pytest.raises(ValueError, match=r"torque_limit: \[15.0, 15.0\] N m; one number > 0 "
                                         r"for every active joint, or one each \(1\)"):
        predict_ptp(UARM3, ROLES, np.zeros(3), goal, stiff, torque_limit=(15.0, 15.0))


# ------------------------------------------------------------------ the brakes' torque
STIFF = gains_from_dict({"gains": {k: {"gamma": 10.0, "p": 300.0, "eps": 0.2}
                                   for k in ("P1", "P2", "A")}})
BRAKE = plant_brake_torque("uarm")


def test_the_plants_brake_torque():
    assert BRAKE == pytest.approx(5.65, abs=0.005) and plant_brake_torque("ideal") is None
    with pytest.raises(ValueError, match=r"brake_torque: 0.0 N m; must be a finite number > 0"):
        predict_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411, brake_torque=0.0)


def test_a_fast_a_move_that_would_slip_a_brake_is_refused_and_the_plant_agrees():
    """move(1, 90, 0.46 s) from 0: the motor could (13.5 N m of 15) but the braked joint 2
    must hold about 6.5 N m against the FB-22's 5.65: on the uarm plant, without the
    controller's brake limit, it slips (measured 1.5 deg). The refusal names joint 2's brake
    and proposes a duration, which the plant runs without a slip (measured 0.02 deg of
    joint 2's motion, quantisation). With the brake limit (the default) the fast move
    does not slip either: the controller scales joint 1's torque instead (and lags its
    reference), and says so. The duration the guard proposes keeps the prediction's hold
    within 80 %; on the encoders the VSC's torque peaks above the prediction's (11.2-12.0
    N m against 11.0 allowed) and the brake limit scales 4 cycles of it (measured), on the
    true state none."""
    q0 = np.zeros(3)
    fast = _step(0, 90.0, 0.46, q0)
    guard_steps(UARM3, ROLES, [fast], q0, friction=FRICTION, torque_limit=(15.0,))
    with pytest.raises(MotionRefused) as info:
        guard_steps(UARM3, ROLES, [fast], q0, friction=FRICTION, torque_limit=(15.0,),
                    brake_torque=BRAKE, what="move joint 1")
    found = re.match(r"move joint 1: joint 2's brake would slip: holding it needs ([0-9.]+) N m "
                     r"\(t = [0-9.]+ s\), beyond 80% of the 5.65 N m it holds; a duration of "
                     r"about ([0-9.]+) s instead of 0.46 s keeps within it", info.value.reason)
    assert found, info.value.reason
    assert 6.0 < float(found.group(1)) < 7.0
    longer = float(found.group(2))
    slow = _step(0, 90.0, longer, q0)
    guard_steps(UARM3, ROLES, [slow], q0, friction=FRICTION, brake_torque=BRAKE)

    def joint2_travel(step: ExecutionStep, protect: bool) -> tuple[float, set[str], int]:
        run = ClosedLoopRunner(UARM3, ROLES, plant="uarm", sensor="encoder",
                               brake_limit=protect)
        run(step, q0)
        q2 = run.records[-1].trace.q[:, 1]
        lim = run.runner.ctx.brake_limit
        assert (lim is not None) == protect
        return (float(np.degrees(q2.max() - q2.min())), {str(e.kind) for e in run.events},
                0 if lim is None else lim.count)

    moved, kinds, _ = joint2_travel(fast, False)
    assert moved > 0.5 and "slip" in kinds
    moved, kinds, scaled = joint2_travel(fast, True)
    assert moved < 0.1 and "slip" not in kinds and scaled > 0
    moved, kinds, scaled = joint2_travel(slow, True)
    assert moved < 0.1 and "slip" not in kinds and scaled <= 10


def test_a_ptp_whose_gains_would_slip_a_brake_falls_back_to_a_plan_that_does_not():
    """Stiff gains (VSC P = 300) from (-90, 0, 0) to (90, 0, 0): joint 1's saturated A motion
    (15 N m) asks joint 2's brake for about 7.3 N m. Unguarded and without the controller's
    brake limit, the uarm plant slips joint 2 by tens of degrees (measured 63.6); with the
    limit joint 2 stays (0.03 deg) but the A motion, scaled to what the brakes hold and
    decelerating no harder, overshoots into joint 1's power cut at +120 deg. The guard
    refuses both sequences, naming the brake, and its plan (one A step of a duration the
    brakes hold) reaches without a slip."""
    q0, goal = D([-90.0, 0.0, 0.0]), D([90.0, 0.0, 0.0])
    for seq in ("3,2,1", "2,3,1"):
        p = predict_ptp(UARM3, ROLES, q0, goal, STIFF, sequence=seq, friction=FRICTION,
                        torque_limit=15.0, brake_torque=BRAKE)
        assert not p.reached and p.error is not None
        assert re.match(r"joint 2's brake would slip: holding it needs 7\.[0-9]+ N m at t = ",
                        p.error), p.error
    s = simulate_ptp(UARM3, ROLES, q0, goal, STIFF, plant="uarm", sensor="encoder",
                     max_time=20.0, brake_limit=False)
    assert s.trace is not None
    assert np.degrees(np.ptp(s.trace.q[:, 1])) > 10.0 and s.slipped == (2,)
    s = simulate_ptp(UARM3, ROLES, q0, goal, STIFF, plant="uarm", sensor="encoder",
                     max_time=20.0)
    assert s.trace is not None and s.error is not None and not s.slipped
    assert np.degrees(np.ptp(s.trace.q[:, 1])) < 0.1
    assert "left its power range" in s.error, s.error
    g = simulate_guarded_ptp(UARM3, ROLES, q0, goal, STIFF, plant="uarm")
    assert g.kind == "plan" and g.plan is not None and g.guarded is not None
    assert "brake would slip" in g.guarded.message
    assert g.reached and not g.plan.slips


@pytest.mark.parametrize("pair", range(5))
def test_table_4_11s_motions_hold_within_the_brakes(pair):
    """Table 4.11's gains on the uarm model (Example 4.3, then four seeded random pairs within
    +-90 deg, sequence chosen by cost): the brake check changes nothing, the path predicted
    with it is the one without it, to the bit (over 40 random pairs the worst hold measured
    1.7 N m of the 4.5 allowed)."""
    rng = np.random.default_rng(411 + pair)
    q0, goal = (np.zeros(3), D([90.0] * 3)) if pair == 0 else \
        (D(rng.uniform(-90, 90, 3)), D(rng.uniform(-90, 90, 3)))
    kw = dict(friction=FRICTION, torque_limit=15.0)
    free = predict_ptp(UARM3, ROLES, q0, goal, G411, **kw)
    held = predict_ptp(UARM3, ROLES, q0, goal, G411, brake_torque=BRAKE, **kw)
    assert (held.reached, held.error) == (free.reached, free.error)
    assert free.reached or "brake" not in str(free.error)
    np.testing.assert_array_equal(held.q, free.q)
    np.testing.assert_array_equal(held.t, free.t)


def test_a_saturated_final_a_motions_overshoot_is_predicted():
    """Stiff A gains (P = 300) behind an 8 N m torque limiter: joint 1's 180 deg A motion from
    -89.56 deg (where a graph run had left it) overshoots its goal of 90 deg. The plant ran
    into the power cut at +120 deg; the rollout of the final A motion (once taken as the
    straight segment to the goal) predicts the overshoot (measured +144.2 deg, the model
    has no power cut), so the guard refuses both sequences and its plan keeps joint 1 in
    its range."""
    stiff_a = gains_from_dict({"torque_limit": 8.0, "gains": {
        "P1": {"gamma": 10.0, "p": 10.0, "eps": 0.2}, "P2": {"gamma": 10.0, "p": 10.0, "eps": 0.2},
        "A": {"gamma": 10.0, "p": 300.0, "eps": 0.2}}})
    q0, goal = D([-89.56, 0.0, 0.0]), D([90.0, 0.0, 0.0])
    s = simulate_ptp(UARM3, ROLES, q0, goal, stiff_a, plant="uarm", sensor="encoder",
                     max_time=6.0)
    assert s.error is not None and "left its power range" in s.error, s.error
    p = predict_ptp(UARM3, ROLES, q0, goal, stiff_a, friction=FRICTION, torque_limit=8.0,
                    brake_torque=BRAKE)
    assert p.reached and np.degrees(p.extremes()[0, 1]) > 125.0
    g = simulate_guarded_ptp(UARM3, ROLES, q0, goal, stiff_a, plant="uarm", sensor="encoder")
    assert g.kind == "plan" and g.plan is not None and g.guarded is not None
    assert "joint 1 would reach +14" in g.guarded.message, g.guarded.message
    q1 = np.degrees(g.plan.execution.q[:, 0])
    assert g.plan.completed and q1.max() <= 115.0 and abs(q1[-1] - 90.0) <= 0.5
