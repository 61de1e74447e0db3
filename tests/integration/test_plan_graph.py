"""``plan(q1, ..., qn)`` through the real graph in lockstep (chapter 5 in the node graph): the
sequencer plans from the arm's measured configuration among the obstacles of its
``obstacles`` file and executes the plan closed-loop through the controller, step by step
(a follow goal = the step's motion, plus a quintic trajectory goal), reporting each segment.

- Section 5.3's scenario (uarm2, Table 5.1; config/obstacles/bins.yaml, reconstructed):
  [0, 0] -> [90, 0] deg by fold-swing-unfold (P, A, P); every sample of the plant's true
  state is checked against the bins with the planner's own collision test, the arm ends
  within the plan tolerance (0.5 deg) of the goal. Servo nodes at 1 kHz.
- A goal enclosed by obstacles (config/obstacles/enclosed_goal.yaml): failed with the
  planner's reason, and nothing moved (no goal reached the controller, the true state is
  the start).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.integration.session import Session, write_config
from uarm_msgs_py.status import State
from uarm_ros.model import Arm
from uarm_ros.planning import configurations_collide, load_obstacles

UARM2 = "config/arms/uarm2.yaml"
TABLE_4_4 = "config/gains/table4_4.yaml"
BINS = "config/obstacles/bins.yaml"
ENCLOSED = "config/obstacles/enclosed_goal.yaml"


def uarm2_config(path, obstacles: str, **sequencer):
    return write_config(path, arm=UARM2, roles="2AP", servo_hz=1000.0,
                        controller={"gains": TABLE_4_4},
                        sequencer={"obstacles": obstacles, **sequencer})


@pytest.mark.slow
def test_plan_around_the_bins_is_executed_without_touching_them(ctx, tmp_path):
    """Observed: plan P, A, P (2 switches), 20 steps, about 29 s simulated (21 s wall);
    every true sample clear of the bins; final errors within 0.5 deg."""
    with Session(ctx, uarm2_config(tmp_path / "graph.yaml", BINS), true_state=True) as s:
        cid, end = s.run("plan(90, 0)", timeout=300)
        assert end.state is State.SUCCEEDED, end.message
        q_final = s.graph.plant_node.state.q.copy()
        sim_time = s.t
        assert s.graph.spin_until(lambda: bool(s.true) and s.true[-1].t >= sim_time - 0.01,
                                  timeout=30)
        Q = np.array([x.q for x in s.true])
        progress = [e.message for e in s.of(cid) if e.task is not None]
    text = " ".join(progress)
    assert "plan: 3 segment(s), 2 switch(es)" in text
    assert "P [2] to" in text and "A [1] to" in text
    for k in (1, 2, 3):
        assert f"segment {k}/3" in text
    assert len(Q) >= 0.9 * sim_time * 1000             # nearly every 1 ms sample
    arm = Arm.from_yaml(UARM2)
    hits = configurations_collide(arm, load_obstacles(BINS), Q)
    assert not hits.any(), f"{hits.sum()} samples touch a bin, first at {np.degrees(Q[hits][0])}"
    assert np.all(np.abs(q_final - np.radians([90.0, 0.0])) <= math.radians(0.5))
    assert "final errors" in end.message


def test_an_unreachable_plan_goal_fails_before_anything_moves(ctx, tmp_path):
    cfg = uarm2_config(tmp_path / "graph.yaml", ENCLOSED, plan_margin_m=0.0)
    with Session(ctx, cfg) as s:
        q0 = s.graph.plant_node.state.q.copy()
        cid, end = s.run("plan(90, 0)")
        assert end.state is State.FAILED
        assert end.message.startswith("no plan: goal [90, 0] deg is enclosed by obstacles")
        assert [c for c in s.controller if c.kind != "mode"] == []     # nothing was sent
        assert np.array_equal(s.graph.plant_node.state.q, q0)
        assert s.graph["trajectory"].goal_id is None
