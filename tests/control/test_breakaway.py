"""The breakaway integral (uarm_ros/control/breakaway.py): why P motions stall on the "uarm"
plant, that the object makes them converge (also with twice the plant's friction), that it
is inert where nothing stalls (the text's reproductions keep their numbers, bit for bit),
and its parts: the stall detector, the integral's rules, the gains file's section."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.control import load_gains
from uarm_ros.control.breakaway import (
    HALF_COUNT,
    MIN_PROGRESS,
    Breakaway,
    BreakawayVSC,
    StallDetector,
    breakaway_from_dict,
    breakaway_to_dict,
    describe_stall,
)
from uarm_ros.control.errors import GainsError
from uarm_ros.control.gains import gains_from_dict
from uarm_ros.control.goals import RestCriterion
from uarm_ros.control.laws import PIDController, VariableStructureController
from uarm_ros.control.strategies import StrategyPlan
from uarm_ros.control.trajectories import Reference
from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant import PlantConfig
from uarm_ros.sensing.encoder import counts_to_rad, rad_to_counts
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.cli import EXIT_DONE, main

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES = JointRoles.parse("3APP")
G411 = load_gains("config/gains/table4_11.yaml")
PLAIN = dataclasses.replace(G411, breakaway=None)        # Table 4.11's VSC alone
D = np.deg2rad
COUNT = 2.0 * math.pi / 4096
HALF = RestCriterion.for_sensor("encoder")                 # the graph's lock_tol_deg


def uarm(k: float = 1.0) -> PlantConfig:
    """The "uarm" plant with its friction (motor Coulomb and viscous, bearing drag) times k."""
    c = PlantConfig.uarm()
    return c.replace(motor_coulomb=k * c.motor_coulomb, motor_viscous=k * c.motor_viscous,
                     bearing_friction=k * c.bearing_friction)


def test_table_4_11_selects_the_breakaway_vsc_with_its_file_values():
    assert G411.breakaway == Breakaway(integral_time=0.2, window=0.25,
                                       still_band=2 * HALF_COUNT, deadband=HALF_COUNT)
    motion = ROLES.motion(controlled=(1,))
    assert isinstance(G411.law(motion, phase=1), BreakawayVSC)
    assert type(PLAIN.law(motion, phase=1)) is VariableStructureController


# ------------------------------------------------------------------ the cause, with evidence
def test_the_stall_is_the_boundary_layer_against_the_motor_friction():
    """The issue's motion with Table 4.11's plain VSC: inside the layer u = P Gamma e / eps at
    rest, the torque Mbar u; the motor's 0.05 N m of dry friction absorbs it below
    e_stall = F eps / (|Mbar| P Gamma) = 0.1147 deg (Mbar = -0.0500 kg m^2 at q2 = 30 deg). So
    joint 2 never locks: its measured error stays at the first count above e_stall (count 340,
    0.117 deg; count 341 would read 0.029 deg), and joint 1 is commanded just over its
    friction (it creeps away). Tolerances: one count on the error, 5 % on the torque."""
    cfg = uarm()
    plan = StrategyPlan(ROLES.motion(controlled=(1,)), 1e4)
    q = D([0.0, 30.0, 0.0])
    mbar = plan.open_loop(UARM3.inertia(q), np.zeros(3), q).Mbar[0, 0]
    assert mbar == pytest.approx(-0.0500, abs=5e-4)
    e_stall = cfg.motor_coulomb * 0.2 / (abs(mbar) * 10.0 * 10.0)
    assert math.degrees(e_stall) == pytest.approx(0.1147, abs=1e-3)
    r = simulate_ptp(UARM3, ROLES, np.zeros(3), q, PLAIN, plant=cfg, sensor="encoder",
                     criterion=HALF, max_time=6.0, record=True)
    assert not r.done and 2 not in r.reach_time
    measured = float(counts_to_rad(rad_to_counts(r.q_final[1]))[()])
    e = q[1] - measured
    assert e_stall <= e < e_stall + COUNT
    tau = abs(r.trace.tau_cmd[-1, 0])
    assert cfg.motor_coulomb <= tau <= 1.05 * cfg.motor_coulomb
    assert r.stalls and re.fullmatch(r"joint 2 stalled 1\.3 counts from its set-point for "
                                     r"[3-5]\.\d s", r.stalls[0]), r.stalls


# ------------------------------------------------------------------ convergence
def test_the_issues_command_converges(capsys):
    """The command of issue 9, verbatim: exit 0 now (it exited 1 with joint 2 0.117 deg short)."""
    import json

    code = main(["--arm", "config/arms/uarm3.yaml", "--active", "1", "--from", "0,0,0",
                 "--to", "0,30,0", "--gains", "config/gains/table4_11.yaml", "--plant", "uarm",
                 "--sensor", "encoder", "--tol", "0.044", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == EXIT_DONE and data["done"] and data["stalls"] == []
    assert all(abs(v) <= 360 / 4096 for v in data["steady_state_error_deg"].values())


@pytest.mark.parametrize("k", [1.0, 2.0])
@pytest.mark.parametrize("goal", [(0, 10, 0), (0, -30, 0), (10, 10, 10)])
def test_short_motions_converge_with_the_plants_friction_and_twice_it(goal, k):
    """The issue's other motions, with the plant's friction and with twice it (motor Coulomb
    0.1 N m, viscous 0.1 N m s, bearings 0.002 N m): every joint reaches (lock within half a
    count) and ends within one count (true angle; the encoder reads half a count at most
    off). Measured: 1.95-3.44 s to done at 1x, 2.05-3.79 s at 2x."""
    r = simulate_ptp(UARM3, ROLES, np.zeros(3), D(goal), G411, plant=uarm(k), sensor="encoder",
                     criterion=HALF, max_time=12.0)
    assert r.done and not r.slipped and r.stalls == ()
    assert all(abs(e) <= COUNT for e in r.steady_state_error.values())


def _via_move(plant: PlantConfig, *, step: bool):
    """The README's move(2, [60, 10], [1.5s, 3s]) from zero as the controller runs it: a P
    motion of joint 2 (joint 3 braked) following the clamped cubic spline, read by the
    encoders; (its result, the true final angles)."""
    from uarm_ros.control.goals import FollowGoal
    from uarm_ros.control.goals.follow import TrajectoryReference
    from uarm_ros.control.trajectories import CubicSplineTrajectory
    from uarm_ros.simulation.plan_execution import ClosedLoopRunner

    run = ClosedLoopRunner(UARM3, ROLES, G411, plant=plant, sensor="encoder")
    spline = CubicSplineTrajectory([0.0, 1.5, 3.0], D([[0.0], [60.0], [10.0]]))
    goal = FollowGoal(ROLES.motion(controlled=(1,)), TrajectoryReference(spline),
                      targets=[D(10.0)], step=step)
    rec = run.run_goal(goal, np.zeros(3), 12.0)
    return rec.result, run.plant.state.q.copy()


@pytest.mark.parametrize("k", [1.0, 2.0, 4.0])
def test_a_move_of_a_passive_joint_through_via_points_locks_on_its_target(k):
    """A passive joint moved through via points overshoots its last point and stops a count
    or two past it against the friction; the breakaway integral brings it in within the move's
    2 s lock timeout (measured: locked 0.71, 0.81, 0.91 s after the reference ended with the
    plant's friction, twice and four times it), true angle within one count."""
    res, q = _via_move(uarm(k), step=False)
    assert res.state.value == "succeeded", res.message
    assert abs(q[1] - D(10.0)) <= COUNT
    assert 3.0 + 0.3 <= res.reach_times[2] <= 3.0 + 1.5


def test_the_same_follow_goal_as_a_plan_step_is_braked_short_by_its_lock_timeout():
    """Why a move has its own lock timeout: with a plan step's 0.5 s the joint is braked where
    it is, 2.2 counts short (a plan goes on from there; a move would have failed)."""
    res, q = _via_move(uarm(1.0), step=True)
    assert res.state.value == "settled_outside"
    assert "braked by the lock timeout (0.5 s after the reference ended)" in res.message
    assert 1.5 * COUNT <= abs(q[1] - D(10.0)) <= 3 * COUNT


# ------------------------------------------------------------------ inert where nothing stalls
@pytest.mark.parametrize("sequence", ["3,2,1", "2,3,1"])
def test_the_texts_reproductions_do_not_change(sequence):
    """Example 4.3 on the ideal plant (Table 4.12 is {2,3,1}) with table4_11.yaml as it is and
    with its VSC alone: the same torques at every cycle, bit for bit."""
    a = simulate_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), G411, sequence=sequence)
    b = simulate_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), PLAIN, sequence=sequence)
    assert a.trace is not None and b.trace is not None
    assert np.array_equal(a.trace.tau_cmd, b.trace.tau_cmd)
    assert a.reach_time == b.reach_time and a.done


