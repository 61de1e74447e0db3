"""Closed-loop execution of plans (section 5.3: "the motions between the via points ... are
closed-loop motions, executed with the variable structure controller"; each P motion in
10 deg steps on fifth-order polynomials, section 5.2) on the MuJoCo plant.

Numbers (measured, deterministic; the tolerances below leave a margin over them):
- section 5.3's scenario, planned with 1 cm of margin beyond the bins' 2 cm capsules:
  ideal plant + exact state: max deviation from the planned surfaces 0.54 deg, final error
  q1 -0.54 deg, q2 -0.0005 deg, min clearance 12.9 mm; the ideal closed loop of
  :func:`ideal_runner` (perfect tracking, exact dynamics) ends 0.50 deg off in q1 and every
  step end agrees with the VSC's within 0.044 deg: the deviation is the method's, not the
  controller's. It is geometric: without friction a rest-to-rest P step's path does not
  depend on its speed (time scaling, sensitivity.py's scaling law), so |S| below 1e-3 does
  not bound it; it grows with the step size (0.13/0.26/0.52/1.03 deg for 2.5/5/10/20 deg).
- uarm plant + encoders (locked within half a count): max deviation 2.7 deg (q1 at the
  goal), q2 within 0.13 deg, clearance 12.8 mm. The passive joint's dry friction (0.001 N m,
  plant.config) changes the momentum of (5.2) like S does, in proportion to the time spent,
  so section 5.4's faster
  P motions reduce it (exact state: 2.04 deg at 10 deg/s, 0.65 deg at 30 deg/s); the
  encoders' quantisation adds 1-2 deg that does not follow the speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planning.conftest import SHELF, deg
from uarm_ros.analysis.controllability import NotControllableError
from uarm_ros.control.goals import REST_VELOCITY, RestCriterion
from uarm_ros.model import Arm, JointRoles, Strategy
from uarm_ros.planning import (
    check_path,
    configurations_collide,
    execute,
    execution_steps,
    ideal_runner,
    load_obstacles,
    plan_path,
)
from uarm_ros.planning.execution import StepAborted
from uarm_ros.plant import PlantConfig
from uarm_ros.simulation import (
    ClosedLoopRunner,
    SimulationError,
    StepEventKind,
    criterion_for,
    simulate_plan,
)

MARGIN = 0.01            # m planned beyond the file's 2 cm link radius
CLEARANCE = 0.01         # m every executed sample must keep (beyond the 2 cm capsules)
COUNT = 2 * math.pi / 4096


@pytest.fixture(scope="module")
def plan2(arm2, roles2, bins):
    """Section 5.3: [0, 0] -> [90, 0] deg around the bins, fold-swing-unfold (P, A, P)."""
    plan = plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, margin=MARGIN)
    assert plan.strategies == ["P", "A", "P"]
    return plan


@pytest.fixture(scope="module")
def ideal_run(arm2, roles2, plan2, bins):
    return simulate_plan(arm2, roles2, plan2, "ideal", "true", obstacles=bins)


@pytest.fixture(scope="module")
def uarm_run(arm2, roles2, plan2, bins):
    return simulate_plan(arm2, roles2, plan2, "uarm", "encoder", obstacles=bins)


def _touches(arm, obstacles, q, clearance):
    """The planning collision check with the links thickened by ``clearance``."""
    return configurations_collide(arm, obstacles.with_radius(obstacles.link_radius + clearance), q)


# ------------------------------------------------------------------ section 5.3 scenario
def test_ideal_plant_executes_the_bins_plan_on_its_surfaces(ideal_run, arm2, bins):
    run = ideal_run
    assert run.completed and run.ok
    assert [e for e in run.events if not e.routine] == []
    assert all(r.settled for r in run.records)
    q = run.execution.q
    assert len(q) > 20000                       # every 1 ms cycle of ~24 s, true state
    assert not np.any(_touches(arm2, bins, q, CLEARANCE))
    assert run.report.min_clearance >= CLEARANCE
    assert np.degrees(run.report.max_deviation) <= 0.6
    err = np.degrees(run.report.final_error)
    assert abs(err[1]) <= 0.02                  # q2: the lock tolerance (0.02 deg)
    # q1: the P motions' drift from (5.4) (0.54 deg here) is removed by the closing A step of
    # execution_steps(close_at_goal=True); the A motion's VSC ends within the lock tolerance
    assert abs(err[0]) <= 0.02


def test_ideal_plant_closed_loop_agrees_with_the_exact_dynamics(ideal_run, arm2, plan2):
    """Independent derivation: the RK4 integration of the constrained equations with perfect
    tracking (ideal_runner) and the VSC on MuJoCo end every step within 0.08 deg."""
    steps = ideal_run.steps
    ex = execute(steps, ideal_runner(arm2), plan2.start)
    exact = np.array([ex.q[ex.step_index == k][-1] for k in range(len(steps))])
    closed = np.array([r.trace.q[-1] for r in ideal_run.records])
    assert np.degrees(np.max(np.abs(exact - closed))) <= 0.08
    assert np.degrees(np.abs(check_path(plan2, ex.q).final_error[0])) == \
        pytest.approx(np.degrees(abs(ideal_run.report.final_error[0])), abs=0.08)


def test_every_step_ends_at_rest_with_its_brakes(ideal_run, roles2):
    """The runner contract: A steps keep joint 2 braked (it does not move); P steps bring joint
    2 to its target within the lock tolerance; every step ends at rest (the rest criterion's
    1 deg/s, exact state)."""
    for rec in ideal_run.records:
        tr = rec.trace
        assert rec.settled and rec.result.state.value == "succeeded"
        assert np.all(np.abs(tr.qd[-1]) <= REST_VELOCITY)
        if rec.step.strategy is Strategy.A:
            assert np.all(tr.brakes[:, 0])
            assert np.ptp(tr.q[:, 1]) <= 1e-9
        else:
            assert not tr.brakes[1, 0] and tr.brakes[-1, 0]
            assert abs(rec.target_error[0]) <= math.radians(0.02)
        assert tr.t[-1] - tr.t[0] >= rec.step.duration - 1e-9


def test_uarm_plant_with_encoders_stays_clear_and_close(uarm_run, arm2, bins):
    """The testbed (friction, power cut, FB-22 brakes) read through 4096-count encoders."""
    run = uarm_run
    assert run.completed and not run.slips
    q = run.execution.q
    assert not np.any(_touches(arm2, bins, q, CLEARANCE))
    assert len(run.report.colliding) == 0 and len(run.report.outside_limits) == 0
    assert np.degrees(run.report.max_deviation) <= 3.0       # measured 2.7
    err = np.degrees(run.report.final_error)
    assert abs(err[1]) <= 2 * math.degrees(COUNT)            # q2 within two counts
    assert abs(err[0]) <= 2 * math.degrees(COUNT)            # closing A step: measured 0.034
    assert run.report.deviates                               # beyond the default 1 deg: said


def test_uarm_faster_p_motions_drift_less(arm2, roles2, plan2, bins):
    """Section 5.4 raised the P motions to 30 deg/s "to overcome the dry friction": on the uarm
    plant the passive joint's friction moves the momentum of (5.2) in proportion to the time,
    so the same 10 deg steps at 30 deg/s stay closer to the surfaces than at 10 deg/s
    (measured 0.65 and 2.04 deg, with the exact state: with encoders the quantisation adds
    1-2 deg of its own that does not follow the speed)."""
    dev = {}
    for v in (10, 30):
        steps = execution_steps(plan2, threshold=1.0, max_speed=math.radians(v))
        assert {round(math.degrees(s.average_speed)) for s in steps
                if s.strategy is Strategy.P} == {v}
        run = simulate_plan(arm2, roles2, plan2, "uarm", "true", steps=steps, obstacles=bins)
        assert run.completed and not run.slips
        assert not np.any(_touches(arm2, bins, run.execution.q, CLEARANCE))
        dev[v] = math.degrees(run.report.max_deviation)
    assert dev[30] <= 0.8 and dev[10] >= 1.5


# ------------------------------------------------------------------ deviations
def test_large_steps_deviate_and_check_path_flags_it(ideal_run, arm2, roles2, plan2, bins):
    """One step per P segment (about 80 deg) leaves the surface by several degrees: the
    report flags it at the 1 deg tolerance."""
    big = execution_steps(plan2, step=deg(90)[0], threshold=1.0, max_speed=deg(30)[0],
                          close_at_goal=False)
    assert len(big) == 3
    run = simulate_plan(arm2, roles2, plan2, "ideal", "true", steps=big, obstacles=bins)
    assert run.completed
    assert run.report.deviates and not run.ok
    assert np.degrees(run.report.max_deviation) >= 3.0           # measured 4.5
    assert "DEVIATES" in run.report.describe()
    assert run.to_json_dict()["deviates"] is True


def test_fast_steps_with_big_s_follow_the_same_path_without_friction(ideal_run, arm2, roles2,
                                                                      plan2, bins):
    """|S| 40 times the threshold (46 deg/s steps) but the same 10 deg steps: without friction
    the path of a rest-to-rest motion does not depend on its speed (sensitivity.py's scaling
    law), so the closed loop ends where the slow one does."""
    fast = execution_steps(plan2, threshold=1.0, max_speed=deg(60)[0])
    assert max(s.max_abs_s for s in fast) > 30 * 1e-3
    run = simulate_plan(arm2, roles2, plan2, "ideal", "true", steps=fast, obstacles=bins)
    assert run.timings.simulated < 0.5 * ideal_run.timings.simulated
    assert np.degrees(np.max(np.abs(run.execution.q[-1] - ideal_run.execution.q[-1]))) <= 0.05


# ------------------------------------------------------------------ 3 links, one actuator
def test_three_links_one_actuator_closed_loop(arm3):
    """uarm3 (Table 4.17), joint 1 active, under the shelf to [90, 30, -30] deg: every P step
    keeps the other passive joint braked; the executed path stays on the plan's surfaces."""
    roles = JointRoles.parse([1], n=3)
    shelf = load_obstacles(SHELF)
    plan = plan_path(arm3, roles, deg(0, 0, 0), deg(90, 30, -30), shelf,
                     resolution=deg(5)[0], margin=MARGIN)
    assert plan.switches >= 2 and "A" in plan.strategies
    run = simulate_plan(arm3, roles, plan, "ideal", "true", obstacles=shelf)
    assert run.completed and run.ok
    assert not np.any(_touches(arm3, shelf, run.execution.q, CLEARANCE))
    for rec in run.records:
        locked = list(rec.step.motion.locked)
        assert np.max(np.ptp(rec.trace.q[:, locked], axis=0)) <= 1e-6
    assert np.degrees(run.report.max_deviation) <= 0.85        # measured 0.77
    err = np.degrees(np.abs(run.report.final_error))
    assert err[0] <= 0.85 and np.all(err[1:] <= 0.02)
    ex = execute(run.steps, ideal_runner(arm3), plan.start)
    assert np.degrees(np.max(np.abs(ex.q[-1] - run.execution.q[-1]))) <= 0.1


