"""Robustness and the realistic plant: a seeded Monte Carlo over the parameter uncertainty
(B.1), brakes that slip on the "uarm" plant, and Example 4.3 on the testbed with encoders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uarm_ros.control import gains_from_dict, load_gains
from uarm_ros.control.goals import EventKind as GoalEventKind
from uarm_ros.control.goals import GoalState, RestCriterion
from uarm_ros.control.guard import MotionRefused, guarded_ptp
from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant import EventKind, PlantConfig
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.guarded import plant_friction

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
D = np.deg2rad


def test_monte_carlo_over_du_every_run_converges():
    """Example 4.1 (P-A, [0,0] -> [90,90] deg, Table 4.4 gains) with 24 estimates whose four
    factors du = (m, l, lc, I) are drawn independently and uniformly in [0.5, 2] (seed 1996):
    every run reaches every set-point and ends, 0.3 s later, with every error within the
    0.02 deg criterion. Observed: worst reach time 3.31 s (3.29 s exact), worst error
    0.0198 deg. Bounds asserted: done, |e| <= 0.02 deg, reach times < 4 s (the text's delta
    runs: 3.10-3.22 s)."""
    rng = np.random.default_rng(1996)
    g = load_gains("config/gains/table4_4.yaml")
    worst_t, worst_e = 0.0, 0.0
    for du in rng.uniform(0.5, 2.0, size=(24, 4)):
        r = simulate_ptp(UARM2, "2AP", [0.0, 0.0], D([90.0, 90.0]), g, du=du, record=False,
                         max_time=10.0)
        assert r.done, f"du = {du.tolist()}: {r.status.value} {r.error}"
        worst_t = max(worst_t, max(r.reach_time.values()))
        worst_e = max(worst_e, max(abs(math.degrees(e)) for e in r.steady_state_error.values()))
    assert worst_e <= 0.02 and worst_t < 4.0


def test_brake_slip_on_the_uarm_plant_is_reported():
    """A violent A motion of joint 1 (Gamma = 30, P = 200 rad/s^2) with joints 2 and 3 locked at
    0 deg, from the stretched arm: the motor saturates at its 15 N m, and holding joint 2 at rest
    takes M_21 / M_11 * 15 = 7.3 N m (computed here from the model), more than the FB-22's
    5.65 N m (joint 3 needs 2.5 N m: it holds). The plant reports the slip, the runner reports
    it (measured and flagged), and the result says which joint: joint 2 ends 13 deg away
    from where it was locked, which the ideal brake would not allow."""
    g = gains_from_dict({"gains": {"P": {"gamma": 10, "p": 10, "eps": 0.2},
                                   "A": {"gamma": 30, "p": 200, "eps": 0.2}}})
    M = UARM3.inertia(np.zeros(3))
    limit = PlantConfig.uarm().torque_limit
    need = np.abs(M[1:, 0]) / M[0, 0] * limit
    assert need[0] > PlantConfig.uarm().brake_torque > need[1]
    r = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0, 0.0, 0.0]), g, sequence="2,3,1",
                     plant="uarm", max_time=5.0, record=False)
    assert r.slipped == (2,)
    assert any(e.kind is EventKind.SLIP and e.joint == 2 for e in r.plant_events)
    slips = [e for e in r.events if e.kind is GoalEventKind.SLIP]
    assert len(slips) == 1 and slips[0].joint == 2 and "slipped" in slips[0].message
    assert abs(math.degrees(r.steady_state_error[2])) > 1.0
    ideal = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0, 0.0, 0.0]), g, sequence="2,3,1",
                         plant="ideal", max_time=5.0, record=False)
    assert ideal.slipped == () and abs(math.degrees(ideal.steady_state_error[2])) < 1e-3


def test_slip_with_on_slip_fail_stops_the_run():
    g = gains_from_dict({"gains": {"P": {"gamma": 10, "p": 10, "eps": 0.2},
                                   "A": {"gamma": 30, "p": 200, "eps": 0.2}}})
    r = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0, 0.0, 0.0]), g, sequence="2,3,1",
                     plant="uarm", on_slip="fail", max_time=5.0, record=False)
    assert r.status is GoalState.FAILED and r.error.startswith("joint 2 slipped")
    assert r.t_end < 0.1


def test_example_4_3_on_the_uarm_plant_with_encoders():
    """Example 4.3 ([0,0,0] -> [90,90,90], Table 4.11 gains, sequence "auto" = {3,2,1}) on the
    testbed's plant ("uarm" preset: motor friction 0.05 N m Coulomb and 0.05 N m s viscous,
    bearing drag 0.001 N m, the 15 N m motor limit, FB-22 brakes, joint 1's power cut and the
    limiters at +-120 deg) with the 4096-count encoders and the 20 Hz velocity filter in the
    loop. The lock criterion is half an encoder count (0.044 deg): 0.02 deg is a quarter of a
    count, below what the encoder can tell. Asserted: done, no slip, every final error within
    one count (0.088 deg; measured 0.038-0.042), reach times within 25 % of the ideal plant's
    (measured 2.16, 4.35, 8.40 s against 2.14, 4.28, 7.48 s: friction slows the last A motion).
    With the drag first assumed for the bearings (0.01 N m) the first P motion takes the
    passive row's momentum ten times faster: joint 1 ends it turning fast, drifts out of its
    power range and the run fails (simulate_ptp has no guard); the guard, told that friction,
    predicts the runaway and refuses the motion before it moves (asserted last)."""
    g = load_gains("config/gains/table4_11.yaml")
    half_count = RestCriterion.for_sensor("encoder")
    real = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0] * 3), g, plant="uarm",
                        sensor="encoder", criterion=half_count, max_time=15.0, record=False)
    ideal = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0] * 3), g, record=False)
    assert real.done and real.slipped == () and real.sequence_joints == [3, 2, 1]
    one_count = 360.0 / 4096
    assert all(abs(math.degrees(e)) <= one_count for e in real.steady_state_error.values())
    for j in (1, 2, 3):
        assert real.reach_time[j] == pytest.approx(ideal.reach_time[j], rel=0.25)
    cfg = PlantConfig.uarm().replace(bearing_friction=0.01)
    sticky = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0] * 3), g, plant=cfg,
                          sensor="encoder", criterion=half_count, max_time=15.0, record=False)
    assert sticky.status is GoalState.FAILED and "left its power range" in sticky.error
    with pytest.raises(MotionRefused, match=r"\{3,2,1\}: the predicted motion runs away: "
                                            r"joint 1 turns more than a full turn"):
        guarded_ptp(UARM3, JointRoles.parse("3APP"), np.zeros(3), D([90.0] * 3), g,
                    criterion=half_count, plan=False,
                    friction=plant_friction(UARM3, JointRoles.parse("3APP"), cfg))
