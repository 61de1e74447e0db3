"""Every ``python -m uarm_ros.*`` command line that takes numbers takes negative ones as option
values, written without ``=`` (issue 8 item 7): ``--from -90,0``, ``--points "-0.3,0.3;..."``,
``--timeout -1e-3``. Each test runs the command's ``main`` and checks what the negative
numbers must give: the mirror image of a run with positive ones (the planar arm's M and b are
even in q2..qn and do not depend on q1), the text's number, or the command's own refusal of
the value instead of argparse's "expected one argument". bringup: tests/nodes."""

from __future__ import annotations

import json

import pytest

from uarm_ros import demo
from uarm_ros.analysis import cli as analysis
from uarm_ros.command_line import CommandLineParser
from uarm_ros.planning import cli as plan
from uarm_ros.recording import bagtool, send
from uarm_ros.simulation import cli as simulate
from uarm_ros.simulation import robustness_cli as robustness

UARM2 = "config/arms/uarm2.yaml"
TABLE3_1 = "config/arms/table3_1.yaml"


def run_json(main, argv, capsys):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_the_parser_reads_negative_numbers_and_lists_as_values():
    p = CommandLineParser()
    p.add_argument("--to")
    p.add_argument("--x", type=float)
    for text in ("-90,-90", "-0.3,0.3;-0.6,0.3", "-.5", "-1e-3", "-90"):
        assert p.parse_args(["--to", text]).to == text
    assert p.parse_args(["--x", "-1e-3"]).x == -1e-3
    with pytest.raises(SystemExit):             # an option is still an option
        p.parse_args(["--to", "--x"])


def test_simulate_from_and_to_with_negative_angles_mirror_the_positive_run(capsys):
    """[-90,0] -> [-90,-90] is the mirror image (q -> -q, then q1 - 90) of [0,0] -> [0,90]:
    the same reach times, errors of the opposite sign (ideal plant, 1 ms; to 1e-9 deg)."""
    base = ["--arm", UARM2, "--active", "1", "--json"]
    neg = run_json(simulate.main, [*base, "--from", "-90,0", "--to", "-90,-90"], capsys)
    pos = run_json(simulate.main, [*base, "--from=0,0", "--to=0,90"], capsys)
    assert neg["status"] == pos["status"] == "succeeded"
    assert neg["reach_time_s"] == pos["reach_time_s"]
    for j in ("1", "2"):
        assert neg["steady_state_error_deg"][j] == pytest.approx(
            -pos["steady_state_error_deg"][j], abs=1e-9)
        assert abs(neg["steady_state_error_deg"][j]) <= 0.02      # the lock criterion


def test_robustness_from_and_to_with_negative_angles_mirror_the_positive_study(capsys):
    """The study's custom example takes --from/--to as simulate does: [-90,0] -> [-90,-90]
    on 2 rows of du (m in [0.5, 2]) gives the reach times of [0,0] -> [0,90]."""
    base = ["--arm", UARM2, "--active", "1", "--laws", "vsc", "--vary", "m=0.5:2",
            "--samples", "2", "--jobs", "1", "--json"]
    neg = run_json(robustness.main, [*base, "--from", "-90,0", "--to", "-90,-90"], capsys)
    pos = run_json(robustness.main, [*base, "--from=0,0", "--to=0,90"], capsys)
    assert neg["laws"]["vsc"]["converged"] == pos["laws"]["vsc"]["converged"] == 2
    assert [r["reach_time_s"] for r in neg["runs"]] == [r["reach_time_s"] for r in pos["runs"]]


def test_plan_from_and_to_with_negative_angles_mirror_the_positive_plan(capsys):
    base = ["--arm", UARM2, "--active", "1", "--json"]
    neg = run_json(plan.main, [*base, "--from", "-30,0", "--to", "-60,-40"], capsys)
    pos = run_json(plan.main, [*base, "--from=30,0", "--to=60,40"], capsys)
    assert neg["switches"] == pos["switches"] == 1
    assert [e["strategy"] for e in neg["path"]] == ["P", "A"]
    for n, p in zip(neg["path"], pos["path"], strict=True):
        assert n["to_deg"] == pytest.approx([-x for x in p["to_deg"]], abs=1e-9)
    assert neg["path"][-1]["to_deg"] == [-60.0, -40.0]


def test_analysis_dexterity_points_with_negative_coordinates_give_figure_2_5(capsys):
    """Figure 2.5's four points, all at x < 0: the optimal lock of joint 1 is 3 pi / 4."""
    out = run_json(analysis.main, ["dexterity", "--arm", TABLE3_1, "--passive", "1",
                                   "--measure", "reachability", "--json",
                                   "--points", "-0.3,0.3;-0.3,0.6;-0.6,0.3;-0.6,0.6"], capsys)
    assert out["optimal_lock_deg"] == [pytest.approx(135.0, abs=1e-4)]   # as the core: 1e-6 rad


def test_analysis_coupling_at_negative_angles_equals_the_mirror_configuration(capsys):
    base = ["coupling", "--arm", TABLE3_1, "--active", "1,2", "--json"]
    neg = run_json(analysis.main, [*base, "--at", "-10,-30,-45"], capsys)
    pos = run_json(analysis.main, [*base, "--at=10,30,45"], capsys)
    assert neg["value"] == pytest.approx(pos["value"], rel=1e-12)
    assert 0.6860 <= neg["value"] <= 2.2088    # within Table 3.2's range of {1,2}


def test_bag_plot_refuses_negative_snapshots_itself(capsys):
    """Its one number is an integer, which argparse took before too; it must stay so."""
    assert bagtool.main(["plot", "no_bag", "--out", "x.png", "--snapshots", "-3"]) == 2
    assert "bag: --snapshots -3: must be >= 2" in capsys.readouterr().err


def test_send_refuses_a_negative_timeout_itself(capsys):
    assert send.main(["wait(1)", "--timeout", "-1e-3"]) == 2
    assert "send: --timeout -0.001: must be > 0 seconds" in capsys.readouterr().err


def test_demo_refuses_a_negative_timeout_itself(capsys):
    assert demo.main(["--timeout", "-1e-3"]) == 2
    assert "demo: --timeout -0.001: must be > 0 s" in capsys.readouterr().err
