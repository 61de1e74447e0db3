"""Issue 13, reproduction 8: every bad file, path and parameter ends a command-line tool
with exit status 2 and one line on stderr, no traceback (a non-UTF-8 arm file gave a
37-line UnicodeDecodeError; ``bringup --arm bad.yaml`` and ``plant --arm missing.yaml``
printed the right line, then a traceback from on_stop, exit 1)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.msgs.ros_env import ros_env
from uarm_ros.nodes.param_file import ROOT


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "latin1.yaml").write_bytes(b"name: \xe9paule\nlinks: []\n")
    (d / "broken.yaml").write_text("links: [\n  {mass: 1\n")
    return d


CASES = [
    (["uarm_ros.plant", "--arm", "{d}/missing.yaml"], "plant: {d}/missing.yaml: no such file"),
    (["uarm_ros.plant", "--arm", "{d}/latin1.yaml"],
     "plant: arm: {d}/latin1.yaml: the arm file is not UTF-8 text (byte 0xe9 at offset 6)"),
    (["uarm_ros.bringup", "--arm", "{d}/broken.yaml"],
     "bringup: arm: {d}/broken.yaml: not valid YAML at line 3, column 1: "),
    (["uarm_ros.bringup", "--processes", "--arm", "{d}/broken.yaml"],
     "bringup: arm: {d}/broken.yaml: not valid YAML at line 3, column 1: "),
    (["uarm_ros.bringup", "--config", "{d}/latin1.yaml"],
     "bringup: {d}/latin1.yaml: the parameter file is not UTF-8 text"),
    (["uarm_ros.sequencer", "--ros-args", "-p", "obstacles:={d}/latin1.yaml"],
     "sequencer: obstacles: {d}/latin1.yaml: the obstacle file is not UTF-8 text"),
    (["uarm_ros.controller", "--ros-args", "-p", "gains:={d}/broken.yaml"],
     "controller: gains: {d}/broken.yaml: not valid YAML at line 3"),
    (["uarm_ros.plant", "--ros-args", "-p", "preset:={d}/latin1.yaml"],
     "plant: preset: {d}/latin1.yaml: the plant file is not UTF-8 text"),
    (["uarm_ros.sequencer", "--ros-args", "-p", "controller_timeout_s:=0"],
     "sequencer: controller_timeout_s: 0.0 s; must be > 0"),
    (["uarm_ros.analysis", "coupling", "--arm", "{d}/latin1.yaml", "--active", "1"],
     "the arm file is not UTF-8 text"),
    (["uarm_ros.plan", "--arm", "{d}/latin1.yaml", "--active", "1", "--from", "0,0", "--to",
      "1,1"], "the arm file is not UTF-8 text"),
    (["uarm_ros.bag", "reindex", "{d}/missing"], "bag: {d}/missing: not a directory"),
    (["uarm_ros.send", "wait(1)\x1b"], "send: refused before sending: line 1, column 8"),
]


@pytest.mark.parametrize(("args", "line"), CASES, ids=[" ".join(a[:2]) + f" {k}"
                                                      for k, (a, _) in enumerate(CASES)])
def test_a_bad_file_or_parameter_exits_2_with_one_line(bad, args, line):
    argv = [a.format(d=bad) for a in args]
    out = subprocess.run([sys.executable, "-m", *argv], cwd=ROOT, env=ros_env(),
                         capture_output=True, text=True, timeout=120)
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2, out.stderr
    assert len(err) == 1 and "Traceback" not in out.stderr, out.stderr
    assert line.format(d=bad) in err[0], err[0]
