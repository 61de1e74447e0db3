"""Arm.locked / lock_joint: the equivalent shorter arm of a locked joint (Table 4.18, issue 11.6)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.plant.test_mjcf import arms, mj_terms
from uarm_ros.analysis.coupling import rho_alpha
from uarm_ros.model import Arm, ArmConfigError
from uarm_ros.model.locked import lock_joint

UARM3 = Arm.from_yaml("config/arms/uarm3.yaml")     # Table 4.17
UARM2 = Arm.from_yaml("config/arms/uarm2.yaml")     # Table 4.18 as printed


def test_table_4_18_mass_length_and_com_are_the_merged_links_but_its_inertia_is_not():
    """Joint 3 locked at its extended position. Table 4.18 prints m2 = 0.932 kg, l2 = 0.464 m,
    lc2 = 0.237 m (the merged values; the merged com is 0.23647 m, which the table rounds up by
    0.53 mm) and I2 = 0.0322 kg m^2, which is
    I2 + I3 of Table 4.17 (0.0167 + 0.0155) without the parallel-axis terms. Recomputed here by
    hand: c = (m2 lc2 + m3 (l2 + lc3)) / (m2 + m3), I = I2 + m2 (lc2 - c)^2 + I3 + m3 (l2 + lc3 - c)^2."""
    m2, i2, l2, lc2 = 0.564, 0.0167, 0.208, 0.150
    m3, i3, l3, lc3 = 0.368, 0.0155, 0.256, 0.161
    c = (m2 * lc2 + m3 * (l2 + lc3)) / (m2 + m3)
    inertia = i2 + m2 * (lc2 - c) ** 2 + i3 + m3 * (l2 + lc3 - c) ** 2
    merged = UARM3.locked(2, 0.0).links[1]
    assert merged.mass == pytest.approx(m2 + m3, abs=1e-15)
    assert merged.length == pytest.approx(l2 + l3, abs=1e-15)
    assert merged.com == pytest.approx(c, abs=1e-15) and merged.com_lateral == 0.0
    assert merged.inertia == pytest.approx(inertia, abs=1e-15)
    text = UARM2.links[1]
    assert (text.mass, text.length) == (0.932, 0.464)
    assert merged.com == pytest.approx(text.com, abs=6e-4)          # 0.23647 vs 0.237
    assert merged.inertia == pytest.approx(0.0429, abs=5e-5)        # 0.042881
    assert text.inertia == pytest.approx(i2 + i3, abs=1e-12)        # 0.0322: no parallel axis
    assert UARM3.locked(2, 0.0).links[0] == UARM3.links[0]


def test_rho_alpha_at_zero_of_the_locked_arm_and_of_the_texts_file():
    """(3.27) at q = 0, joint 1 active, joint 2 passive: 1.6078 for the 3-link arm with joint 3
    locked, 1.6845 for uarm2.yaml (issue 11 item 6 quotes both); the locked arm's value is also
    the full 3-link arm's with joint 3 locked (unlocked = {2} only)."""
    locked = UARM3.locked(2, 0.0)
    assert rho_alpha(locked, np.zeros(2), (0,), (1,)) == pytest.approx(1.6078, abs=5e-5)
    assert rho_alpha(UARM2, np.zeros(2), (0,), (1,)) == pytest.approx(1.6845, abs=5e-5)
    assert rho_alpha(locked, np.zeros(2), (0,), (1,)) == pytest.approx(
        rho_alpha(UARM3, np.zeros(3), (0,), (1,)), abs=1e-12)


def test_shipped_corrected_file_is_the_locked_arm():
    shipped = Arm.from_yaml("config/arms/uarm2_locked.yaml")
    locked = UARM3.locked(2, 0.0)
    for a, b in zip(shipped.links, locked.links, strict=True):
        for f in ("mass", "inertia", "length", "com", "com_lateral"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), abs=1e-12), f
    np.testing.assert_allclose(shipped.joint_limits(), locked.joint_limits(), atol=1e-12)
    assert shipped.gravity == locked.gravity == 0.0


@settings(max_examples=80, deadline=None)
@given(arm=arms().filter(lambda a: a.n >= 3), which=st.floats(0.0, 1.0, exclude_max=True),
       angle=st.floats(-math.pi, math.pi), seed=st.integers(0, 2**32 - 1))