def test_ap_steps_with_two_actuators(arm3):
    """Joints 1 and 2 active, joint 3 passive: AP segments control joint 3 with an active joint
    (the other active joint is the remaining one); each locks joint 3 at its target and holds
    both active joints; the path agrees with the exact dynamics (measured: max deviation
    0.69 deg, the closed loop of ideal_runner ending within 0.1 deg of the VSC's)."""
    roles = JointRoles.parse([1, 2], n=3)
    plan = plan_path(arm3, roles, deg(0, 0, 0), deg(30, 20, 40), None, resolution=deg(10)[0])
    assert "AP" in plan.strategies
    run = simulate_plan(arm3, roles, plan, "ideal", "true")
    assert run.completed and run.ok and all(r.settled for r in run.records)
    locks = [e for e in run.events if e.kind is StepEventKind.LOCK]
    assert {e.joint for e in locks} == {3}
    assert len(locks) == sum(1 for s in run.steps if s.strategy is Strategy.AP)
    assert np.degrees(run.report.max_deviation) <= 0.8
    assert np.degrees(abs(run.report.final_error[2])) <= 0.02
    ex = execute(run.steps, ideal_runner(arm3), plan.start)
    assert np.degrees(np.max(np.abs(ex.q[-1] - run.execution.q[-1]))) <= 0.1


