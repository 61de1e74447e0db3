"""``python -m uarm_ros.analysis``: JSON users can rely on, one-line errors, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from uarm_ros.analysis import coupling
from uarm_ros.analysis.cli import main
from uarm_ros.model import Arm

TABLE31 = "config/arms/table3_1.yaml"


def run_json(capsys, *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_coupling_json_has_the_documented_fields_and_matches_the_api(capsys):
    out = run_json(capsys, "coupling", "--arm", TABLE31, "--active", "1,2", "--grid", "60")
    assert {"max", "min", "avg", "std", "global", "grid"} <= set(out)
    stats = coupling.coupling_stats(Arm.from_yaml(TABLE31), (0, 1), (2,), grid=60)
    assert out["max"] == pytest.approx(stats.max, rel=1e-12)
    assert out["global"] == pytest.approx(stats.global_index, rel=1e-12)
    assert out["grid"] == 60 and out["unlocked"] == [3]


def test_coupling_dissertation_rule_reproduces_table_3_2_case_1(capsys):
    """Table 3.2, I_a = {1,2}: 2.2088, 0.6860, 1.4137, 0.4060 (10 deg grid, see coupling.py)."""
    out = run_json(capsys, "coupling", "--arm", TABLE31, "--active", "1,2", "--grid", "37",
                   "--rule", "dissertation")
    assert [round(out[k], 4) for k in ("max", "min", "avg", "std")] == [2.2088, 0.6860, 1.4137, 0.4060]


def test_coupling_at_one_configuration(capsys):
    out = run_json(capsys, "coupling", "--arm", TABLE31, "--active", "2,3", "--at", "0,30,-45",
                   "--kind", "torque")
    expected = coupling.rho_tau(Arm.from_yaml(TABLE31), np.deg2rad([0, 30, -45]), (1, 2), (0,))
    assert out["value"] == pytest.approx(expected, rel=1e-12)


def test_torque_kind_with_a_locked_joint(capsys):
    """--kind torque with joint 3 locked is rho_tau (3.37) between joint 1 and joint 2 alone:
    the API's statistics of that pair (to 1e-12)."""
    out = run_json(capsys, "coupling", "--arm", "config/arms/uarm3.yaml", "--active", "1",
                   "--locked", "3", "--kind", "torque", "--grid", "30")
    assert out["unlocked"] == [2]
    stats = coupling.coupling_stats(Arm.from_yaml("config/arms/uarm3.yaml"), (0,), (1,),
                                    kind="torque", grid=30)
    for key, value in (("max", stats.max), ("min", stats.min), ("avg", stats.avg),
                       ("global", stats.global_index)):
        assert out[key] == pytest.approx(value, rel=1e-12), key


@pytest.mark.parametrize("argv, message", [
    (["coupling", "--arm", TABLE31, "--active", "1,4"], "joint 4 does not exist; joints are numbered 1..3"),
    (["coupling", "--arm", TABLE31, "--active", "1,2", "--locked", "2"], "both active (--active) and locked"),
    (["coupling", "--arm", TABLE31, "--active", "1"], "2 unlocked passive joints [2, 3] but 1 active"),
    (["coupling", "--arm", TABLE31, "--active", "1", "--locked", "2,3"], "every passive joint is locked"),
    (["coupling", "--arm", TABLE31, "--active", "1,2,3"], "every joint is active"),
    (["coupling", "--arm", TABLE31, "--active", "1,2", "--at", "0,90"], "expected 3 values in degrees"),
    (["coupling", "--arm", "nope.yaml", "--active", "1"], "nope.yaml: cannot read the arm file"),
    (["coupling", "--arm", TABLE31, "--active", "1,2", "--grid", "1"], "need at least 2 points"),
])
def test_bad_coupling_arguments_exit_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_the_module_runs_as_a_program():
    out = subprocess.run([sys.executable, "-m", "uarm_ros.analysis", "coupling", "--arm", TABLE31,
                          "--active", "1,2", "--grid", "20", "--json"],
                         capture_output=True, text=True, check=True)
    stats = coupling.coupling_stats(Arm.from_yaml(TABLE31), (0, 1), (2,), grid=20)
    assert json.loads(out.stdout)["global"] == pytest.approx(stats.global_index, rel=1e-12)


def test_dexterity_workspace_of_example_2_1(capsys):
    """Example 2.1: joint 2 passive is locked at 0 for the largest workspace (loss 1/9)."""
    out = run_json(capsys, "dexterity", "--arm", TABLE31, "--passive", "2", "--measure", "workspace")
    assert out["optimal_lock_deg"] == pytest.approx([0.0], abs=1e-6)
    assert out["loss_at_optimum"] == pytest.approx(1 / 9, abs=1e-9)


def test_dexterity_reachability_of_example_2_2(capsys):
    """Example 2.2: (0.3, 0.3) is reachable for q1 in [-65, 155] deg, best at 45 deg."""
    out = run_json(capsys, "dexterity", "--arm", TABLE31, "--passive", "1",
                   "--measure", "reachability", "--points", "0.3,0.3")
    assert out["optimal_lock_deg"] == pytest.approx([45.0], abs=1e-3)
    [(lo, hi)] = out["reachable_deg"]
    assert (lo, hi) == pytest.approx((-65.0, 155.0), abs=1.0)


def test_dexterity_reachability_with_two_passive_joints_has_no_ranges(capsys):
    out = run_json(capsys, "dexterity", "--arm", TABLE31, "--passive", "2,3",
                   "--measure", "reachability", "--points", "0.3,0.3")
    assert len(out["optimal_lock_deg"]) == 2 and "reachable_deg" not in out


@pytest.mark.parametrize("argv, message", [
    (["--passive", "1,2,3", "--measure", "workspace"], "every joint is passive"),
    (["--passive", "0", "--measure", "workspace"], "joint 0 does not exist"),
    (["--passive", "1", "--measure", "reachability"], "needs --points"),
    (["--passive", "1", "--measure", "reachability", "--points", "5,5"], "outside the full arm"),
    (["--passive", "1", "--measure", "reachability", "--points", "0.3;0.2"], "expected 'x,y;x,y;...'"),
    (["--passive", "1", "--measure", "workspace", "--points", "0.3,0.2"],
     "--points is for --measure reachability"),
])
def test_bad_dexterity_arguments_exit_2_with_one_line(capsys, argv, message):
    assert main(["dexterity", "--arm", TABLE31, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_figures_subcommand_draws_the_six_figures(capsys, tmp_path):
    out = run_json(capsys, "figures", "--out", str(tmp_path))
    assert sorted(out["figures"]) == ["2.2", "2.4", "2.5", "2.8", "3.3", "3.4"]
    for path in out["figures"].values():
        assert (tmp_path / path.split("/")[-1]).stat().st_size > 20_000
