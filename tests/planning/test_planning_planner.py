"""The planner: section 5.3's scenario, an enclosed goal, a 3-link case, AP motions, errors."""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.planning.conftest import ENCLOSED, SHELF, deg
from uarm_ros.model import JointRoles, Strategy
from uarm_ros.planning import (
    NoPathError,
    Obstacles,
    PlanningAssumptionError,
    check_path,
    configurations_collide,
    execute,
    execution_steps,
    ideal_runner,
    load_obstacles,
    plan_path,
    surface_path,
)
from uarm_ros.planning.planner import _Progress


def assert_valid(plan, goal_tol=1e-9):
    """Every segment starts where the previous ended, stays on its own surface, ends at rest at
    a full configuration; the last one is the goal; no sample collides or leaves the limits."""
    q = plan.start
    for seg in plan.segments:
        assert np.array_equal(seg.from_q, q)
        assert np.array_equal(seg.path[0], seg.from_q) and np.array_equal(seg.path[-1], seg.to_q)
        c = list(seg.controlled)
        again = surface_path(plan.arm, seg.motion, seg.from_q, seg.to_q[c]).q[-1]
        assert again == pytest.approx(seg.to_q, abs=1e-9)
        for j in seg.motion.locked:
            assert np.all(seg.path[:, j] == seg.from_q[j])
        q = seg.to_q
    assert np.max(np.abs(q - plan.goal)) < goal_tol
    assert not configurations_collide(plan.arm, plan.obstacles, plan.path).any()
    lim = plan.arm.joint_limits()
    assert np.all(plan.path >= lim[:, 0] - 1e-9) and np.all(plan.path <= lim[:, 1] + 1e-9)


@pytest.fixture(scope="module")
def bins_plan(arm2, roles2, bins):
    return plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, resolution=deg(1)[0])


def test_section_5_3_premise_the_straight_swing_hits_the_upper_bin(arm2, roles2, bins):
    swing = surface_path(arm2, roles2.motion((0,)), deg(0, 0), deg(90)).q
    assert configurations_collide(arm2, bins, swing).any()
    with pytest.raises(NoPathError, match="within 1 segments"):
        plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, max_segments=1)


def test_section_5_3_figure_5_6_path_is_free_in_the_reconstructed_bins(arm2, roles2, bins):
    """Figure 5.6: P to ~[-55, 80], A along q2 = 80 to [24, 80], P to q2 = 0, A to [90, 0]."""
    A, P = roles2.motion((0,)), roles2.motion((1,))
    p1 = surface_path(arm2, P, deg(0, 0), deg(80)).q
    p2 = surface_path(arm2, A, p1[-1], deg(24)).q
    p3 = surface_path(arm2, P, p2[-1], deg(0)).q
    p4 = surface_path(arm2, A, p3[-1], deg(90)).q
    assert np.degrees(p1[-1]) == pytest.approx([-55, 80], abs=0.5)
    assert np.degrees(p3[-1]) == pytest.approx([80, 0], abs=1.5)
    for p in (p1, p2, p3, p4):
        assert not configurations_collide(arm2, bins, p).any()


def test_section_5_3_is_solved_by_fold_swing_unfold(bins_plan):
    """Fewest switches: fold (P) to ~[-55, 80], swing (A) along the fold, unfold (P) onto the
    goal. The text's final A swing (Figure 5.6) is not needed: a P surface reaches [90, 0]
    exactly here, the case the text says a finer discretisation would solve (2 switches vs 3)."""
    plan = bins_plan
    assert plan.strategies == ["P", "A", "P"]
    assert plan.switches == 2
    assert [s.controlled for s in plan.segments] == [(1,), (0,), (1,)]
    fold = np.degrees(plan.via_points[1])
    assert fold == pytest.approx([-55, 80], abs=3.0)
    assert np.degrees(plan.via_points[2][1]) == pytest.approx(fold[1], abs=1e-12)
    assert_valid(plan)
    assert plan.to_json()["path"][-1]["to_deg"] == [90.0, 0.0]


def test_section_5_3_plan_executed_by_the_ideal_closed_loop_touches_nothing(bins_plan):
    """The plan cut into 10 deg P steps at |S| <= 1e-3 and run by the ideal closed loop
    (exact P dynamics): no sample collides; it stays within 1 deg of the planned surfaces
    (we get 0.52 deg, mostly accumulated in q1 over the unfold)."""
    steps = execution_steps(bins_plan)
    run = execute(steps, ideal_runner(bins_plan.arm), bins_plan.start)
    report = check_path(bins_plan, run.q)
    assert report.collision_free
    assert report.max_deviation < np.radians(1.0)
    assert report.goal_error < np.radians(1.0)


def test_shorter_is_preferred_among_fewest_switches(bins_plan, arm2, roles2, bins):
    """Among the P-A-P plans the smallest fold that clears the bin wins: folding to 100 deg
    (also free) is longer."""
    A, P = roles2.motion((0,)), roles2.motion((1,))
    p1 = surface_path(arm2, P, deg(0, 0), deg(100))
    p2 = surface_path(arm2, A, p1.end, [p1.end[0] + deg(90)[0]])
    p3 = surface_path(arm2, P, p2.end, deg(0))
    assert not any(configurations_collide(arm2, bins, p.q).any() for p in (p1, p2, p3))
    assert bins_plan.length < p1.length + p2.length + p3.length


def test_enclosed_goal_has_no_path(arm2, roles2):
    obstacles = load_obstacles(ENCLOSED)
    with pytest.raises(NoPathError, match=r"goal \[90, 0\] deg is enclosed by obstacles"):
        plan_path(arm2, roles2, deg(0, 0), deg(90, 0), obstacles)


