"""Two engines, one arm: the MuJoCo plant's M and b against the Pinocchio model's.

The plant's MJCF is generated from the Arm's description alone, so M(q) from
``mj_fullM`` and b(q, qd) from ``qfrc_bias`` must equal ``Arm.inertia`` and ``Arm.bias``
((3.1)-(3.2)) to round-off: the issue asks for 1e-9.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.model import Arm, Friction, JointRoles, Link
from uarm_ros.plant import MIN_INERTIA, PlantConfig, arm_to_mjcf, build_model

TOL = 1e-9
ARMS = ("config/arms/uarm3.yaml", "config/arms/uarm2.yaml", "config/arms/table3_1.yaml")


def mj_terms(arm: Arm, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M and b of the arm as MuJoCo computes them (ideal plant: no friction rows)."""
    roles = JointRoles(arm.n, (0,))
    model = build_model(arm, roles, PlantConfig.ideal())
    data = mujoco.MjData(model)
    data.qpos[:] = q
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    M = np.zeros((arm.n, arm.n))
    mujoco.mj_fullM(model, data, M)
    return M, data.qfrc_bias.copy()


@st.composite
def arms(draw: st.DrawFn) -> Arm:
    n = draw(st.integers(2, 6))
    links = []
    for _ in range(n):
        length = draw(st.floats(0.05, 1.5))
        links.append(Link(mass=draw(st.floats(0.05, 5.0)), inertia=draw(st.floats(1e-4, 0.5)),
                          length=length, com=draw(st.floats(0.0, 1.0)) * length))
    return Arm(links=tuple(links), gravity=draw(st.sampled_from([0.0, 9.81, 1.62])))


@settings(max_examples=60, deadline=None)
@given(arm=arms(), seed=st.integers(0, 2**32 - 1))
def test_mass_matrix_and_bias_match_pinocchio_for_random_arms(arm: Arm, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, arm.n)
    qd = rng.uniform(-5.0, 5.0, arm.n)
    M, b = mj_terms(arm, q, qd)
    scale = max(1.0, np.abs(arm.inertia(q)).max())
    np.testing.assert_allclose(M, arm.inertia(q), rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(b, arm.bias(q, qd), rtol=0, atol=TOL * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("path", ARMS)
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_mass_matrix_and_bias_match_pinocchio_for_the_dissertation_arms(
        path: str, gravity: float) -> None:
    arm = Arm.from_yaml(path).replace(gravity=gravity)
    rng = np.random.default_rng(17)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, arm.n)
        qd = rng.uniform(-3.0, 3.0, arm.n)
        M, b = mj_terms(arm, q, qd)
        np.testing.assert_allclose(M, arm.inertia(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(b, arm.bias(q, qd), rtol=0, atol=TOL)
        # and the parts: gravity alone at rest
        _, g = mj_terms(arm, q, np.zeros(arm.n))
        np.testing.assert_allclose(g, arm.gravity_torque(q), rtol=0, atol=TOL)


def test_gravity_pulls_along_minus_y() -> None:
    """A stretched arm (q = 0, along +x) under gravity needs a positive (CCW) torque at
    joint 1: sum of m_i g x_ci (the convention of the model, arm.py)."""
    arm = Arm.from_yaml("config/arms/uarm2.yaml").replace(gravity=9.81)
    _, g = mj_terms(arm, np.zeros(2), np.zeros(2))
    l1 = arm.links[0].length
    expected = 9.81 * (arm.links[0].mass * arm.links[0].com
                       + arm.links[1].mass * (l1 + arm.links[1].com))
    assert g[0] == pytest.approx(expected, rel=1e-12)


def test_point_mass_link_gets_a_negligible_inertia() -> None:
    arm = Arm(links=(Link(1.0, 0.0, 0.5, 0.5), Link(1.0, 0.0, 0.5, 0.5)))
    q, qd = np.array([0.3, -0.7]), np.array([1.0, 2.0])
    M, b = mj_terms(arm, q, qd)
    np.testing.assert_allclose(M, arm.inertia(q), rtol=0, atol=3 * MIN_INERTIA)
    np.testing.assert_allclose(b, arm.bias(q, qd), rtol=0, atol=TOL)


def test_friction_limits_and_motors_go_where_the_config_says() -> None:
    arm = Arm.from_yaml("config/arms/uarm3.yaml").replace(
        friction=Friction(viscous=(0.1, 0.2, 0.3), coulomb=(0.01, 0.02, 0.03)))
    cfg = PlantConfig.uarm()
    model = build_model(arm, JointRoles.parse("3APP"), cfg)
    # viscous: arm's + the motor's on the active joint; Coulomb: + motor / + bearing
    np.testing.assert_allclose(model.dof_damping, [0.1 + cfg.motor_viscous, 0.2, 0.3])
    np.testing.assert_allclose(model.dof_frictionloss, [0.01 + cfg.motor_coulomb,
                                                        0.02 + cfg.bearing_friction,
                                                        0.03 + cfg.bearing_friction])
    # joint 1: power cut (no range); joints 2, 3: limiters at +-120 deg (section 4.8.1)
    np.testing.assert_array_equal(model.jnt_limited, [0, 1, 1])
    np.testing.assert_allclose(model.jnt_range[1:], np.deg2rad([[-120, 120], [-120, 120]]))
    assert model.nu == 1 and model.actuator_gear[0, 0] == 60.0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.timestep == cfg.dt
    assert model.opt.noslip_iterations == cfg.noslip_iterations


def test_roles_of_another_size_are_refused() -> None:
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    with pytest.raises(ValueError, match="roles are for 2 joints, the arm has 3"):
        arm_to_mjcf(arm, JointRoles.parse("2AP"), PlantConfig.uarm())