# ------------------------------------------------------------------ events
def test_a_weak_brake_slips_and_is_reported(arm2, roles2, plan2):
    """The A swing accelerates joint 1; the coupling torque on the braked joint 2 (about
    M21 qdd1, 0.04 N m) exceeds a 5 mN m brake: without the controller's brake limit, a SLIP
    event for joint 2. With it (the default) the controller scales joint 1's torque to what
    the weak brake holds: no slip, the limit acted."""
    weak = PlantConfig.uarm().replace(brake_torque=0.005)
    step = next(s for s in execution_steps(plan2) if s.strategy is Strategy.A)
    runner = ClosedLoopRunner(arm2, roles2, plant=weak, brake_limit=False)
    runner(step, step.start_q)
    slips = [e for e in runner.events if e.kind is StepEventKind.SLIP]
    assert slips and slips[0].joint == 2
    assert "joint 2 slipped" in str(slips[0])
    runner = ClosedLoopRunner(arm2, roles2, plant=weak)
    runner(step, step.start_q)
    assert not [e for e in runner.events if e.kind is StepEventKind.SLIP]
    lim = runner.runner.ctx.brake_limit
    assert lim is not None and lim.capacity == 0.005 and lim.count > 0


def test_a_refused_motion_stops_the_execution(arm2, roles2, plan2):
    calls = []

    steps = execution_steps(plan2)

    def refuse_fourth(arm, q, motion):      # the P motion of the 4th step, not the holds
        calls.append(motion)
        if motion.strategy is Strategy.P and np.allclose(q, steps[3].start_q, atol=deg(0.5)[0]):
            raise NotControllableError("M_ua is singular (test)")

    runner = ClosedLoopRunner(arm2, roles2, precheck=refuse_fourth)
    ex = execute(steps, runner, plan2.start)
    assert not ex.completed and ex.steps_run == 4
    assert "refused" in ex.error and "M_ua is singular (test)" in ex.error
    assert runner.failed
    refused = [e for e in runner.events if e.kind is StepEventKind.REFUSED]
    assert len(refused) == 1 and refused[0].step == 3
    assert ex.q[-1] == pytest.approx(runner.plant.state.q)
    with pytest.raises(StepAborted, match="an earlier step was aborted"):
        runner(steps[4], ex.q[-1])


