"""The control objects: VSC (4.38)-(4.41), PID (4.9), torque limiter."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.control.ideal_plant import free_accelerations, free_joints
from uarm_ros.control import (
    ControlError,
    JointController,
    PIDController,
    Reference,
    TorqueLimiter,
    TorqueLimitError,
    VariableStructureController,
    sat,
)
from uarm_ros.model import Arm, JointRoles

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")


def ref(q, qd=0.0, qdd=0.0, n=1):
    return Reference(np.full(n, q, dtype=float), np.full(n, qd, dtype=float),
                     np.full(n, qdd, dtype=float))


def test_sat_switches_outside_the_boundary_layer():
    """(4.41) as corrected: sat(s/eps) = sign(s) for |s| > eps, s/eps inside."""
    x = np.array([-3.0, -1.0, -0.25, 0.0, 0.5, 1.0, 7.0])
    np.testing.assert_array_equal(sat(x), [-1.0, -1.0, -0.25, 0.0, 0.5, 1.0, 1.0])


def test_vsc_law_by_hand():
    """u = qdd_d + Gamma (qd_d - qd) + P sat(s/eps), s = Gamma (q_d - q) + (qd_d - qd)."""
    law = VariableStructureController(gamma=[10, 2], p=[20, 10], eps=[0.2, 0.5], n=2)
    r = Reference(np.array([1.0, 0.0]), np.array([0.5, 0.1]), np.array([2.0, -1.0]))
    q, qd = np.array([0.99, 0.2]), np.array([0.3, 0.0])
    u = law.update(0.0, q, qd, r)
    s = np.array([10 * 0.01 + 0.2, 2 * -0.2 + 0.1])          # [0.3, -0.3]
    np.testing.assert_allclose(law.surface, s, atol=1e-15)
    expected = np.array([2.0 + 10 * 0.2 + 20 * 1.0, -1.0 + 2 * 0.1 + 10 * (-0.3 / 0.5)])
    np.testing.assert_allclose(u, expected, atol=1e-13)
    law.reset()
    assert law.surface is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=9, max_size=9),
       st.sampled_from([(0,), (1,), (2,)]))
def test_vsc_sliding_condition_outside_the_boundary_layer(x, controlled):
    """(4.40): with the exact model (feedback linearisation on the ideal plant),
    s sdot = -P |s| < 0 wherever |s| > eps, and -P s^2 / eps inside the layer."""
    motion = JointRoles.parse("3APP").motion(controlled=controlled)
    q = np.array(x[:3]) / 2.0 * np.deg2rad(120)        # inside the UARM's +-120 deg
    qd = np.array(x[3:6]) * 2.0
    qd[list(motion.locked)] = 0.0
    r = ref(x[6] + 0.5, 3 * x[7], 5 * x[8])
    law = VariableStructureController(10.0, 20.0, 0.2)
    ctl = JointController(UARM3, motion, law)
    out = ctl.compute(0.0, q, qd, r)
    qdd = free_accelerations(UARM3, q, qd, out.tau, free_joints(motion))
    c = list(motion.controlled)
    s = out.s
    sdot = law.gamma * (r.qd - qd[c]) + (r.qdd - qdd[c])
    np.testing.assert_allclose(sdot, -20.0 * sat(s / 0.2), atol=1e-8 * (1 + np.abs(out.u).max()))
    outside = np.abs(s) > 0.2
    assert np.all(s[outside] * sdot[outside] < 0)


def test_pid_integrates_the_error_and_resets():
    """(4.9) with the rectangle rule over the update times."""
    law = PIDController(kp=100.0, kd=20.0, ki=50.0)
    r = ref(1.0)
    u0 = law.update(0.0, np.zeros(1), np.zeros(1), r)
    assert u0[0] == pytest.approx(100.0)                      # no time elapsed yet
    u1 = law.update(0.01, np.array([0.5]), np.array([2.0]), r)
    assert law.integral[0] == pytest.approx(0.5 * 0.01)
    assert u1[0] == pytest.approx(20 * -2.0 + 100 * 0.5 + 50 * 0.005)
    law.reset()
    assert law.integral[0] == 0.0
    assert law.update(5.0, np.zeros(1), np.zeros(1), r)[0] == pytest.approx(100.0)


def test_pid_refuses_time_going_back():
    law = PIDController(1.0, 1.0, 1.0)
    law.update(1.0, np.zeros(1), np.zeros(1), ref(0.0))
    with pytest.raises(ControlError, match=r"time went back from 1.0 s to 0.5 s; reset\(\)"):
        law.update(0.5, np.zeros(1), np.zeros(1), ref(0.0))


@pytest.mark.parametrize("kwargs, match", [
    ({"gamma": 0, "p": 1, "eps": 1}, r"gamma: \[0.0\]; every value must be > 0"),
    ({"gamma": 1, "p": -1, "eps": 1}, r"p: \[-1.0\]; every value must be > 0"),
    ({"gamma": 1, "p": 1, "eps": float("nan")}, "eps: .* must be > 0"),
    ({"gamma": [1, 2, 3], "p": 1, "eps": 1, "n": 2}, r"gamma: expected one value or 2 .*got 3"),
    ({"gamma": 1, "p": 1, "eps": 1, "n": 0}, "n: 0; a law controls at least one coordinate"),
])
def test_bad_vsc_gains(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VariableStructureController(**kwargs)


def test_bad_pid_gains():
    with pytest.raises(ValueError, match=r"kd: \[-1.0\]; every value must be >= 0"):
        PIDController(1.0, -1.0)
    with pytest.raises(ValueError, match="n: 0"):
        PIDController(1.0, 1.0, n=0)


def test_limiter_clips_and_reports():
    lim = TorqueLimiter([1.0, 2.0])
    tau, mask = lim.apply(np.array([0.5, -1.0]))
    assert mask is None and lim.count == 0
    tau, mask = lim.apply(np.array([1.5, -3.0]))
    np.testing.assert_array_equal(tau, [1.0, -2.0])
    np.testing.assert_array_equal(mask, [True, True])
    assert lim.count == 1
    lim.reset()
    assert lim.count == 0


def test_limiter_in_raise_mode_names_the_joint():
    lim = TorqueLimiter(1.0, mode="raise")
    with pytest.raises(TorqueLimitError, match=r"joint 3: -1.5 N m \(limit 1\)"):
        lim.apply(np.array([0.2, -1.5]), joints=[1, 3])


@pytest.mark.parametrize("limits, mode, match", [
    ([1.0, -1.0], "clip", r"limits: \[1.0, -1.0\] N m; every limit must be > 0"),
    ([], "clip", "limits: expected one torque"),
    (1.0, "soft", "mode: 'soft'; allowed: 'clip' or 'raise'"),
])
def test_bad_limiter(limits, mode, match):
    with pytest.raises(ValueError, match=match):
        TorqueLimiter(limits, mode=mode)


def test_limiter_must_fit_the_active_joints():
    with pytest.raises(ValueError, match="limits: 2 given for 1 active joints"):
        TorqueLimiter([1.0, 2.0]).check(1)