@settings(max_examples=40, deadline=None)
@given(e0=st.floats(-1.5, 1.5).filter(lambda x: abs(x) > 1e-3),
       gamma=st.floats(2.0, 30.0), p=st.floats(5.0, 60.0), eps=st.floats(0.05, 0.5),
       v0=st.floats(-0.5, 0.5))
def test_inert_on_the_exact_model(e0, gamma, p, eps, v0):
    """The law's own claim: on the exact model (qdd = u, no friction) its sliding mode is never
    taken for a stall, from any error (rad) and speed, for any gains with the default window
    long enough (Breakaway.shortest_window): the integral stays 0 all the way in."""
    b = Breakaway(window=max(0.25, Breakaway().shortest_window(gamma)))
    law = BreakawayVSC(gamma, p, eps, breakaway=b)
    q, qd, dt = 0.0, v0, 1e-3
    ref = Reference(np.array([e0]), np.zeros(1), np.zeros(1))
    for k in range(int(6.0 / dt)):
        u = law.update(k * dt, np.array([q]), np.array([qd]), ref)
        assert law.integral[0] == 0.0, f"t = {k * dt:.3f} s, e = {e0 - q:.6f} rad"
        qd += float(u[0]) * dt
        q += qd * dt
        if abs(e0 - q) <= b.deadband and abs(qd) < 1e-3:
            break


