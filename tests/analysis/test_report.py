"""The design report behind ``make demo`` (issue 2): every placement, consistent with the API."""

from __future__ import annotations

import pytest

from uarm_ros.analysis import coupling
from uarm_ros.analysis.report import best_lock, design_report
from uarm_ros.model import Arm


def test_report_covers_every_placement_and_agrees_with_coupling_stats(tmp_path):
    arm = Arm.from_yaml("config/arms/uarm3.yaml")
    report = design_report(arm, n_a=1, grid=30, out_dir=tmp_path)
    # 3 actuator placements x 2 unlocked choices x 2 kinds
    assert len(report.coupling) == 12 and len(report.dexterity) == 6
    row = next(r for r in report.coupling if r.active == (1,) and r.unlocked == (2,)
               and r.kind == "torque")
    stats = coupling.coupling_stats(arm, (0,), (1,), kind="torque", grid=30)
    assert row.global_index == pytest.approx(stats.global_index, rel=1e-12)
    assert row.locked == (3,)
    best = report.best_placement("torque")
    assert all(best.global_index >= r.global_index for r in report.coupling if r.kind == "torque")
    assert best_lock(report, 2, "manipulability") == pytest.approx(0.0, abs=0.5)   # Example 2.3
    assert all(p.exists() and p.stat().st_size > 10_000 for p in report.plots)
    text = report.render()
    assert "largest global torque coupling" in text and str(tmp_path) in text


def test_report_refuses_a_fully_actuated_arm():
    with pytest.raises(ValueError, match="1..2 actuators"):
        design_report(Arm.uniform(3), n_a=3)
