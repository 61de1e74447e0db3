"""The drivers run the same goals (uarm_ros.control.goals): ``simulate_ptp`` and the
plan-execution runner (:meth:`ClosedLoopRunner.run_goal <uarm_ros.simulation.ClosedLoopRunner.run_goal>`)
give the same reach times, final errors and verdicts for Examples 4.1 and 4.3, to the bit
(the same cycle loop and runner; only the driver differs); the graph's side of the
comparison is in tests/integration/test_sequencer_graph.py. The honest verdict of Table
4.5's delta = 0.5 row (settled outside its band) is the same in both."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uarm_ros.control import gains_from_dict, load_gains
from uarm_ros.control.gains import DEFAULT_PID
from uarm_ros.control.goals import GoalState, PtpGoal
from uarm_ros.model import Arm
from uarm_ros.simulation import ClosedLoopRunner, simulate_ptp

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
CASES = {
    "4.1": (UARM2, "2AP", [90.0, 90.0], "config/gains/table4_4.yaml"),
    "4.3": (UARM3, "3APP", [90.0, 90.0, 90.0], "config/gains/table4_11.yaml"),
}


def both(case: str, **kw):
    arm, roles, goal_deg, gains_file = CASES[case]
    gains = load_gains(gains_file)
    goal = np.radians(goal_deg)
    sim = simulate_ptp(arm, roles, np.zeros(arm.n), goal, gains, record=False, max_time=20.0,
                       **kw)
    runner = ClosedLoopRunner(arm, roles, gains, **kw)
    rec = runner.run_goal(PtpGoal(goal, timeout=20.0), np.zeros(arm.n), max_time=20.0)
    return sim, rec, runner


@pytest.mark.parametrize("case", ["4.1", "4.3"])
@pytest.mark.parametrize("plant, sensor", [("ideal", "true"), ("uarm", "encoder")])
def test_simulate_and_plan_execution_agree(case, plant, sensor):
    sim, rec, runner = both(case, plant=plant, sensor=sensor)
    res = rec.result
    assert sim.status is GoalState.SUCCEEDED and res.state is GoalState.SUCCEEDED
    assert res.reach_times == sim.reach_time                      # the same cycles
    assert rec.trace.q[-1].tolist() == sim.q_final.tolist()       # bit for bit
    assert runner.plant.state.t == sim.t_end
    assert runner.energy == pytest.approx(sim.energy, rel=1e-12)


def test_delta_0_5_settles_outside_in_both():
    """Table 4.5's third row: joint 1 reached at 2.937 s, 0.88 deg off when judged."""
    sim, rec, _ = both("4.1", du=0.5)
    assert sim.status is rec.result.state is GoalState.SETTLED_OUTSIDE
    assert rec.result.reach_times == sim.reach_time
    assert sim.message.startswith(rec.result.message)
    assert math.degrees(sim.steady_state_error[1]) == pytest.approx(-0.8803, abs=1e-4)


def test_a_pid_run_at_delta_0_5_settles_outside_in_both():
    """The PID (4.9) with our default gains at delta = 0.5: joint 1 4.08 deg off when judged."""
    pid = gains_from_dict({"gains": {k: dict(DEFAULT_PID) for k in ("P", "AP", "A")}})
    arm, roles, goal_deg, _ = CASES["4.1"]
    goal = np.radians(goal_deg)
    sim = simulate_ptp(arm, roles, np.zeros(2), goal, pid, du=0.5, record=False)
    rec = ClosedLoopRunner(arm, roles, pid, du=0.5).run_goal(PtpGoal(goal), np.zeros(2),
                                                            max_time=20.0)
    assert sim.status is rec.result.state is GoalState.SETTLED_OUTSIDE
    assert rec.result.reach_times == sim.reach_time
    assert math.degrees(sim.steady_state_error[1]) == pytest.approx(4.08, abs=0.01)