def test_locked_arm_dynamics_are_the_full_arms_restricted(arm, which, angle, seed):
    """For random arms, joints, lock angles and states: M and b (= C qd + G) of the locked arm
    equal the full arm's rows and columns of the other joints with q_j = angle, qd_j = 0, to
    1e-12 (relative to the largest entry); the tips agree (the base shift for joint 1)."""
    j = int(which * arm.n)
    try:
        lock = lock_joint(arm, j, angle)
    except ArmConfigError as exc:       # only a lock folding two equal links to a point
        assert "folds the two links" in str(exc)
        return
    rng = np.random.default_rng(seed)
    keep = list(lock.keep)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, arm.n)
        q[j] = angle
        qd = rng.uniform(-4.0, 4.0, arm.n)
        qd[j] = 0.0
        ql = lock.reduce(q)
        M, b = arm.inertia(q), arm.bias(q, qd)
        scale = max(1.0, np.abs(M).max(), np.abs(b).max())
        np.testing.assert_allclose(lock.arm.inertia(ql), M[np.ix_(keep, keep)], rtol=0,
                                   atol=1e-12 * scale)
        np.testing.assert_allclose(lock.arm.bias(ql, qd[keep]), b[keep], rtol=0,
                                   atol=1e-12 * scale)
        np.testing.assert_allclose(lock.arm.tip(ql) + lock.base, arm.tip(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(lock.expand(ql), q, rtol=0, atol=1e-12)


def test_a_lock_at_an_angle_bends_the_merged_link_and_shifts_the_coordinates():
    """Joint 2 of the UARM locked at 40 deg: the merged link's axis turns by beta = arg(l1 +
    l2 e^{i 40 deg}), its centre of mass leaves the axis, and the neighbours' angles and limits
    shift by beta and 40 deg - beta."""
    theta = math.radians(40.0)
    lock = lock_joint(UARM3, 1, theta)
    l1, l2 = UARM3.links[0].length, UARM3.links[1].length
    beta = math.atan2(l2 * math.sin(theta), l1 + l2 * math.cos(theta))
    np.testing.assert_allclose(lock.offset, [beta, theta - beta], atol=1e-15)
    assert lock.arm.links[0].length == pytest.approx(math.hypot(l1 + l2 * math.cos(theta),
                                                                l2 * math.sin(theta)), abs=1e-15)
    assert lock.arm.links[0].com_lateral != 0.0
    np.testing.assert_allclose(lock.arm.joint_limits(),
                               np.deg2rad([[-120, 120], [-120, 120]]) + lock.offset[:, None])
    assert lock.keep == (0, 2) and "joint 2 locked at 40 deg" in lock.arm.name


def test_locking_joint_1_fixes_link_1_to_the_ground():
    lock = lock_joint(UARM3, 0, math.radians(30.0))
    assert lock.arm.links == UARM3.links[1:]
    np.testing.assert_allclose(lock.base, 0.262 * np.array([math.cos(math.pi / 6), 0.5]))
    np.testing.assert_allclose(lock.offset, [math.pi / 6, 0.0])


def test_a_bent_link_holds_in_the_mujoco_plant_urdf_and_arm_file(tmp_path):
    """com_lateral reaches every consumer of the description: the MuJoCo plant's M and b equal
    Pinocchio's (1e-9, as tests/plant), Pinocchio's URDF parser reads the same M, and the arm
    file round-trips."""
    import yaml

    arm = lock_joint(UARM3.replace(gravity=9.81), 2, math.radians(-70.0)).arm
    assert arm.links[1].com_lateral != 0.0
    rng = np.random.default_rng(4)
    model = pin.buildModelFromXML(arm.to_urdf())
    data = model.createData()
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        M, b = mj_terms(arm, q, qd)
        np.testing.assert_allclose(M, arm.inertia(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(b, arm.bias(q, qd), rtol=0, atol=1e-9)
        np.testing.assert_allclose(pin.crba(model, data, q), arm.inertia(q), atol=1e-12)
    path = tmp_path / "bent.yaml"
    path.write_text(yaml.safe_dump(arm.to_dict()))
    assert Arm.from_yaml(path).links == arm.links
    assert "com_lateral" not in UARM3.to_dict()["links"][0]


@pytest.mark.parametrize("arm, joint, angle, match", [
    (UARM2, 1, 0.0, r"locking joint 2 of a 2-link arm leaves one link"),
    (UARM3, 3, 0.0, r"joint index 3: the arm has joints 0..2 \(joints 1..3"),
    (UARM3, 2, math.radians(130.0), r"joint 3 cannot be locked at 130 deg: outside its limits "
                                    r"\[-120, 120\] deg"),
    (Arm.uniform(3), 1, math.pi, r"folds the two links onto each other"),
    (UARM3, 1, math.nan, r"a finite angle"),
])
def test_bad_locks_are_refused_with_the_reason(arm, joint, angle, match):
    with pytest.raises(ArmConfigError, match=match):
        arm.locked(joint, angle)