# ------------------------------------------------------------------ the object's parts
def _still_joint(law: BreakawayVSC, e: float, seconds: float, dt: float = 1e-3,
                 t0: float = 0.0) -> float:
    ref = Reference(np.array([e]), np.zeros(1), np.zeros(1))
    t = t0
    for _ in range(int(round(seconds / dt))):
        law.update(t, np.zeros(1), np.zeros(1), ref)
        t += dt
    return t


def test_a_stalled_joint_ramps_its_push_after_one_window_and_holds_at_p():
    """Still at e = 0.1 deg (in the layer): nothing for the first window (0.25 s), then the
    integral grows at P sat(Gamma e / eps) / integral_time per second, up to P."""
    law = BreakawayVSC(10.0, 10.0, 0.2)
    e = math.radians(0.1)
    rate = 10.0 * (10.0 * e / 0.2) / 0.2
    t = _still_joint(law, e, 0.25)
    assert law.integral[0] == 0.0
    _still_joint(law, e, 0.5, t0=t)
    assert law.integral[0] == pytest.approx(rate * 0.5, rel=0.01)
    _still_joint(law, e, 60.0, t0=t + 0.5)
    assert law.integral[0] == pytest.approx(10.0)            # bounded by P
    assert law.stalls()[0].duration == pytest.approx(60.75, abs=0.26)


def test_the_push_is_spent_at_the_set_point_or_past_it():
    law = BreakawayVSC(10.0, 10.0, 0.2)
    t = _still_joint(law, math.radians(0.1), 1.0)
    assert law.integral[0] > 0
    law.update(t, np.array([math.radians(0.08)]), np.zeros(1),
               Reference(np.array([math.radians(0.1)]), np.zeros(1), np.zeros(1)))
    assert law.integral[0] == 0.0                       # within the dead band (0.044 deg)
    t = _still_joint(law, math.radians(0.1), 1.0, t0=t + 1e-3)
    law.update(t, np.array([math.radians(0.3)]), np.zeros(1),
               Reference(np.array([math.radians(0.1)]), np.zeros(1), np.zeros(1)))
    assert law.integral[0] == 0.0                       # went past: the error changed sign
    _still_joint(law, math.radians(0.1), 1.0, t0=t + 1e-3)
    law.reset()
    assert law.integral[0] == 0.0 and law.stalls() == []


def test_the_push_is_held_while_the_joint_moves():
    """Once it breaks away (moving more than a count per window) the integral stays as it was."""
    law = BreakawayVSC(10.0, 10.0, 0.2)
    e0 = math.radians(1.0)
    t = _still_joint(law, e0, 1.0)
    held = float(law.integral[0])
    ref = Reference(np.array([e0]), np.zeros(1), np.zeros(1))
    for k in range(300):                                 # 0.3 s at 0.5 deg/s
        law.update(t + k * 1e-3, np.array([math.radians(0.5) * k * 1e-3]), np.zeros(1), ref)
    assert held > 0 and law.integral[0] == held


