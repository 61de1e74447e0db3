"""The controller's brake limit (uarm_ros/control/brake_limit.py): the holds against the
constrained dynamics solved independently (the KKT system of (3.1) with the locked joints'
accelerations zero), the limit's law (every hold within the bound or no worse than zero
torque, the largest scale that keeps it), and what it does in the simulation loop: nothing
on Table 4.11's gains, no slip where stiff gains slipped a brake."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.control import load_gains
from uarm_ros.control.brake_limit import HOLD_SHARE, BrakeLimit
from uarm_ros.control.gains import gains_from_dict
from uarm_ros.control.guard import BRAKE_SHARE
from uarm_ros.model import Arm, JointRoles
from uarm_ros.model.arm import Link
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.run import brake_limit_for, plant_brake_torque

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")
ROLES = JointRoles.parse("3APP")
D = np.deg2rad


def kkt_holds(M: np.ndarray, b: np.ndarray, tau: np.ndarray, locked: list[int]) -> np.ndarray:
    """The brakes' torques lambda of M qdd + b = tau + E lambda, E^T qdd = 0 (E selects the
    locked joints), solved as one linear system (an independent derivation)."""
    n, k = M.shape[0], len(locked)
    E = np.zeros((n, k))
    E[locked, range(k)] = 1.0
    A = np.block([[M, -E], [E.T, np.zeros((k, k))]])
    sol = np.linalg.solve(A, np.concatenate([tau - b, np.zeros(k)]))
    return sol[n:]


def arm_of(masses: list[float], lengths: list[float]) -> Arm:
    return Arm(links=tuple(Link(mass=m, inertia=m * ln * ln / 12.0, length=ln, com=ln / 2.0)
                           for m, ln in zip(masses, lengths, strict=True)), gravity=9.81)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 5), data=st.data())
def test_holds_are_the_constrained_dynamics_multipliers(n, data):
    """Random arms of 2-5 links with gravity, random states, active and locked sets of every
    size (one, two and three free joints: the closed forms and the general solve): the holds
    equal the KKT multipliers to 1e-9 relative."""
    masses = data.draw(st.lists(st.floats(0.2, 3.0), min_size=n, max_size=n))
    lengths = data.draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n))
    arm = arm_of(masses, lengths)
    q = np.array(data.draw(st.lists(st.floats(-math.pi, math.pi), min_size=n, max_size=n)))
    qd = np.array(data.draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    joints = data.draw(st.permutations(range(n)))
    n_locked = data.draw(st.integers(1, n - 1))
    locked = sorted(joints[:n_locked])
    free = [j for j in range(n) if j not in locked]
    active = sorted(data.draw(st.lists(st.sampled_from(free), min_size=1, unique=True)))
    tau_a = np.array(data.draw(st.lists(st.floats(-20.0, 20.0), min_size=len(active),
                                        max_size=len(active))))
    M, b = arm.inertia(q), arm.bias(q, qd)
    tau = np.zeros(n)
    tau[active] = tau_a
    expected = kkt_holds(M, b, tau, locked)
    got = BrakeLimit(5.65).holds(M, b, tau_a, active, locked)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * (1 + np.abs(expected).max()))


@settings(max_examples=80, deadline=None)
@given(q=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
       qd=st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3),
       tau=st.floats(-40.0, 40.0), locked=st.sampled_from([(1, 2), (1,), (2,)]))
def test_the_limit_keeps_every_hold_within_the_bound_with_the_largest_scale(q, qd, tau, locked):
    """The UARM (joint 1 active) in A and P motions: the scaled torque asks no brake for more
    than the bound (or than zero torque does); a torque within is returned as it is; a
    scaled one is the largest that keeps within (a brake at its bound), and never reversed."""
    lim = BrakeLimit(5.65)
    M, b = UARM3.inertia(np.array(q)), UARM3.bias(np.array(q), np.array(qd))
    tau_a = np.array([tau])
    out, scaled = lim.limit(M, b, tau_a, (0,), locked)
    zero = np.abs(lim.holds(M, b, np.zeros(1), (0,), locked))
    bound = np.maximum(lim.bound, zero)
    before = np.abs(lim.holds(M, b, tau_a, (0,), locked))
    after = np.abs(lim.holds(M, b, out, (0,), locked))
    assert np.all(after <= bound + 1e-9)
    if not scaled:
        assert out is tau_a and np.all(before <= bound)
    else:
        assert np.any(before > bound)
        assert 0.0 <= out[0] / tau <= 1.0
        if out[0] != 0.0:
            assert np.isclose(after, bound, rtol=1e-9, atol=1e-12).any()
        assert lim.count == lim.window_count == 1 and lim.worst == pytest.approx(before.max())


def test_no_locked_joint_no_limit_and_bad_settings_are_refused():
    lim = BrakeLimit(5.65)
    tau = np.array([100.0])
    M, b = UARM3.inertia(np.zeros(3)), np.zeros(3)
    assert lim.limit(M, b, tau, (0,), ()) == (tau, False)
    assert lim.bound == pytest.approx(HOLD_SHARE * 5.65) and HOLD_SHARE > BRAKE_SHARE
    for cap, msg in ((0.0, r"brake capacity: 0.0 N m; must be a finite number > 0"),
                     (math.inf, r"brake capacity: inf N m; must be a finite number > 0")):
        with pytest.raises(ValueError, match=msg):
            BrakeLimit(cap)
    for share in (0.0, 1.5):
        with pytest.raises(ValueError, match=r"brake share: .*; must be in \(0, 1\]"):
            BrakeLimit(5.65, share)
    assert brake_limit_for("ideal") is None and brake_limit_for("uarm", on=False) is None
    got = brake_limit_for("uarm")
    assert got is not None and got.capacity == plant_brake_torque("uarm")


def test_table_4_11s_example_4_3_is_unchanged_by_the_limit():
    """The text's gains never ask the brakes for 95 % of their torque: Example 4.3 on the
    uarm plant with encoders runs to the bit as without the limit, and the limit never acted."""
    gains = load_gains("config/gains/table4_11.yaml")
    runs = [simulate_ptp(UARM3, ROLES, np.zeros(3), D([90.0] * 3), gains, plant="uarm",
                         sensor="encoder", max_time=15.0, brake_limit=on) for on in (False, True)]
    assert runs[0].status == runs[1].status == "succeeded"
    assert runs[0].trace is not None and runs[1].trace is not None
    np.testing.assert_array_equal(runs[0].trace.q, runs[1].trace.q)
    np.testing.assert_array_equal(runs[0].trace.tau, runs[1].trace.tau)
    assert "scaled its torques" not in runs[1].message


def test_stiff_gains_slip_a_brake_unprotected_and_reach_with_the_limit():
    """VSC with P = 200 on the A motion (the CLI test's gains): joint 1's 90 deg A motion asks
    joint 2's brake for up to 60 N m. Unprotected the brake slips 13 deg and the goal settles
    outside; with the limit (the default) joint 2 does not move, joint 1 reaches within the
    lock tolerance in under 1 s, and the verdict says how many cycles were scaled."""
    gains = gains_from_dict({"gains": {"P": {"gamma": 10, "p": 10, "eps": 0.2},
                                       "A": {"gamma": 30, "p": 200, "eps": 0.2}}})
    bare, held = (simulate_ptp(UARM3, ROLES, np.zeros(3), D([90.0, 0.0, 0.0]), gains,
                               plant="uarm", max_time=5.0, brake_limit=on)
                  for on in (False, True))
    assert bare.slipped == (2,) and bare.status != "succeeded"
    assert bare.trace is not None and np.degrees(np.ptp(bare.trace.q[:, 1])) > 5.0
    assert held.status == "succeeded" and held.slipped == () and held.t_end < 1.5
    assert held.trace is not None and np.degrees(np.ptp(held.trace.q[:, 1:], axis=0)).max() < 0.01
    assert "the controller scaled its torques in " in held.message
    assert "(joint 2's was asked up to " in held.message
