"""The simulated UARM (section 4.8.1): integration, brakes, actuator, limits, encoders.

Expected values come from the Pinocchio model (an engine independent of MuJoCo), from
closed-form solutions, or from the hardware numbers of section 4.8.1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uarm_ros.model import Arm
from uarm_ros.plant import (
    FB22_RATED_TORQUE,
    EventKind,
    Plant,
    PlantConfig,
    PlantError,
    make_plant,
)
from uarm_ros.sensing import counts_to_rad

DEG = math.pi / 180


def uarm3(gravity: float = 0.0) -> Arm:
    return Arm.from_yaml("config/arms/uarm3.yaml").replace(gravity=gravity)


def energy(arm: Arm, q: np.ndarray, qd: np.ndarray) -> float:
    """K + U from the Pinocchio model: a second engine judges MuJoCo's trajectory."""
    return arm.kinetic_energy(q, qd) + arm.potential_energy(q)


def holding_torque_needed(arm: Arm, q: np.ndarray, tau1: float) -> np.ndarray:
    """Torque the brakes of joints 2, 3 must supply when both are locked at rest in q and
    joint 1 receives tau1: (3.3)-(3.4) with qdd_l = 0, qd = 0 (from the model)."""
    M, b = arm.inertia(q), arm.bias(q, np.zeros(3))
    qdd1 = (tau1 - b[0]) / M[0, 0]
    return M[1:, 0] * qdd1 + b[1:]


# ------------------------------------------------------------------ integration
@pytest.mark.parametrize("gravity, tol", [(0.0, 1e-10), (9.81, 1e-7)])
def test_free_motion_conserves_energy_with_rk4_at_1_ms(gravity: float, tol: float) -> None:
    """Ideal plant, brakes released, no torque: the total energy of a fast 5 s swing stays
    within ``tol`` (relative). RK4's error is O(dt^4): measured 2e-12 (horizontal) and 2.4e-8
    (g = 9.81); an Euler step would drift by percent."""
    arm = uarm3(gravity)
    plant = Plant(arm, "3APP", PlantConfig.ideal())
    plant.reset([0.3, -0.8, 1.2], [2.0, -3.0, 4.0])
    e0 = energy(arm, plant.state.q, plant.state.qd)
    worst = 0.0
    for _ in range(50):
        s = plant.steps(100, [0.0], [False, False])
        worst = max(worst, abs(energy(arm, s.q, s.qd) - e0) / e0)
    assert s.t == pytest.approx(5.0, abs=1e-9)
    assert worst < tol


def test_energy_error_shrinks_as_dt_to_the_fourth() -> None:
    """Halving dt divides RK4's energy error by ~16 (we ask for > 8: order >= 3)."""
    arm = uarm3(9.81)
    errors = []
    for dt in (4e-3, 2e-3):
        cfg = PlantConfig.ideal().replace(dt=dt, stop_solref=(2 * dt, 1.0),
                                          friction_solref=(2 * dt, 1.0))
        plant = Plant(arm, "3APP", cfg)
        plant.reset([0.3, -0.8, 1.2], [2.0, -3.0, 4.0])
        e0 = energy(arm, plant.state.q, plant.state.qd)
        s = plant.steps(round(2.0 / dt), [0.0], [False, False])
        errors.append(abs(energy(arm, s.q, s.qd) - e0))
    assert errors[0] / errors[1] > 8.0


