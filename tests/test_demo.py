"""``make demo`` (uarm_ros.demo): Example 4.3 through the graph in lockstep, as a user runs it
(the command text to the sequencer), a new bag with its plot, the table of times to
set-point and final errors; ``--report`` keeps the design report."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from tests.msgs.ros_env import ros_env
from uarm_ros import demo


@pytest.mark.slow
def test_the_demo_runs_example_4_3_through_the_graph(tmp_path, capfd):
    """Observed: about 9 s of wall time on a quiet machine, 43-45 s at load 8; times to
    set-point 8.382, 4.356, 2.162 s (the shipped 500 Hz servo rate); true final errors
    0.035-0.038 deg."""
    os.environ.update(ros_env({}))
    assert demo.main(["--bags", str(tmp_path / "bags")]) == 0
    out = capfd.readouterr().out
    (bag,) = (tmp_path / "bags").iterdir()
    assert re.fullmatch(r"uarm_\d{8}_\d{6}", bag.name)
    assert (bag / "metadata.yaml").exists() and (bag / "plot.png").stat().st_size > 10_000
    assert f"plot: {bag / 'plot.png'}" in out
    assert f"animation: {bag / 'run.gif'} (" in out and "2x real time" in out
    lines = out.splitlines()
    first = next(i for i, line in enumerate(lines) if "sequence [3, 2, 1]" in line)
    assert lines[first + 1] == demo.SEQUENCE_NOTE                # said right there, once
    assert out.count("note: the text names {2,3,1}") == 1
    assert "[succeeded] command 1: every joint reached its set-point" in out
    rows = re.findall(r"^\s+(\d)\s+90\.0 deg\s+([\d.]+) s\s+([+-][\d.]+) deg\s+([+-][\d.]+) deg$",
                      out, re.M)
    assert [r[0] for r in rows] == ["1", "2", "3"]
    times = [float(r[1]) for r in rows]
    assert times[2] < times[1] < times[0] < 9.0              # sequence {3, 2, 1}
    assert all(abs(float(r[2])) <= 360 / 4096 for r in rows)   # within one encoder count


def test_the_design_report_is_still_there(tmp_path, capsys):
    assert demo.main(["--report", "--grid", "8", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.startswith("Design report of uarm3 with 1 actuator(s)")


def test_a_bad_timeout_is_refused(capsys):
    assert demo.main(["--timeout", "0"]) == 2
    assert "--timeout 0.0: must be > 0 s" in capsys.readouterr().err


def test_the_sequence_note_says_why_the_demo_runs_3_2_1():
    """Issue 15 item 5: the text names {2,3,1} for Example 4.3; both the cost (4.42) and the
    energy (4.45) pick {3,2,1}; the README says where."""
    line = "ptp to [90.000, 90.000, 90.000] deg, sequence [3, 2, 1]; t=0.000 s phase 1: ..."
    note = demo.sequence_note(demo.COMMAND, line)
    assert note is not None and note.count("\n") == 0
    assert "text names {2,3,1}" in note and "cost (4.42)" in note and "energy (4.45)" in note
    assert "pick {3,2,1}" in note
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = note.split("README: ")[1].strip('")')
    assert f"**{section}.**" in readme                           # where it is explained
    assert demo.sequence_note(demo.COMMAND, line, noted=[note]) is None      # once
    assert demo.sequence_note("ptp(10, 0, 0)", line) is None                  # another command
    assert demo.sequence_note(demo.COMMAND, "sequence [2, 3, 1]") is None
