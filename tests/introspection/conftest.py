"""The tools run as a user runs them, in their own processes, against a graph this test
process spins meanwhile."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.msgs.ros_env import ros_context, ros_env

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ctx():
    with ros_context() as context:
        yield context


def run_tool(graph, *argv: str, timeout: float = 90.0) -> tuple[int, str, str]:
    """``python -m argv...`` while ``graph`` spins; (exit status, stdout, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", *argv], env=ros_env(), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if graph is not None:
        graph.spin_until(lambda: proc.poll() is not None, timeout=timeout)
    try:
        out, err = proc.communicate(timeout=timeout if graph is None else 10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"{argv} did not end: {err[-2000:]}") from None
    return proc.returncode, out, err