def test_runner_restarts_the_plant_when_called_from_elsewhere(arm2, roles2, plan2):
    steps = execution_steps(plan2)
    runner = ClosedLoopRunner(arm2, roles2)
    first = runner(steps[0], plan2.start)
    assert first.t[0] == 0.0 and first.q[0] == pytest.approx(plan2.start, abs=0)
    elsewhere = first.q[-1] + deg(1, 0)
    second = runner(steps[1], elsewhere)
    assert second.q[0] == pytest.approx(elsewhere, abs=1e-12)
    resets = [e for e in runner.events if e.kind is StepEventKind.PLANT_RESET]
    assert len(resets) == 1 and "restarted there at rest" in resets[0].message
    assert runner.t == pytest.approx(first.t[-1] + second.t[-1])


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize("kw, match", [
    ({"lock_tol": 0.0}, "lock_tol: 0.0; must be a finite number > 0"),
    ({"velocity": math.inf}, "velocity: inf"),
    ({"lock_timeout": -1.0}, "lock_timeout"),
    ({"lock_velocity": 0.0}, "lock_velocity: 0.0 rad/s; must be > 0"),
    ({"hold": -0.1}, "hold: -0.1; must be a finite number >= 0"),
    ({"lock_tol": 0.01, "tol": 0.005}, "tol: 0.005 rad; must be a finite number >= lock_tol"),
])
def test_bad_rest_criteria(kw, match):
    with pytest.raises(ValueError, match=match):
        RestCriterion(**kw)


def test_rest_criterion_defaults_per_plant_and_sensor():
    """One factory (uarm_ros.control.goals.criterion): the tables' 0.02 deg on the ideal plant
    read exactly; one count with dry friction; with encoders half a count to lock, one to
    judge and a 0.1 s rest hold."""
    ideal, uarm = PlantConfig.ideal(), PlantConfig.uarm()
    exact = criterion_for(ideal, "true")
    assert exact.lock_tol == exact.band == pytest.approx(math.radians(0.02)) and exact.hold == 0.02
    friction = criterion_for(uarm, "true")
    assert friction.lock_tol == friction.band == pytest.approx(COUNT)
    enc = criterion_for(ideal, "encoder")
    assert enc.lock_tol == pytest.approx(COUNT / 2) and enc.band == pytest.approx(COUNT)
    assert enc.hold == 0.1 and enc.velocity == REST_VELOCITY == math.radians(1.0)


def test_bad_runner_arguments(arm2, roles2, plan2):
    with pytest.raises(SimulationError, match="below half an encoder count"):
        ClosedLoopRunner(arm2, roles2, sensor="encoder", criterion=RestCriterion())
    with pytest.raises(SimulationError, match="every joint is active"):
        ClosedLoopRunner(arm2, JointRoles.parse([1, 2], n=2))
    with pytest.raises(SimulationError, match="sensor: 'camera'"):
        ClosedLoopRunner(arm2, roles2, sensor="camera")  # type: ignore[arg-type]
    runner = ClosedLoopRunner(arm2, roles2)
    step = execution_steps(plan2)[0]
    with pytest.raises(ValueError, match="q_now: expected 2 joint angles"):
        runner(step, np.zeros(3))
    other = JointRoles.parse([2], n=2)
    with pytest.raises(ValueError, match="this runner's are"):
        ClosedLoopRunner(arm2, other)(step, plan2.start)
    with pytest.raises(SimulationError, match="the plan is for 2 joints"):
        simulate_plan(Arm.from_yaml("config/arms/uarm3.yaml"), "1", plan2)