def test_free_motion_follows_the_model_integrated_by_scipy() -> None:
    """One engine integrates what the other differentiates: 1 s of driven motion under
    gravity, MuJoCo RK4 at 1 ms against DOP853 (rtol 1e-12) on Pinocchio's
    M^-1 (tau - b). Measured: 9e-10 rad and 9e-9 rad/s apart."""
    arm = uarm3(9.81)
    q0, qd0 = np.array([0.4, 0.9, -0.5]), np.array([1.0, -0.5, 0.7])
    tau = np.array([2.0, 0.0, 0.0])

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[3:], arm.forward_dynamics(x[:3], x[3:], tau)])

    ref = solve_ivp(rhs, (0.0, 1.0), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-12, atol=1e-12).y[:, -1]
    plant = Plant(arm, "3APP", PlantConfig.ideal())
    plant.reset(q0, qd0)
    s = plant.steps(1000, [2.0], [False, False])
    np.testing.assert_allclose(s.q, ref[:3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(s.qd, ref[3:], rtol=0, atol=1e-7)


# ------------------------------------------------------------------ brakes
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_engaged_brakes_hold_while_joint_1_is_driven(gravity: float) -> None:
    """Joints 2, 3 locked by FB-22 brakes (5.65 N m) while joint 1 swings for 3 s; the load
    (computed from the model) stays below half the rating; drift < 1e-12 rad."""
    arm = uarm3(gravity)
    plant = Plant(arm, "3APP", PlantConfig.uarm())
    q0 = np.array([0.3, 0.5, -0.4])
    plant.reset(q0, brakes=[True, True])
    worst_load, drift = 0.0, 0.0
    for k in range(3000):
        s = plant.state
        # a PD on joint 1 around q0 plus a 1 Hz, 1 N m excitation (and gravity compensation)
        tau = (arm.gravity_torque(s.q)[0] - 100 * (s.q[0] - q0[0]) - 20 * s.qd[0]
               + math.sin(2 * math.pi * k * plant.dt))
        if k % 100 == 0:
            worst_load = max(worst_load, np.abs(holding_torque_needed(arm, s.q, tau)).max())
        s = plant.step([tau], [True, True])
        drift = max(drift, np.abs(s.q[1:] - q0[1:]).max())
    assert worst_load < 0.5 * FB22_RATED_TORQUE
    assert drift < 1e-12
    assert not s.any_slip and s.events == ()
    assert np.all(np.abs(plant.holding_torque()) < FB22_RATED_TORQUE)


def test_brake_slips_and_is_reported_when_the_load_exceeds_its_rating() -> None:
    """Joint 1 driven hard enough that joint 2's brake would have to supply twice its
    5.65 N m: joint 2 slips, the plant reports joint 2 with the time and the displacement."""
    arm = uarm3()
    cfg = PlantConfig.uarm().replace(motor_stall_torque=math.inf)
    plant = Plant(arm, "3APP", cfg)
    q0 = np.array([0.0, 0.5, -0.4])
    plant.reset(q0, brakes=[True, True])
    need_per_newton_metre = holding_torque_needed(arm, q0, 1.0)[0]
    tau1 = 2 * FB22_RATED_TORQUE / abs(need_per_newton_metre)
    s = plant.steps(200, [tau1], [True, True])
    slips = [e for e in s.events if e.kind is EventKind.SLIP]
    assert [e.joint for e in slips] == [2]
    assert slips[0].t < 0.2 and abs(slips[0].value) > cfg.slip_threshold
    assert s.slipped[0] and s.any_slip
    assert abs(s.slip[0]) > 10 * cfg.slip_threshold  # it keeps going: a real slip
    # the slip goes against the drive, as the reaction on joint 2 does
    assert np.sign(s.slip[0]) == -np.sign(need_per_newton_metre * tau1)


def test_same_drive_below_the_rating_does_not_slip() -> None:
    arm = uarm3()
    plant = Plant(arm, "3APP", PlantConfig.uarm().replace(motor_stall_torque=math.inf))
    q0 = np.array([0.0, 0.5, -0.4])
    plant.reset(q0, brakes=[True, True])
    need = holding_torque_needed(arm, q0, 1.0)
    tau1 = 0.8 * FB22_RATED_TORQUE / np.abs(need).max()
    s = plant.steps(200, [tau1], [True, True])
    assert not s.any_slip
    assert np.abs(s.q[1:] - q0[1:]).max() < 1e-12


def test_a_brake_engaged_on_a_moving_joint_decelerates_it_without_snapping() -> None:
    """Friction brakes, not a velocity reset: after engagement the joint's speed falls over
    several steps, and it comes to rest within ~1.5e-3 rad of where it was (1 rad/s)."""
    arm = uarm3()
    for cfg in (PlantConfig.uarm(), PlantConfig.ideal()):
        plant = Plant(arm, "3APP", cfg)
        plant.reset([0.0, 0.5, -0.4], [0.0, 1.0, 0.0])
        s = plant.step([0.0], [False, False])
        speeds = []
        for _ in range(40):
            s = plant.step([0.0], [True, False])
            speeds.append(abs(s.qd[1]))
        assert speeds[0] > 0.05                     # not snapped to zero
        assert all(b <= a for a, b in zip(speeds, speeds[1:], strict=False))
        assert speeds[-1] < 1e-12                   # but stopped
        assert 1e-4 < s.slip[0] < 2e-3


def test_releasing_a_brake_frees_the_joint() -> None:
    arm = uarm3()
    plant = Plant(arm, "3APP", PlantConfig.uarm())
    plant.reset([0.0, 0.5, -0.4], brakes=[True, True])
    s_locked = plant.steps(300, [3.0], [True, True])
    assert abs(s_locked.q[1] - 0.5) < 1e-12
    s_free = plant.steps(300, [3.0], [False, True])
    assert abs(s_free.q[1] - 0.5) > 1e-2          # joint 2 swings back under the coupling
    assert not s_free.brakes[0] and s_free.brakes[1]
    assert s_free.slip[0] == 0.0


# ------------------------------------------------------------------ actuator
def test_torque_above_the_limit_is_applied_at_the_limit_and_reported() -> None:
    cfg = PlantConfig.uarm()
    assert cfg.torque_limit == pytest.approx(15.0)  # 0.25 N m stall x 60:1 gear (assumption)
    plant = Plant(uarm3(), "3APP", cfg)
    plant.reset([0.0, 0.0, 0.0], brakes=[True, True])
    s = plant.step([20.0], [True, True])
    assert s.tau_cmd[0] == 20.0 and s.tau[0] == pytest.approx(15.0) and s.saturated[0]
    assert [(e.kind, e.joint, e.value) for e in s.events] == [(EventKind.SATURATION, 1, 20.0)]
    s = plant.step([-30.0], [True, True])      # still saturated: no new event
    assert s.tau[0] == pytest.approx(-15.0) and s.saturated[0] and s.events == ()
    s = plant.step([5.0], [True, True])
    assert s.tau[0] == 5.0 and not s.saturated[0]
    assert np.all(plant.mj_data.qfrc_actuator == pytest.approx([5.0, 0.0, 0.0]))


def test_motor_friction_decelerates_joint_1_as_the_closed_form_says() -> None:
    """Joints 2, 3 locked, no torque: M11 v' = -c v - F_c (constant M11: the locked arm is one
    rigid body) gives v(t) = (v0 + F_c/c) exp(-c t / M11) - F_c/c until it stops."""
    arm = uarm3()
    cfg = PlantConfig.uarm()
    plant = Plant(arm, "3APP", cfg)
    q0 = np.array([0.0, 0.5, -0.4])
    plant.reset(q0, [2.0, 0.0, 0.0], brakes=[True, True])
    c, fc, m11 = cfg.motor_viscous, cfg.motor_coulomb, arm.inertia(q0)[0, 0]
    s = plant.steps(500, [0.0], [True, True])
    expected = (2.0 + fc / c) * math.exp(-c * 0.5 / m11) - fc / c
    assert s.qd[0] == pytest.approx(expected, rel=1e-6)
    t_stop = m11 / c * math.log((2.0 + fc / c) / (fc / c))
    s = plant.steps(round(t_stop / plant.dt), [0.0], [True, True])   # now well past t_stop
    assert abs(s.qd[0]) < 1e-9                     # dry friction holds it at rest


def test_power_of_joint_1_is_cut_outside_120_degrees() -> None:
    """Section 4.8.1: the hardware turns the motor off outside [-120, 120] deg; there is no
    limiter on joint 1, so it coasts (and dry friction stops it)."""
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    plant.reset([110 * DEG, 0.0, 0.0], brakes=[True, True])
    cut_at = None
    for _ in range(2000):
        s = plant.step([2.0], [True, True])
        if s.power_cut[0] and cut_at is None:
            cut_at = s
        if cut_at is not None:
            assert s.tau[0] == 0.0 and s.tau_cmd[0] == 2.0
    assert cut_at is not None
    events = [e for e in plant.events if e.kind is EventKind.POWER_CUT]
    assert len(events) == 1 and events[0].joint == 1
    assert 120 * DEG < events[0].value < 120.5 * DEG
    assert s.q[0] > 120 * DEG and s.power_cut[0]


def test_power_comes_back_when_joint_1_returns_inside() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    s = plant.reset([125 * DEG, 0.0, 0.0], [-1.0, 0.0, 0.0], brakes=[True, True])
    assert s.power_cut[0] and [e.kind for e in s.events] == [EventKind.POWER_CUT]
    s = plant.step([1.0], [True, True])
    assert s.power_cut[0] and s.tau[0] == 0.0 and s.events == ()
    s = plant.steps(200, [1.0], [True, True])
    assert not s.power_cut[0] and s.tau[0] == 1.0
    assert [e.kind for e in s.events] == [EventKind.POWER_RESTORED]
    assert s.events[0].value <= 120 * DEG


def test_ideal_plant_has_no_power_cut_and_no_limit() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.ideal())
    plant.reset([125 * DEG, 130 * DEG, 0.0])
    s = plant.steps(10, [100.0], [False, False])
    assert s.tau[0] == 100.0 and not s.power_cut[0] and not s.saturated[0]
    assert not s.at_limit.any() and s.events == ()


# ------------------------------------------------------------------ limiters
@pytest.mark.parametrize("joint", [2, 3])
def test_limiter_stops_a_passive_joint_near_120_degrees(joint: int) -> None:
    """Mechanical limiters of joints 2 and 3 at +-120 deg (section 4.8.1): a released joint
    thrown at 3 rad/s against the stop goes less than 0.5 deg past it and comes back."""
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    qd0 = np.zeros(3)
    qd0[joint - 1] = 3.0
    q0 = np.zeros(3)
    q0[joint - 1] = 100 * DEG
    brakes = [joint != 2, joint != 3]
    plant.reset(q0, qd0, brakes=brakes)
    peak = 0.0
    for _ in range(600):
        s = plant.step([0.0], brakes)
        peak = max(peak, s.q[joint - 1])
    assert 120 * DEG < peak < 120.5 * DEG
    limit_events = [e for e in plant.events if e.kind is EventKind.LIMIT]
    assert limit_events and limit_events[0].joint == joint
    assert limit_events[0].value >= 120 * DEG
    assert s.q[joint - 1] <= 120 * DEG + 1e-3


def test_limits_of_another_arm_come_from_its_description() -> None:
    arm = Arm.uniform(2).replace(limits=((-1.0, 1.0), (-0.5, 0.5)))
    plant = Plant(arm, "2AP", PlantConfig.uarm())
    plant.reset([0.0, 0.4], [0.0, 2.0])
    peak = max(plant.step([0.0], [False]).q[1] for _ in range(300))
    assert any(e.kind is EventKind.LIMIT and e.joint == 2 for e in plant.events)
    assert 0.5 < peak < 0.5 + 0.01


# ------------------------------------------------------------------ interface
def test_steps_equals_repeated_step() -> None:
    a = Plant(uarm3(9.81), "3APP", PlantConfig.uarm())
    b = Plant(uarm3(9.81), "3APP", PlantConfig.uarm())
    for p in (a, b):
        p.reset([0.1, 0.2, 0.3], [0.5, -0.5, 0.2])
    for _ in range(50):
        sa = a.step([1.0], [False, True])
    sb = b.steps(50, [1.0], [False, True])
    np.testing.assert_array_equal(sa.q, sb.q)
    np.testing.assert_array_equal(sa.qd, sb.qd)
    assert sa.t == sb.t == pytest.approx(0.05)


def test_reset_starts_again_and_clears_the_log() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    plant.step([100.0], [False, False])
    assert plant.events
    s = plant.reset([0.1, 0.2, 0.3], 0.5)
    assert s.t == 0.0 and plant.events == [] and s.events == ()
    np.testing.assert_array_equal(s.q, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(s.qd, [0.5, 0.5, 0.5])
    assert not s.brakes.any()


def test_state_is_a_snapshot() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    s0 = plant.step([1.0], [False, False])
    q = s0.q.copy()
    plant.steps(10, [1.0], [False, False])
    np.testing.assert_array_equal(s0.q, q)
    with pytest.raises(ValueError, match="read-only"):
        s0.brakes[0] = True


def test_counts_are_the_quantised_true_angles() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    plant.reset([0.5, -1.0, 2.0])
    c = plant.counts()
    assert c.dtype == np.int64
    np.testing.assert_array_equal(c, np.rint(np.array([0.5, -1.0, 2.0]) * 4096 / (2 * np.pi)))
    assert np.abs(counts_to_rad(c) - plant.state.q).max() <= math.pi / 4096


def test_encoder_noise_is_reproducible_with_a_seed() -> None:
    cfg = PlantConfig.uarm().replace(encoder_noise_counts=2.0, encoder_seed=7)
    runs = []
    for _ in range(2):
        plant = Plant(uarm3(), "3APP", cfg)
        plant.reset([0.5, -1.0, 2.0])
        runs.append(np.array([plant.counts() for _ in range(2000)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    other = Plant(uarm3(), "3APP", cfg, rng=np.random.default_rng(8))
    other.reset([0.5, -1.0, 2.0])
    assert not np.array_equal(np.array([other.counts() for _ in range(2000)]), runs[0])
    # the spread is the noise (2 counts) and the rounding (1/12 count^2) together
    exact = np.array([0.5, -1.0, 2.0]) * 4096 / (2 * np.pi)
    std = (runs[0] - exact).std(axis=0)
    np.testing.assert_allclose(std, math.sqrt(4 + 1 / 12), rtol=0.1)


def test_make_plant_takes_names() -> None:
    plant = make_plant(uarm3(), [1], "ideal")
    assert plant.roles.active == (0,) and plant.config.name == "ideal"
    assert "ideal" in repr(plant)


# ------------------------------------------------------------------ errors
def test_wrong_command_shapes_and_values_are_refused() -> None:
    plant = Plant(uarm3(), "3APP", PlantConfig.uarm())
    with pytest.raises(PlantError, match=r"torque: expected 1 value\(s\), one per active joint \[1\]"):
        plant.step([1.0, 2.0], [False, False])
    with pytest.raises(PlantError, match="torque: .* is not finite or beyond 1e[+]10 N m"):
        plant.step([math.nan], [False, False])
    with pytest.raises(PlantError, match="is not finite or beyond"):
        plant.step([1e11], [False, False])
    with pytest.raises(PlantError, match=r"brakes: expected 2 flag\(s\), one per passive joint \[2, 3\]"):
        plant.step([1.0], [True])
    with pytest.raises(PlantError, match="each flag must be True/False"):
        plant.step([1.0], [0.5, 1])
    with pytest.raises(PlantError, match="count 0; must be an integer >= 1"):
        plant.steps(0, [1.0], [False, False])
    with pytest.raises(PlantError, match="q0 and qd0 must hold 3 values"):
        plant.reset([0.0, 0.0])
    with pytest.raises(PlantError, match="must be finite"):
        plant.reset([0.0, math.inf, 0.0])


def test_roles_must_fit_the_arm() -> None:
    from uarm_ros.model import JointRoles

    with pytest.raises(PlantError, match="roles are for 2 joints, the arm 'uarm3' has 3"):
        Plant(uarm3(), JointRoles.parse("2AP"))


def test_the_plant_refuses_an_estimated_arm() -> None:
    """(B.1): the manipulator is always simulated with the nominal parameters."""
    with pytest.raises(PlantError, match=r"is a controller's estimate \(Arm.scaled\)"):
        Plant(uarm3().scaled((1.2, 1.0, 0.9, 1.1)), "3APP")


def test_a_diverging_simulation_is_an_error_not_a_silent_reset() -> None:
    """MuJoCo resets its data when accelerations blow up; the plant must say so."""
    plant = Plant(uarm3(), "3APP", PlantConfig.ideal())
    with pytest.raises(PlantError, match="diverged"):
        plant.steps(10, [1e9], [False, False])


def test_other_configurations_map_torque_and_brakes_to_their_joints() -> None:
    """Appendix B's 3PAP: joint 2 has the motor, joints 1 and 3 the brakes."""
    plant = Plant(uarm3(), "3PAP", PlantConfig.uarm())
    plant.reset(np.zeros(3), brakes=[True, False])
    s = plant.step([20.0], [True, False])
    np.testing.assert_allclose(plant.mj_data.qfrc_actuator, [0.0, 15.0, 0.0])
    assert s.events[0].joint == 2 and s.events[0].kind is EventKind.SATURATION
    assert plant.mj_model.dof_frictionloss[0] == pytest.approx(FB22_RATED_TORQUE)
    np.testing.assert_array_equal(plant.mj_model.jnt_limited, [1, 0, 1])
    # a fully actuated arm has no brakes at all
    full = Plant(uarm3(), "3AAA", PlantConfig.ideal())
    assert full.step([0.0, 0.0, 1.0], []).brakes.shape == (0,)