def test_start_or_goal_in_collision_or_outside_the_limits(arm2, roles2, bins):
    with pytest.raises(NoPathError, match=r"goal \[40, 0\] deg is in collision: link 2 touches "
                                          r"obstacle 1 \('upper bin'\)"):
        plan_path(arm2, roles2, deg(0, 0), deg(40, 0), bins)
    with pytest.raises(NoPathError, match=r"start \[0, 130\] deg: joint 2 = 130 deg is outside "
                                          r"its limits \[-120, 120\] deg"):
        plan_path(arm2, roles2, deg(0, 130), deg(90, 0), bins)


def test_free_space_plans_take_one_or_two_motions(arm2, roles2):
    none = Obstacles()
    assert plan_path(arm2, roles2, deg(0, 0), deg(50.3, 0), none).strategies == ["A"]
    on_p = surface_path(arm2, roles2.motion((1,)), deg(0, 0), deg(33.3)).end
    assert plan_path(arm2, roles2, deg(0, 0), on_p, none).strategies == ["P"]
    two = plan_path(arm2, roles2, deg(0, 0), deg(50.3, 0.2), none)
    assert sorted(two.strategies) == ["A", "P"]
    assert_valid(two)
    same = plan_path(arm2, roles2, deg(10, 10), deg(10, 10), none)
    assert same.segments == () and same.switches == 0
    assert same.to_json() == {"path": [], "switches": 0,
                              "resolution_deg": {"map": 1.0, "A": 1.0, "P": 1.0}}


def test_three_links_one_actuator(arm3):
    """uarm3 (Table 4.17), joint 1 active: under the shelf to [90, 30, -30]. Each P motion moves
    one passive joint, so at least 3 segments are needed; the shelf forces a fold of joint 2."""
    roles = JointRoles.parse([1], n=3)
    obstacles = load_obstacles(SHELF)
    swing = surface_path(arm3, roles.motion((0,)), deg(0, 0, 0), deg(90)).q
    assert configurations_collide(arm3, obstacles, swing).any()
    plan = plan_path(arm3, roles, deg(0, 0, 0), deg(90, 30, -30), obstacles, resolution=deg(6)[0])
    assert_valid(plan)
    assert 3 <= len(plan.segments) <= 5
    assert set(plan.strategies) == {"A", "P"}
    moved = {j for s in plan.segments if s.strategy is Strategy.P for j in s.controlled}
    assert moved == {1, 2}


def test_ap_motions_with_two_actuators(arm3):
    """Joints 1 and 2 active, joint 3 passive: joint 3 moves only in AP motions (controlled
    with joint 1 or 2), so reaching q3 = 40 deg takes an AP segment."""
    roles = JointRoles.parse([1, 2], n=3)
    plan = plan_path(arm3, roles, deg(0, 0, 0), deg(30, 20, 40), None, resolution=deg(10)[0])
    assert_valid(plan)
    assert "AP" in plan.strategies
    assert all(2 in s.controlled for s in plan.segments if s.strategy is Strategy.AP)


def test_gravity_and_bad_arguments_are_refused(arm2, roles2):
    with pytest.raises(PlanningAssumptionError, match="gravity"):
        plan_path(arm2.replace(gravity=9.81), roles2, deg(0, 0), deg(1, 0))
    with pytest.raises(ValueError, match="goal: expected 2 finite joint angles"):
        plan_path(arm2, roles2, deg(0, 0), deg(1, 0, 0))
    with pytest.raises(ValueError, match="resolution"):
        plan_path(arm2, roles2, deg(0, 0), deg(1, 0), resolution=-1.0)
    with pytest.raises(ValueError, match="roles are for 3 joints"):
        plan_path(arm2, JointRoles.parse([1], n=3), deg(0, 0), deg(1, 0))
    with pytest.raises(ValueError, match="margin"):
        plan_path(arm2, roles2, deg(0, 0), deg(1, 0), margin=-0.1)


def test_margin_thickens_the_links(arm2, roles2, bins):
    """A 3 cm margin on top of the 2 cm half-width makes the fold deeper (the folded arm must
    clear the bin by 5 cm)."""
    thin = plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins)
    thick = plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, margin=0.03)
    assert thick.via_points[1][1] > thin.via_points[1][1] + deg(5)[0]
    assert thick.obstacles.link_radius == pytest.approx(0.05)


def test_progress_bar_is_drawn_when_asked(arm2, roles2, bins, capsys):
    plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, progress=True)
    err = capsys.readouterr().err
    assert "planning [" in err and err.endswith(" done\n")
    plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, progress=False)
    assert capsys.readouterr().err == ""


def test_progress_bar_format():
    buf = io.StringIO()
    bar = _Progress(True, buf)
    bar.update(0.5, "half", force=True)
    bar.close()
    assert buf.getvalue().startswith("\rplanning [###############...............]  50.0% half")


@given(st.floats(-60, 60), st.floats(-60, 60))
@settings(max_examples=8, deadline=None)
def test_free_space_needs_at_most_two_motions(arm2, roles2, q1, q2):
    """Without obstacles the P surface through any goal crosses the A surface through the
    start (q2 = 0) inside Theta, so the fewest-switch plan has one switch at most. Fewest
    switches is exact at the planner's resolution (1 deg): goals within two cells of the
    start are left out (hypothesis found 0.5 deg needing three motions, and 6e-8 deg ending
    1.04e-9 rad away)."""
    assume(max(abs(q1), abs(q2)) >= 2.0)
    plan = plan_path(arm2, roles2, deg(0, 0), deg(q1, q2), Obstacles())
    assert len(plan.segments) <= 2
    assert_valid(plan)
