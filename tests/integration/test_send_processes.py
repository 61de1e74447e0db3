"""The whole graph as one process per node (``python -m uarm_ros.bringup --processes
--lockstep``, the real controller and sequencer) and a user's ``python -m uarm_ros.send``:
the command runs to its end, ``send`` exits 0, the graph stops cleanly on SIGINT."""

from __future__ import annotations

import subprocess
import sys

from tests.integration.session import write_config
from tests.integration.test_processes import start, stop
from tests.msgs.ros_env import ros_env
from uarm_ros.nodes.param_file import ROOT


def test_send_a_ptp_to_the_graph_in_one_process_per_node(tmp_path):
    """ptp(10, 0, 0) on the UARM: joints 2 and 3 are at their set-points already (locked at
    once), the A motion brings joint 1 to 10 deg."""
    cfg = write_config(tmp_path / "graph.yaml")
    graph = start(["uarm_ros.bringup", "--processes", "--lockstep", "--config", str(cfg)])
    try:
        sent = subprocess.run([sys.executable, "-m", "uarm_ros.send", "ptp(10, 0, 0)",
                               "--connect-timeout", "90", "--timeout", "120"], cwd=ROOT,
                              env=ros_env(), capture_output=True, text=True, timeout=240)
    finally:
        rc, err = stop(graph)
    assert sent.returncode == 0, sent.stdout + sent.stderr + err
    lines = sent.stdout.splitlines()
    assert lines[0].startswith("[accepted] command 1")
    assert lines[-1].startswith("[succeeded] command 1: every joint reached its set-point")
    assert rc == 0, err
    for name in ("plant", "encoder", "actuator", "trajectory", "controller", "sequencer"):
        assert f"{name}=0" in err
