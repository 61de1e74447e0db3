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
from uarm_ros.simulation.robustness import Variation, example, parse_laws, run_study

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
D = np.deg2rad


def test_monte_carlo_over_du_every_run_converges():
    """Example 4.1 (P-A, [0,0] -> [90,90] deg, Table 4.4 gains) with 24 estimates whose four
    factors du = (m, l, lc, I) are drawn independently and uniformly in [0.5, 2] (seed 1996;
    the rows of ``default_rng(1996).uniform(0.5, 2, (24, 4))``): every run reaches every
    set-point and ends, 0.3 s later, with every error within the 0.02 deg criterion.
    Observed: worst reach time 3.31 s (3.29 s exact), worst error 0.0198 deg. Bounds
    asserted: done, |e| <= 0.02 deg, reach times < 4 s (the text's delta runs: 3.10-3.22 s)."""
    ex = example("4.1")
    study = run_study(ex, parse_laws("vsc", ex), Variation.parse("all=0.5:2"), 24, 1996, jobs=1)
    assert np.array_equal(study.du, np.random.default_rng(1996).uniform(0.5, 2.0, size=(24, 4)))
    s = study.summaries["vsc"]
    bad = [(x.du, x.message) for x in study.samples["vsc"] if not x.converged]
    assert s.converged == 24, bad
    assert s.error_worst <= 0.02 and s.reach_worst is not None and s.reach_worst < 4.0


def test_section_4_5_pid_is_not_robust_and_the_vsc_is():
    """Section 4.5's claim on Example 4.1, the same 24 rows of du in [0.5, 2]^4 (seed 1996)
    for the VSC (Table 4.4) and the PID of (4.9) (kp 100, kd 20, ki 0: critically damped on
    the exact model): the VSC converges in 24 of 24 runs (worst reach 3.31 s, worst final
    error 0.0198 deg), the PID in 19 of 24 (79 %); its 5 other runs settle outside their band
    (joint 1 crosses its band moving and is 0.025-1.004 deg off when judged 0.3 s later).
    Why: with joint 2 locked the A loop is e'' + k (kd e' + kp e) = 0 with k = M^11/M11, the
    estimate's inertia over the true one (at q = [90, 90] deg), so its damping ratio is
    sqrt(k): every failed PID run has k < 1 (0.58-0.86, overshoot), every converged one
    k > 1 (>= 1.05). The VSC's sliding mode does not depend on k (4.40). The PID is not
    unstable here (no gravity, k > 0): judged 3 s after reaching, all 24 of its runs
    converge; what it loses is the text's performance (reach, then at rest within 0.02 deg
    0.3 s later)."""
    ex = example("4.1")
    laws = parse_laws("vsc,pid", ex)
    laws_pid = laws["pid"]
    study = run_study(ex, laws, Variation.parse("all=0.5:2"), 24, 1996, jobs=1)
    vsc, pid = study.summaries["vsc"], study.summaries["pid"]
    assert (vsc.converged, vsc.runs) == (24, 24)
    assert (pid.converged, pid.runs) == (19, 24) and pid.fraction == pytest.approx(0.7917, abs=1e-4)
    assert pid.statuses == {"settled_outside": 5, "succeeded": 19}
    assert pid.error_worst == pytest.approx(1.0035, abs=1e-3) and vsc.error_worst <= 0.02
    assert vsc.reach_worst == pytest.approx(3.31, abs=0.005)
    q = D([90.0, 90.0])
    m11 = UARM2.inertia(q)[0, 0]
    for x in study.samples["pid"]:
        k = UARM2.scaled(x.du).inertia(q)[0, 0] / m11
        assert x.converged == (k > 1.0), (x.index, k, x.message)
        assert x.converged or "settled outside its band" in x.message
    # Not unstable: judged 3 s after reaching instead of 0.3 s, every one of them converges.
    failed = [x for x in study.samples["pid"] if not x.converged]
    assert [x.index for x in failed] == [1, 4, 8, 11, 21]
    for x in failed:
        r = simulate_ptp(UARM2, ex.roles, ex.q0, ex.q_goal, laws_pid, du=x.du, settle=3.0,
                         max_time=20.0, record=False)
        assert r.done and max(abs(math.degrees(e)) for e in r.steady_state_error.values()) <= 0.02


def test_results_do_not_depend_on_jobs():
    """The same seed gives the same runs, to the bit, in one process or in two workers
    (the first 5 rows of the study above for both laws, among them the two PID runs 1 and 4
    that settle outside their band)."""
    ex = example("4.1")
    laws = parse_laws("vsc,pid", ex)
    one = run_study(ex, laws, Variation.parse("all=0.5:2"), 5, 1996, jobs=1)
    two = run_study(ex, laws, Variation.parse("all=0.5:2"), 5, 1996, jobs=2)
    assert one.samples == two.samples
    assert [x.index for x in two.samples["pid"] if not x.converged] == [1, 4]
    assert [x.index for x in two.samples["pid"]] == list(range(5))
    assert one.to_json_dict() == two.to_json_dict()


