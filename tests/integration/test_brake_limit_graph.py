"""The controller node's brake limit on the graph (uarm_ros/control/brake_limit.py): the real
nodes in lockstep on the "uarm" plant with the 4096-count encoders, the sequencer's guard
off so that a move the guard refuses reaches the controller. ``move(1, 90, 0.46)`` needs
13.5 N m of joint 1's motor (15 N m) and about 6.5 N m of joint 2's brake (the FB-22 holds
5.65): the controller scales joint 1's torque so the brakes hold, and the verdict says so;
with ``brake_share`` 0 (no limit) the same move slips joint 2 and the verdict names it."""

from __future__ import annotations

import math

import numpy as np
from rclpy.parameter import Parameter

from tests.integration.session import COUNT, Session, write_config
from uarm_msgs_py.status import State


def test_the_controller_keeps_what_it_asks_of_the_brakes_within_them(ctx, tmp_path):
    cfg = write_config(tmp_path / "graph.yaml", sequencer={"guard": False})
    with Session(ctx, cfg, true_state=True) as s:
        controller = s.graph["controller"]
        assert abs(controller.diagnostics()["brake_limit_nm"] - 0.95 * 5.649) < 0.01
        s.true.clear()
        cid, end = s.run("move(1, 90, 0.46)")
        text = " | ".join(e.message for e in s.of(cid))
        q = np.array([js.q for js in s.true])
        assert len(q) > 400
        # joints 2 and 3 stayed where their brakes hold them (the true state, not the counts)
        assert np.abs(q[:, 1:]).max() <= COUNT, np.degrees(np.abs(q[:, 1:]).max(axis=0))
        assert "slipped" not in text, text
        assert "the controller scaled its torques in " in text, text
        assert "so that the brakes would hold (joint 2's was asked up to " in text, text
        assert controller.diagnostics()["brake_limited_cycles"] > 0
        assert end.state is State.SUCCEEDED, text
        assert abs(s.graph.plant_node.state.q[0] - math.radians(90.0)) <= 2 * COUNT
        first = text

        cid, end = s.run("reset(0, 0, 0)")
        assert end.state is State.SUCCEEDED, end.message
        [r] = controller.set_parameters([Parameter("brake_share", value=0.0)])
        assert r.successful, r.reason
        assert controller.diagnostics()["brake_limit_nm"] == "none"
        s.true.clear()
        cid, end = s.run("move(1, 90, 0.46)")
        text = " | ".join(e.message for e in s.of(cid))
        q = np.array([js.q for js in s.true])
        assert np.abs(q[:, 1]).max() > math.radians(0.5), np.degrees(np.abs(q[:, 1]).max())
        assert "the brake of joint(s) [2] slipped" in text, text
        assert "scaled its torques" not in text, text
        print(f"\nmove(1, 90, 0.46) with the brake limit: {first}\nwithout: {text}")


def test_stiff_gains_chatter_on_the_encoders_but_no_brake_slips(ctx, tmp_path):
    """``gains(A, p=300)``: the VSC chatters on the encoder's counts while the plan the guard
    falls back to holds joint 1, up to 15 N m each way; without the limit joint 2's brake
    slipped 7 deg in the first step (measured, and the plan re-planned). With it no brake
    slips: joint 2 goes from 0 to its goal of 30 deg and no farther, joint 3 does not move,
    and the verdicts say the controller scaled its torques."""
    cfg = write_config(tmp_path / "graph.yaml")
    with Session(ctx, cfg, true_state=True) as s:
        cid, end = s.run("gains(A, p=300)")
        assert end.state is State.SUCCEEDED, end.message
        assert s.graph["controller"].ctx.gains.gains_for("A").p == 300.0
        s.true.clear()
        cid, end = s.run("seq(ptp(90, 0, 0), ptp(0, 30, 0))")
        text = " | ".join(e.message for e in s.of(cid))
        assert end.state is State.SUCCEEDED, text
        assert "guard: plan" in text, text
        assert "slipped" not in text, text
        assert "the controller scaled its torques in " in text, text
        q = np.array([js.q for js in s.true])
        assert q[:, 1].min() >= -COUNT and q[:, 1].max() <= math.radians(30.0) + 2 * COUNT, \
            np.degrees([q[:, 1].min(), q[:, 1].max()])
        assert np.abs(q[:, 2]).max() <= COUNT
        assert s.graph["controller"].diagnostics()["brake_limited_cycles"] > 1000
