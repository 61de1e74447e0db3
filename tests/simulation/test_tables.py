"""Chapter 4's simulated examples through the whole loop (runner + MuJoCo plant, 1 ms, the
"ideal" plant: the text's simulator of Appendix B was ideal), against Tables 4.5-4.14 and
Example 4.5.

Tolerances, and why
- Passive joints' reach times: 0.03 s for the exact model (delta = 1), where our runs and the
  text differ by <= 0.015 s in every table (RK4 at 1 ms here; the text's integrator is not
  given); 0.05 s with parameter uncertainty (the text's delta = 2 is 0.027 s from ours).
- Active joint (joint 1) reach times: 0.1 s (about 3 %): the text never says how it decided
  an active joint had reached; ours is the same 0.02 deg criterion (module docs of
  uarm_ros.control.goals.criterion), and our delta = 1 times are within 0.07 s of the text's.
- Steady-state errors: within the lock tolerance 0.02 deg for passive joints (the text's
  0.0200, 0.0199, 0.0202 are the tolerance itself), |e| < 0.002 deg for an active joint that
  the A motion has driven for 0.3 s in sliding mode (0.02 deg * exp(-Gamma 0.3 s) = 0.001 deg
  for Gamma = 10; the text's 0.0013, 0.0015, 0.0014).
- Where the text cannot be reproduced (Table 4.5's delta = 0.5, Table 4.10, Table 4.14's
  joint 3 and the active errors of Tables 4.7 and 4.14), the test says so, asserts what the
  text claims qualitatively and documents the numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uarm_ros.control import VariableStructureController, load_gains, optimal_sequence
from uarm_ros.control.goals import GoalState, RestCriterion
from uarm_ros.control.joint_control import JointController
from uarm_ros.control.trajectories import SetPoint, Sinusoid
from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant import Plant, PlantConfig
from uarm_ros.simulation import simulate_cartesian, simulate_ptp

UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")
UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
D = np.deg2rad
GOAL2 = D([90.0, 90.0])
GOAL3 = D([90.0, 90.0, 90.0])
LOCK = 0.02          # deg


def deg_errors(r):
    return {j: math.degrees(e) for j, e in r.steady_state_error.items()}


def run41(du=1.0, **kw):
    return simulate_ptp(UARM2, "2AP", [0.0, 0.0], GOAL2, load_gains("config/gains/table4_4.yaml"),
                        du=du, record=False, **kw)


# ------------------------------------------------------------------ Example 4.1, Table 4.5
@pytest.mark.parametrize("du, t2, t1, e2_max, tol2", [
    (1.0, 1.43, 3.22, LOCK, 0.03),          # text errors [0.0013, 0.0200]
    (2.0, 1.32, 3.14, LOCK, 0.05),          # text errors [0.0015, 0.0151]
])
def test_example_4_1_table_4_5(du, t2, t1, e2_max, tol2):
    """Table 4.5, P-A from [0, 0] to [90, 90] deg with the Table 4.4 gains; du = delta on all
    four parameters of (B.1). Ours: delta = 1: 1.421 / 3.289 s; delta = 2: 1.293 / 3.124 s."""
    r = run41(du)
    assert r.done and r.sequence_joints == [2, 1]          # "auto": P then A
    assert r.reach_time[2] == pytest.approx(t2, abs=tol2)
    assert r.reach_time[1] == pytest.approx(t1, abs=0.1)
    e = deg_errors(r)
    assert 0.0 <= e[2] <= e2_max and abs(e[1]) < 0.002
    assert r.t_end == pytest.approx(r.reach_time[1] + 0.3, abs=1e-9)   # Appendix B's end


def test_example_4_1_delta_0_5_is_not_the_texts():
    """Table 4.5, delta = 0.5: the text has joint 2 at 1.59 s and joint 1 at 3.10 s with errors
    0.0200 and 0.0005 deg, i.e. joints that approached in sliding mode. With (B.1)'s du = 0.5 on
    all four parameters (the estimate's M is then 0.2-0.5 times the true one), joint 2 arrives
    at the tolerance band at ~28 deg/s and locks while still moving (1.18 s); joint 1's A
    motion overshoots by 2 deg, so the position-only criterion counts it "reached" as it
    crosses the band at speed (2.94 s) and 0.3 s later it is still 0.9 deg away: the run says
    so (settled outside its band, joint 1 0.86 deg outside; joint 2, locked at speed, slid
    0.0009 deg past its band too), it never reports it as done. No reading of the text's
    "multiple delta" we tried (m, I only; l, lc only; m only; I only; the plant scaled instead
    of the model) reproduces both rows of delta = 2 and 0.5.
    A velocity bound on the criterion (1 deg/s: 5 times the sliding-mode speed
    Gamma * 0.02 deg = 0.2 deg/s at the band, so it changes nothing at delta = 1 or 2) makes
    the run converge: joint 2 then locks on its way back at 1.53 s (text 1.59), joint 1 at
    3.66 s (text 3.10: not reproduced), errors within the tolerance (the text's claim that
    uncertainty does not spoil the steady state)."""
    fast = run41(0.5)
    assert fast.reached and fast.reach_time[2] < 1.25 and fast.reach_time[1] < 3.0
    assert abs(deg_errors(fast)[1]) > 0.5             # "reached" while passing through
    assert fast.status is GoalState.SETTLED_OUTSIDE and not fast.done
    assert fast.t_end == pytest.approx(fast.reach_time[1] + 0.3, abs=1e-9)   # judged then
    outside = abs(deg_errors(fast)[1]) - LOCK
    assert f"joint 1 reached at {fast.reach_time[1]:.3f} s" in fast.message
    assert f"then left its band by {outside:.4f} deg" in fast.message
    bound = RestCriterion(lock_velocity=D(1.0))
    slow = run41(0.5, criterion=bound)
    assert slow.done and slow.reach_time[2] == pytest.approx(1.59, abs=0.1)
    assert 3.4 < slow.reach_time[1] < 3.9
    assert all(abs(e) <= LOCK for e in deg_errors(slow).values())
    nominal = run41(1.0, criterion=bound)             # the bound is inert where the text is met
    assert nominal.reach_time == run41(1.0).reach_time


def test_energy_is_a_sum_over_steps_and_scales_with_1_over_dt():
    """(4.45) W = sum_k |tau_1(k dt)|: halving dt doubles W (docs/errata.md#eq-4-45), while the motion
    (reach times) is the same to the step."""
    a, b = run41(), run41(dt=5e-4)
    assert b.energy / a.energy == pytest.approx(2.0, rel=2e-3)
    for j in (1, 2):
        assert b.reach_time[j] == pytest.approx(a.reach_time[j], abs=1.5e-3)


# ------------------------------------------------------------------ Table 4.7 (vertical)
@pytest.mark.parametrize("q0", [[-90.0, 0.0], [90.0, 0.0]])
def test_vertical_2_link_table_4_7_passive_joint(q0):
    """Table 4.7: gravity 9.8 m/s^2, Table 4.6 gains, to [90, 90] deg; joint 2 reaches at
    1.43 s from both starts (ours 1.435 and 1.420 s), error 0.0200 deg. The exact model makes
    the P motion of joint 2 the same as on the horizontal plane, gravity or not."""
    r = simulate_ptp(UARM2.replace(gravity=9.8), "2AP", D(q0), GOAL2,
                     load_gains("config/gains/table4_6.yaml"), wrap=(0,), record=False)
    assert r.done
    assert r.reach_time[2] == pytest.approx(1.43, abs=0.03)
    assert 0.0 <= deg_errors(r)[2] <= LOCK and abs(deg_errors(r)[1]) < 0.002


def test_vertical_2_link_table_4_7_active_joint_needs_the_wrapped_angle():
    """Table 4.7's one surviving joint-1 time, 3.61 s, is that of the start [90, 0] (the scan
    lost the row labels; the value sits between the two joint-2 rows) when joint 1's angle is
    measured modulo 360 deg into [-180, 180), as the text's Matlab simulator evidently did:
    joint 1 is at 217 deg when joint 2 locks, seen as -143 deg, and the A motion turns it
    +233 deg to 90 (= 450) deg: 3.65 s. Unwrapped, it turns -127 deg: 2.68 s."""
    g = load_gains("config/gains/table4_6.yaml")
    arm = UARM2.replace(gravity=9.8)
    wrapped = simulate_ptp(arm, "2AP", D([90.0, 0.0]), GOAL2, g, wrap=(0,), record=False)
    plain = simulate_ptp(arm, "2AP", D([90.0, 0.0]), GOAL2, g, record=False)
    assert wrapped.reach_time[1] == pytest.approx(3.61, abs=0.1)
    assert plain.reach_time[1] == pytest.approx(2.68, abs=0.02)
    assert math.degrees(wrapped.q_final[0]) == pytest.approx(450.0, abs=LOCK)


@pytest.mark.parametrize("arm, goal, text_deg", [
    (UARM2, GOAL2, 0.0736),            # Table 4.7, joint 1
    (UARM3, GOAL3, 0.0709),            # Table 4.14, joint 1
])
def test_texts_active_errors_under_gravity_are_an_unbalanced_gravity_torque(arm, goal, text_deg):
    """The text's steady-state errors of joint 1 under gravity (0.0736 and 0.0709 deg, above its
    own 0.02 deg criterion) are, to three digits, the boundary-layer offset of the A motion's
    VSC (Gamma = 30, P = 60, eps = 0.2) with the gravity torque G_1(q^d) unbalanced:
    Gamma e = s and P s / eps = G_1 / M_11 give e = -eps G_1 / (P Gamma M_11), with the sign of
    a plant that lacked gravity in the A motion (or a controller counting it twice). Ours,
    consistent, converges to 0 (the tests above). Here the A motion runs alone from q^d with a
    model whose gravity is doubled, on the plant with gravity, and settles at that offset."""
    arm = arm.replace(gravity=9.8)
    roles = JointRoles.parse([1], n=arm.n)
    motion = roles.motion(controlled=(0,))
    ctl = JointController(arm.replace(gravity=19.6), motion,
                          VariableStructureController(30.0, 60.0, 0.2), q=goal)
    plant = Plant(arm, roles, PlantConfig.ideal())
    st = plant.reset(goal, 0.0, [True] * roles.n_p)
    ref = SetPoint(goal[:1]).sample(0.0)
    for _ in range(1500):
        st = plant.step(ctl.compute(st.t, st.q, st.qd, ref).tau[:1], [True] * roles.n_p)
    G1 = float(arm.gravity_torque(goal)[0])
    M11 = float(arm.inertia(goal)[0, 0])
    closed = math.degrees(-0.2 * G1 / (60.0 * 30.0 * M11))
    e = math.degrees(goal[0] - st.q[0])
    assert e == pytest.approx(closed, abs=2e-4)
    assert e == pytest.approx(text_deg, abs=1e-3)


# ------------------------------------------------------------------ Example 4.2, Table 4.10
def test_example_4_2_ap_a_table_4_10():
    """Example 4.2 (3-link UARM, I_a = {1, 3}, AP of joints 1 and 2, then A; Table 4.9 gains).
    Its set-points were lost in the scan. We assume Example 4.3's pair, [0,0,0] -> [90,90,90].
    With the exact model every controlled joint's error obeys the same scalar ODE
    e'' = -Gamma e' - P sat((Gamma e + e') / eps) (Gamma = P = 10, eps = 0.2 for joints 1 and 2
    in both phases), so its reach time depends on its own displacement only, integrated here
    independently: 90 deg -> 2.139 s. Joints 1 and 2 therefore reach together (ours 2.139,
    2.145 s), while the text has 1.63 and 2.09 s: by the same ODE those are displacements of
    about 61 and 87 deg, so Example 4.2 did not start both joints 90 deg away (we do not fit
    the set-points to the table). Joint 3 turns -866 deg in the AP phase and, with Gamma = 2,
    reaches in the A motion at 10.5 s (text 5.36 s)."""
    tol = D(LOCK)
    x = np.array([D(90.0), 0.0])
    t = 0.0
    dt = 1e-3

    def f(x):
        return np.array([x[1], -10 * x[1] - 10 * np.clip((10 * x[0] + x[1]) / 0.2, -1, 1)])

    while abs(x[0]) > tol:
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    r = simulate_ptp(UARM3, JointRoles.parse([1, 3], n=3), np.zeros(3), GOAL3,
                     load_gains("config/gains/table4_9.yaml"), max_time=15.0, record=True)
    assert r.done and r.sequence_joints == [2, 1, 3]
    assert [p.strategy for p in r.phases] == ["AP", "A"]
    assert r.phases[0].controlled == (1, 2) and r.phases[1].controlled == (1, 3)
    assert r.reach_time[2] == pytest.approx(t, abs=2e-3)
    assert r.reach_time[1] == pytest.approx(t, abs=0.01)
    assert math.degrees(r.trace.q[:, 2].min()) < -800.0        # joint 3 spins in the AP phase
    assert all(abs(e) <= LOCK for e in deg_errors(r).values())


def test_example_4_2_delta_2_diverges_for_the_assumed_pair_and_says_so():
    """Table 4.10's delta = 2 row converged in the text; for the assumed pair, joint 3's
    spinning internal motion makes our delta = 2 run diverge: the result says so (failed, the
    plant's message), it never returns numbers as if it had worked."""
    r = simulate_ptp(UARM3, JointRoles.parse([1, 3], n=3), np.zeros(3), GOAL3,
                     load_gains("config/gains/table4_9.yaml"), du=2.0, max_time=15.0,
                     record=False)
    assert r.status is GoalState.FAILED and not r.done
    assert "the plant stopped" in r.error


# ------------------------------------------------------------------ Example 4.3
def test_example_4_3_table_4_12_executes_2_3_1():
    """Table 4.12: {2,3,1}, Table 4.11 gains: joint 2 at 2.15 s, joint 3 at 4.30 s, joint 1 at
    8.70 s, errors 0.0200, 0.0202, 0.0014 deg (ours 2.139, 4.278, 8.707 s; 0.0198, 0.0197,
    0.0010)."""
    r = simulate_ptp(UARM3, "3APP", np.zeros(3), GOAL3, load_gains("config/gains/table4_11.yaml"),
                     sequence="2,3,1", record=False)
    assert r.done
    assert r.reach_time[2] == pytest.approx(2.15, abs=0.03)
    assert r.reach_time[3] == pytest.approx(4.30, abs=0.03)
    assert r.reach_time[1] == pytest.approx(8.70, abs=0.1)
    e = deg_errors(r)
    assert 0 <= e[2] <= LOCK and 0 <= e[3] <= LOCK and abs(e[1]) < 0.002


def test_example_4_3_sequence_question_cost_and_energy_favour_3_2_1():
    """Example 4.3 says {2,3,1} is optimal for [0,0,0] -> [90,90,90] (docs/errata.md#example-4-3).
    The cost of (4.42) favours {3,2,1} (0.0816 vs 0.1537, tests/control/test_optimal_sequence),
    and so does the energy (4.45) of the executed runs: W{3,2,1} = 753 N m against
    W{2,3,1} = 972 N m here (1 ms, to 0.3 s after the last joint reached; {3,2,1} also ends
    1.2 s sooner). Both criteria disagree with the text's choice, whose Table 4.12 holds the
    timings of executing {2,3,1} (the test above). "auto" runs {3,2,1}."""
    g = load_gains("config/gains/table4_11.yaml")
    runs = {s: simulate_ptp(UARM3, "3APP", np.zeros(3), GOAL3, g, sequence=s, record=False)
            for s in ("3,2,1", "2,3,1", "auto")}
    best = optimal_sequence(UARM3, JointRoles.parse("3APP"), np.zeros(3), GOAL3)
    assert best.best.label() == "{3,2,1}"
    assert runs["auto"].sequence_joints == [3, 2, 1]
    assert runs["auto"].energy == runs["3,2,1"].energy
    w321, w231 = runs["3,2,1"].energy, runs["2,3,1"].energy
    assert w321 < w231
    assert w321 == pytest.approx(753.0, rel=0.01) and w231 == pytest.approx(972.0, rel=0.01)
    assert all(r.done for r in runs.values())


def test_example_4_3_vertical_table_4_14():
    """Table 4.14: vertical, from [-90, 0, 0], Table 4.13 gains, {2,3,1}: joint 2 at 2.15 s,
    joint 3 at 4.42 s, joint 1 at 4.56 s. Joint 1's 4.56 s (a 0.14 s A motion) needs joint 1's
    angle measured modulo 360 deg, as in Table 4.7: it ends the P motions at -258 deg, seen as
    +102 deg, 12 deg from its set-point (ours 4.564 s; unwrapped 7.50 s). Joint 3: ours
    4.288 s, 0.13 s before the text's: the second P motion starts from rest with the exact
    model, so it lasts 2.14 s as on the horizontal plane (Table 4.12: 4.30 - 2.15); the text's
    2.27 s here is unexplained. Tolerance for joint 3: 0.15 s (3.5 %)."""
    r = simulate_ptp(UARM3.replace(gravity=9.8), "3APP", D([-90.0, 0.0, 0.0]), GOAL3,
                     load_gains("config/gains/table4_13.yaml"), sequence="2,3,1", wrap=(0,),
                     record=False)
    assert r.done
    assert r.reach_time[2] == pytest.approx(2.15, abs=0.03)
    assert r.reach_time[3] == pytest.approx(4.42, abs=0.15)
    assert r.reach_time[1] == pytest.approx(4.56, abs=0.05)
    e = deg_errors(r)
    assert 0 <= e[2] <= LOCK and 0 <= e[3] <= LOCK and abs(e[1]) < 0.002


# ------------------------------------------------------------------ Example 4.5
def run45(du, amplitude=0.13, kinematics="nominal"):
    """x_d = -0.464 + A sin(2 pi t) m from q0 = (90, 90) deg (x0 = -0.464 m), Table 4.4's VSC."""
    return simulate_cartesian(UARM2, "2AP", D([90.0, 90.0]), Sinusoid([-0.464], amplitude, 1.0),
                              VariableStructureController(10.0, 20.0, 0.2), du=du,
                              kinematics=kinematics, duration=3.0)


def test_example_4_5_cartesian_sinusoid_delta_1_and_1_3():
    """Example 4.5 (Figures 4.16, 4.17): x follows a 1 s sinusoid, delta = 1 and 1.3. We read its
    "amplitude 0.26 m" as peak to peak (A = 0.13 m; the literal reading fails, next test). After
    the first second (the start: x_d leaves at 0.82 m/s from an arm at rest), the error is
    1.3e-5 m with the exact model; with delta = 1.3 (dynamics scaled, kinematics calibrated) it
    is amplified to 2 mm, "still acceptable" (the text's words). Tolerances: 5e-5 m for delta =
    1 (the VSC's boundary layer), and for 1.3: more than 20 times that of delta = 1, under 5 mm."""
    exact, unsure = run45(1.0), run45(1.3)
    assert exact.completed and unsure.completed
    assert exact.max_error(after=1.0) < 5e-5
    assert 20 * exact.max_error(after=1.0) < unsure.max_error(after=1.0) < 5e-3


def test_example_4_5_literal_amplitude_and_estimated_kinematics_fail_and_say_so():
    """A = 0.26 m (a 0.52 m swing at 1 Hz on a 0.73 m arm) loses the passive joint's internal
    motion from every start we tried (132 starts on a 30 deg grid of q0, median 0.27 s: the
    torques blow up in 116, J is singular in 12, M_u K_p in 4; A = 0.13 m tracks from 6 of
    them, among them (90, 90) deg); and delta = 1.3 on the kinematics too (x measured
    with 1.3 times the lengths) drives the arm away. Both runs end early with the reason."""
    for r in (run45(1.0, amplitude=0.26), run45(1.3, kinematics="estimate")):
        assert not r.completed and r.error_message
        assert r.t[-1] < 2.0


def test_vertical_pair_with_the_optimal_sequence_diverges_and_says_so():
    """The cost of (4.42) ignores gravity, so "auto" picks {3,2,1} for Table 4.14's pair too; on
    the vertical plane its second P motion (joint 2 driven through joint 1, joint 3 locked at
    90 deg) loses its internal motion and the plant diverges, while the text's {2,3,1} works
    (test above). The run reports it as a failure."""
    r = simulate_ptp(UARM3.replace(gravity=9.8), "3APP", D([-90.0, 0.0, 0.0]), GOAL3,
                     load_gains("config/gains/table4_13.yaml"), wrap=(0,), record=False)
    assert r.sequence_joints == [3, 2, 1] and r.reach_time[3] == pytest.approx(2.15, abs=0.03)
    assert r.status is GoalState.FAILED and 2 not in r.reach_time
