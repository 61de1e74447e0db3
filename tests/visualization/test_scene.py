"""The scene of one instant: joints by role and brake, the arm where forward kinematics puts
it, the ghost, the tip's trace."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uarm_ros.model import Arm, JointRoles
from uarm_ros.visualization import JointLook, TipTrace, build_scene, joint_looks, phase_caption

ROOT = Path(__file__).resolve().parents[2]
ARM = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")          # Table 4.17
ROLES = JointRoles.parse("3APP")


def test_joints_are_drawn_by_role_and_brake():
    assert joint_looks(ROLES, [0.0, 1.0, 0.0], 3) == (
        JointLook.ACTIVE, JointLook.PASSIVE_LOCKED, JointLook.PASSIVE_FREE)
    # a brake flag at the active joint means nothing; an unknown brake is said so
    assert joint_looks(ROLES, [1.0, math.nan, 1.0], 3) == (
        JointLook.ACTIVE, JointLook.PASSIVE_UNKNOWN, JointLook.PASSIVE_LOCKED)
    assert joint_looks(ROLES, None, 3)[1:] == (JointLook.PASSIVE_UNKNOWN,) * 2
    assert joint_looks(None, [1, 1, 1], 3) == (JointLook.UNKNOWN,) * 3
    with pytest.raises(ValueError, match="expected 3 flags"):
        joint_looks(ROLES, [1, 1], 3)
    with pytest.raises(ValueError, match="roles are for 3 joints, the arm has 2"):
        joint_looks(ROLES, [1, 1], 2)


def test_the_arm_is_where_its_angles_put_it():
    q = np.radians([30.0, -45.0, 60.0])
    scene = build_scene(ARM, q, roles=ROLES, brakes=[0, 1, 1], ghost_q=np.zeros(3))
    # closed form of the planar chain: joint k+1 at sum_{i<=k} l_i (cos phi_i, sin phi_i)
    phi = np.cumsum(q)
    l = ARM.lengths
    expected = np.vstack([[0.0, 0.0], np.cumsum(l[:, None] * np.c_[np.cos(phi), np.sin(phi)],
                                                axis=0)])
    np.testing.assert_allclose(scene.points, expected, atol=1e-12)
    np.testing.assert_allclose(scene.tip, ARM.tip(q), atol=1e-12)
    assert scene.heading == pytest.approx(math.radians(45.0))
    np.testing.assert_allclose(scene.ghost[-1], [l.sum(), 0.0], atol=1e-12)   # stretched
    assert build_scene(ARM, q, ghost_q=[np.nan] * 3).ghost is None


def test_the_caption_reads_as_the_controller_describes_a_motion():
    motion = ROLES.motion(controlled=(2,))           # P motion of joint 3, joint 2 locked
    assert phase_caption(motion.strategy.value, motion.controlled_joints,
                         motion.locked_joints) == motion.describe() == \
        "P motion: controlled [3], locked [2]"


def test_the_tip_trace_keeps_its_span_and_restarts_with_the_clock():
    trace = TipTrace(span=1.0)
    for k in range(31):
        trace.add(0.1 * k, (k, 0.0))
    pts = trace.points()
    assert pts[0, 0] == 20 and pts[-1, 0] == 30 and len(trace) == 11   # t in [2, 3]
    trace.add(0.5, (99, 0))                           # the clock went back: a new run
    assert trace.points().tolist() == [[99.0, 0.0]]
    none = TipTrace(span=0.0)
    none.add(1.0, (1, 1))
    assert len(none) == 0
    with pytest.raises(ValueError, match="span"):
        TipTrace(span=-1)