def test_the_detector_takes_a_joint_flickering_between_two_counts_as_still():
    det = StallDetector(1, Breakaway(), gamma=10.0)
    for k in range(600):
        q = (339 + k % 2) * COUNT              # 2.3 and 1.3 counts short of 30 deg
        det.update(k * 1e-3, [q], [D(30.0) - q], [0.0])
    assert det.lagging == [True] and det.stalls()[0].duration == pytest.approx(0.599, abs=1e-9)


def test_the_detector_lets_a_joint_that_moves_or_a_moving_reference_be():
    det = StallDetector(1, Breakaway(), gamma=10.0)
    for k in range(600):                                 # two counts every 0.25 s: moving
        q = 300 * COUNT + k * 1e-3 * 2 * COUNT / 0.25
        det.update(k * 1e-3, [q], [D(30.0) - q], [0.0])
    assert det.stalls() == []
    det = StallDetector(1, Breakaway(), gamma=10.0)
    for k in range(600):                                 # still, but the reference moves
        det.update(k * 1e-3, [0.0], [0.1], [0.05])
    assert det.stalls() == [] and det.lagging == [False]


def test_the_detector_finds_a_joint_lagging_behind_its_sliding_mode():
    """In the layer, an error that shrinks by less than half of 1 - exp(-Gamma window) in a
    window is lagging even though the joint moves (friction slows the last approach)."""
    det = StallDetector(1, Breakaway(), gamma=10.0)
    e0 = math.radians(0.5)
    for k in range(260):                                 # 20 % of the expected progress
        e = e0 * (1.0 - 0.2 * (1.0 - math.exp(-2.5)) * k / 250)
        det.update(k * 1e-3, [-e], [e], [0.0], [True])
    assert det.lagging == [True] and det.stalls() == []
    assert MIN_PROGRESS == 0.5


def test_the_gains_file_section_and_its_errors():
    b = breakaway_from_dict({"integral_time": 0.5, "window": 0.4, "still_band_deg": 0.1,
                             "deadband_deg": 0.05}, "f.yaml: breakaway")
    assert b.still_band == pytest.approx(D(0.1)) and b.deadband == pytest.approx(D(0.05))
    again = breakaway_from_dict(breakaway_to_dict(b), "x")
    assert dataclasses.astuple(again) == pytest.approx(dataclasses.astuple(b), rel=1e-12)
    assert gains_from_dict({"gains": {"P": {"gamma": 10, "p": 10, "eps": 0.2}},
                            "breakaway": {}}).breakaway == Breakaway()
    with pytest.raises(GainsError, match=r"f.yaml: breakaway: unknown key\(s\) \['speed'\]"):
        breakaway_from_dict({"speed": 1}, "f.yaml: breakaway")
    with pytest.raises(GainsError, match=r"breakaway.window: 'x' is not a number"):
        breakaway_from_dict({"window": "x"}, "breakaway")
    with pytest.raises(GainsError, match=r"breakaway.integral_time: -1.0; must be a finite"):
        breakaway_from_dict({"integral_time": -1}, "g: breakaway")
    with pytest.raises(GainsError, match=r"g: gains.A: breakaway: window 0.25 s is shorter "
                                         r"than 2 ln\(1 \+ still_band/deadband\) / Gamma = "
                                         r"1.1 s for Gamma = 2 1/s"):
        gains_from_dict({"gains": {"A": {"gamma": [10, 2], "p": 10, "eps": 0.2}},
                         "breakaway": {}}, "g")
    pid = gains_from_dict({"gains": {"A": {"kp": 100, "kd": 20, "ki": 0}}, "breakaway": {}})
    assert isinstance(pid.law(ROLES.motion(controlled=(0,))), PIDController)


def test_describe_stall():
    assert describe_stall(2, 1.3 * COUNT, 2.04, COUNT) == \
        "joint 2 stalled 1.3 counts from its set-point for 2.0 s"
    assert describe_stall(1, -COUNT, 0.5, COUNT) == \
        "joint 1 stalled 1 count from its set-point for 0.5 s"
    assert describe_stall(3, math.radians(0.03), 1.0) == \
        "joint 3 stalled 0.030 deg from its set-point for 1.0 s"