def test_only_the_named_factors_vary():
    """m=0.5:2,I=1:1.5 draws columns 1 and 4 (in (B.1)'s order m, l, lc, I) from one
    generator, row by row; l and lc stay exactly 1."""
    du = Variation.parse("I=1:1.5,m=0.5:2").draw(6, 3)
    ref = np.random.default_rng(3).uniform([0.5, 1.0], [2.0, 1.5], size=(6, 2))
    assert np.array_equal(du[:, [0, 3]], ref)
    assert np.all(du[:, 1:3] == 1.0)
    assert np.all((du[:, 0] >= 0.5) & (du[:, 0] < 2.0) & (du[:, 3] >= 1.0) & (du[:, 3] < 1.5))


def test_brake_slip_on_the_uarm_plant_is_reported():
    """A violent A motion of joint 1 (Gamma = 30, P = 200 rad/s^2) with joints 2 and 3 locked at
    0 deg, from the stretched arm: the motor saturates at its 15 N m, and holding joint 2 at rest
    takes M_21 / M_11 * 15 = 7.3 N m (computed here from the model), more than the FB-22's
    5.65 N m (joint 3 needs 2.5 N m: it holds). The plant reports the slip, the runner reports
    it (measured and flagged), and the result says which joint: joint 2 ends 13 deg away
    from where it was locked, which the ideal brake would not allow. (The controller's brake
    limit, off here, prevents this slip: tests/control/test_brake_limit.py.)"""
    g = gains_from_dict({"gains": {"P": {"gamma": 10, "p": 10, "eps": 0.2},
                                   "A": {"gamma": 30, "p": 200, "eps": 0.2}}})
    M = UARM3.inertia(np.zeros(3))
    limit = PlantConfig.uarm().torque_limit
    need = np.abs(M[1:, 0]) / M[0, 0] * limit
    assert need[0] > PlantConfig.uarm().brake_torque > need[1]
    r = simulate_ptp(UARM3, "3APP", np.zeros(3), D([90.0, 0.0, 0.0]), g, sequence="2,3,1",
                     plant="uarm", max_time=5.0, record=False, brake_limit=False)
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
                     plant="uarm", on_slip="fail", max_time=5.0, record=False,
                     brake_limit=False)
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


def test_a_run_that_raises_is_counted_with_its_reason(monkeypatch):
    """A run whose simulation raises (here: a ControlError put in for row 1) is a run that
    did not converge, with status "error" and the exception as its message; the other rows
    are summarised as before and the errored one is left out of the error statistics."""
    import uarm_ros.simulation.robustness as rb
    from uarm_ros.control.errors import ControlError

    real = rb.simulate_ptp

    def flaky(*args, **kw):
        if kw["du"][0] == study_du[1][0]:
            raise ControlError("M_ua is singular")
        return real(*args, **kw)

    ex = example("4.1")
    var = Variation.parse("all=0.9:1.1")
    study_du = var.draw(2, 5)
    monkeypatch.setattr(rb, "simulate_ptp", flaky)
    study = run_study(ex, parse_laws("vsc", ex), var, 2, 5, jobs=1)
    s = study.summaries["vsc"]
    assert (s.runs, s.converged, s.statuses) == (2, 1, {"error": 1, "succeeded": 1})
    bad = study.samples["vsc"][1]
    assert bad.message == "ControlError: M_ua is singular" and bad.last_reach is None
    assert s.error_worst == s.error_median == study.samples["vsc"][0].max_error_deg <= 0.02
    assert "e.g. row 1, du = " in study.table() and "ControlError: M_ua is singular" in study.table()


def test_on_the_vertical_plane_neither_law_meets_the_criterion():
    """Example 4.1 on the vertical plane (gravity 9.8 m/s^2, from [-90, 0] deg, Table 4.6
    gains), 8 rows of du in [0.5, 2]^4 (seed 1996): du mis-estimates gravity, and the VSC
    converges in 1 of 8 (median final error 0.080 deg), the PID in none (median 3.24 deg;
    four rows stop 0.5-3.9 deg short: no integral action). The README's figures."""
    from dataclasses import replace

    base = example("4.1")
    ex = replace(base, arm=base.arm.replace(gravity=9.8), q0=tuple(D([-90.0, 0.0]).tolist()),
                 gains=load_gains("config/gains/table4_6.yaml"))
    study = run_study(ex, parse_laws("vsc,pid", ex), Variation.parse("all=0.5:2"), 8, 1996,
                      jobs=1)
    vsc, pid = study.summaries["vsc"], study.summaries["pid"]
    assert (vsc.converged, pid.converged) == (1, 0)
    assert vsc.error_median == pytest.approx(0.080, abs=5e-4)
    assert pid.error_median == pytest.approx(3.24, abs=5e-3)
    short = sorted(x.error_deg[1] for x in study.samples["pid"]
                   if x.status == "failed" and abs(x.error_deg[2]) < 0.2)
    assert len(short) == 4 and 0.5 < short[0] and short[-1] < 3.9
    vsc_short = sorted(x.error_deg[1] for x in study.samples["vsc"]
                       if x.status == "failed" and abs(x.error_deg[2]) < 0.2)
    assert len(vsc_short) == 3 and 0.02 < vsc_short[0] and vsc_short[-1] < 0.048
