"""``python -m uarm_ros.simulate`` with the guard (uarm_ros/simulation/guarded.py): issue 9's
scenario runs inside every range, a sequence that would cut joint 1's power is refused before
anything moves, and on the ideal plant (no limits: the text's simulator) it runs as the text's."""

from __future__ import annotations

import json

from uarm_ros.simulation.cli import EXIT_DONE, EXIT_REFUSED, main

UARM3 = ["--arm", "config/arms/uarm3.yaml", "--active", "1", "--from", "0,0,0",
         "--gains", "config/gains/table4_11.yaml"]
TESTBED = ["--plant", "uarm", "--sensor", "encoder", "--tol", "0.044"]


def run(capsys, args):
    code = main(args + ["--json"])
    out = capsys.readouterr()
    return code, json.loads(out.out), out.err


def test_issue_9s_scenario_through_simulate(capsys):
    code, data, _ = run(capsys, UARM3 + ["--to", "0,45,-30"] + TESTBED)
    assert code == EXIT_DONE and data["done"] and data["guard"] == "sequence"
    assert data["guard_message"] == "sequence {2,3,1}" and data["sequence"] == [2, 3, 1]
    assert not [e for e in data["plant_events"] if "power_cut" in e or "limit" in e]


def test_a_sequence_that_would_cut_the_power_is_refused_before_moving(capsys):
    """Example 4.3's {2,3,1} on the testbed: on the frictionless model joint 1 reaches -140 deg
    (tests/control/test_guard.py); with the plant's friction the second P motion leaves it
    turning so fast that it runs away. Refused, naming the sequence that would do."""
    code, data, err = run(capsys, UARM3 + ["--to", "90,90,90", "--sequence", "2,3,1"] + TESTBED)
    assert code == EXIT_REFUSED and data["guard"] == "refused" and "status" not in data
    assert err.startswith("simulate: refused before moving: the sequence asked for leaves the "
                          "allowed space: {2,3,1}: the predicted motion runs away: joint 1 "
                          "turns more than a full turn")
    assert err.rstrip().endswith("sequence {3,2,1} would stay inside")


def test_on_the_ideal_plant_the_texts_sequence_runs(capsys):
    """Table 4.12 executes {2,3,1}, joint 1 at -140 deg: the ideal plant has no power cut, so
    the guard has no range to keep there."""
    code, data, _ = run(capsys, UARM3 + ["--to", "90,90,90", "--sequence", "2,3,1"])
    assert code == EXIT_DONE and data["guard"] == "sequence" and data["sequence"] == [2, 3, 1]
    assert min(data["final_deg"]) > 89.9
