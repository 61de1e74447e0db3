"""Execution steps of section 5.2/5.3 and the check of an executed path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planning.conftest import deg
from uarm_ros.model import Strategy
from uarm_ros.planning import (
    MotionSamples,
    StepAborted,
    check_path,
    execute,
    execution_steps,
    ideal_runner,
    max_sensitivity,
    plan_path,
    surface_path,
)


@pytest.fixture(scope="module")
def plan(arm2, roles2, bins):
    return plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins)


def test_p_segments_are_cut_into_small_steps_below_the_threshold(plan):
    """Section 5.3: P motions in steps of at most 10 deg, each slow enough that the ideal
    closed loop keeps max |S| <= 1e-3 N m (checked by simulating each step again);
    A motions in one step at 20 deg/s (Example 5.3)."""
    steps = execution_steps(plan, step=deg(10)[0], threshold=1e-3, close_at_goal=False)
    by_segment = [[s for s in steps if s.segment == k] for k in range(len(plan.segments))]
    for seg, group in zip(plan.segments, by_segment, strict=True):
        c = list(seg.controlled)
        if seg.strategy is Strategy.A:
            assert len(group) == 1
            assert group[0].average_speed == pytest.approx(deg(20)[0])
            continue
        total = abs(seg.to_q[c] - seg.from_q[c])[0]
        assert len(group) == math.ceil(total / deg(10)[0])
        assert group[0].start_q == pytest.approx(seg.from_q, abs=0)
        assert group[-1].end_q == pytest.approx(seg.to_q, abs=0)
        for a, b in zip(group, group[1:], strict=False):
            assert np.array_equal(a.end_q, b.start_q)
        for st in group:
            disp = float(st.q_c_target[0] - st.start_q[c][0])
            assert abs(disp) <= deg(10)[0] + 1e-12
            again = max_sensitivity(plan.arm, st.motion, st.start_q, disp, st.average_speed)
            assert again <= 1e-3 * (1 + 1e-6)
            assert st.max_abs_s == pytest.approx(again, rel=1e-6)
            on_surface = surface_path(plan.arm, st.motion, st.start_q, st.q_c_target).end
            assert st.end_q == pytest.approx(on_surface, abs=1e-9)


def test_runner_contract_steps_arrive_in_order_from_the_actual_configuration(plan):
    """execute() hands each step and the configuration the previous one ended at."""
    steps = execution_steps(plan)
    seen = []

    def runner(step, q_now):
        seen.append((step, q_now.copy()))
        q = np.vstack([q_now, step.end_q + 0.001])     # a runner that lands 1 mrad off
        return MotionSamples(t=np.array([0.0, step.duration]), q=q, qd=np.zeros_like(q))

    run = execute(steps, runner, plan.start)
    assert [s for s, _ in seen] == list(steps)
    assert np.array_equal(seen[0][1], plan.start)
    for (_, q_next), (prev, _) in zip(seen[1:], seen, strict=False):
        assert q_next == pytest.approx(prev.end_q + 0.001)
    assert run.t[-1] == pytest.approx(sum(s.duration for s in steps))
    assert len(run.residual_qd) == len(steps)


def test_check_path_measures_deviation_and_collisions(plan, arm2, roles2, bins):
    """The plan itself deviates 0 from itself; a copy shifted 2 deg in q1 deviates ~2 deg; the
    straight swing of section 5.3 collides with the upper bin."""
    own = check_path(plan, plan.path)
    assert own.max_deviation < 1e-12 and own.collision_free and own.goal_error < 1e-9
    shifted = check_path(plan, plan.path + deg(2, 0))
    assert np.degrees(shifted.max_deviation) == pytest.approx(2.0, abs=0.05)
    swing = surface_path(arm2, roles2.motion((0,)), deg(0, 0), deg(90)).q
    bad = check_path(plan, swing)
    assert not bad.collision_free and len(bad.colliding) > 0
    assert "samples collide" in bad.describe()
    assert "no sample collides" in own.describe()
    outside = check_path(plan, np.array([[0.0, deg(130)[0]]]))
    assert list(outside.outside_limits) == [0]


def test_ideal_runner_a_steps_are_exact(plan):
    steps = [s for s in execution_steps(plan) if s.strategy is Strategy.A]
    run = ideal_runner(plan.arm)(steps[0], steps[0].start_q)
    assert run.q[-1] == pytest.approx(steps[0].end_q, abs=1e-12)
    assert run.qd[[0, -1]] == pytest.approx(np.zeros((2, 2)), abs=1e-12)


def test_bad_arguments(plan):
    with pytest.raises(ValueError, match="step: 0.0; must be > 0"):
        execution_steps(plan, step=0.0)
    with pytest.raises(ValueError, match="threshold"):
        execution_steps(plan, threshold=-1.0)
    with pytest.raises(ValueError, match=r"executed_q: expected \(N, 2\)"):
        check_path(plan, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="tolerance: -1.0 rad; must be a finite number >= 0"):
        check_path(plan, plan.path, tolerance=-1.0)
    with pytest.raises(ValueError, match="segment_of: expected 3 integer segment indices"):
        check_path(plan, plan.path[:3], segment_of=[0, 1])
    with pytest.raises(ValueError, match=r"segment_of: indices 0..3; the plan has segments 0..2"):
        check_path(plan, plan.path[:3], segment_of=[0, 1, 3])


def test_execute_stops_at_an_aborted_step(plan):
    """A runner raising StepAborted: its partial samples are kept, no later step is run."""
    steps = execution_steps(plan)
    seen = []

    def runner(step, q_now):
        seen.append(step)
        q = np.vstack([q_now, step.end_q])
        samples = MotionSamples(t=np.array([0.0, 0.5]), q=q, qd=np.zeros_like(q))
        if len(seen) == 3:
            raise StepAborted("refused (test)", samples)
        return samples

    run = execute(steps, runner, plan.start)
    assert len(seen) == 3 and not run.completed and run.error == "refused (test)"
    assert run.steps_run == 3 and len(run.q) == 6 and run.q[-1] == pytest.approx(steps[2].end_q)
    assert list(run.segment_of(steps)) == [steps[k].segment for k in run.step_index]
    full = execute(steps, ideal_runner(plan.arm), plan.start)
    assert full.completed and full.error is None and full.steps_run == len(steps)


def test_check_path_per_segment_tolerance_and_obstacles(plan, bins):
    """Measured against its own segment, a sample on segment 1 (A) placed at the start of
    segment 0 deviates; against the whole path it does not. The tolerance flags samples;
    other obstacles (thicker capsules) change the clearance by the added radius."""
    Q = np.vstack([plan.segments[0].path, plan.segments[0].path[:1]])
    seg = np.r_[np.zeros(len(Q) - 1, dtype=np.intp), 1]
    whole = check_path(plan, Q)
    own = check_path(plan, Q, segment_of=seg, tolerance=deg(1)[0])
    assert whole.max_deviation < 1e-9
    assert own.max_deviation > deg(10)[0] and list(own.deviating) == [len(Q) - 1]
    assert own.deviates and not own.ok and "DEVIATES: 1 samples" in own.describe()
    assert not whole.deviates and whole.tolerance is None and whole.deviating.size == 0
    thick = check_path(plan, Q, obstacles=bins.with_radius(bins.link_radius + 0.005))
    assert thick.min_clearance == pytest.approx(whole.min_clearance - 0.005, abs=1e-12)
    assert whole.final_error == pytest.approx(plan.goal - Q[-1])


def test_a_plan_ending_with_a_p_motion_gets_a_closing_a_step():
    """execution_steps(close_at_goal=True) appends an A step onto the goal after a final P
    segment (zero planned displacement), and nothing after a final A segment."""
    from uarm_ros.model import Arm, JointRoles
    from uarm_ros.planning import Obstacles, load_obstacles, plan_path

    arm = Arm.from_yaml("config/arms/uarm2.yaml")
    roles = JointRoles.parse("2AP")
    plan = plan_path(arm, roles, deg(0, 0), deg(90, 0), load_obstacles("config/obstacles/bins.yaml"))
    assert plan.segments[-1].strategy is Strategy.P
    with_close = execution_steps(plan)
    without = execution_steps(plan, close_at_goal=False)
    assert len(with_close) == len(without) + 1
    last = with_close[-1]
    assert last.strategy is Strategy.A and last.motion.controlled == (0,)
    np.testing.assert_array_equal(last.q_c_target, plan.goal[[0]])
    np.testing.assert_allclose(last.start_q, last.end_q, atol=1e-9)   # the plan ends at the goal
    swing = plan_path(arm, roles, deg(0, 0), deg(60, 0), Obstacles())
    assert swing.segments[-1].strategy is Strategy.A
    assert len(execution_steps(swing)) == len(execution_steps(swing, close_at_goal=False))
