"""The real-time graph (one process, every real node) under a CPU hog on one core (issue
12): a child process spins on CPU 0 for a bounded time while the graph runs. It degrades
safely: every node goes on cycling (its rate may fall), nothing raises, a motion that
cannot finish fails with a status that says why, and when the controller dies the
actuator's watchdog engages every brake and cuts the torque at the plant."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from tests.integration.session import Session, write_config
from uarm_msgs_py.status import State

HOG_S = 60.0
"""The hog's own bound: it exits by itself after this long (the test also kills it)."""
HOG = ("import os, time\n"
       "os.sched_setaffinity(0, {0})\n"
       f"end = time.monotonic() + {HOG_S}\n"
       "while time.monotonic() < end:\n"
       "    pass\n")


@pytest.fixture
def hog():
    proc = subprocess.Popen([sys.executable, "-c", HOG])
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


def cycles(s: Session) -> dict[str, int]:
    return {n: node.stats.cycles for n, node in s.graph.nodes.items()}


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity")
def test_under_a_cpu_hog_the_real_time_graph_degrades_safely(ctx, tmp_path, hog):
    cfg = write_config(tmp_path / "graph.yaml", controller={"ptp_timeout_s": 1.0})
    with Session(ctx, cfg, lockstep=False) as s:
        g = s.graph
        assert hog.poll() is None                              # spinning on CPU 0
        before, t0 = cycles(s), time.monotonic()
        assert g.spin_until(lambda: time.monotonic() - t0 >= 2.0, timeout=30) is True
        wall = time.monotonic() - t0
        for name, n in cycles(s).items():                      # every node cycles on
            rate = g[name].p.rate_hz
            assert n - before[name] > 0.2 * rate * wall, (name, n - before[name])
        # a motion that cannot finish in time fails, and its status says why
        cid, end = s.run("ptp(90, 90, 90)", timeout=60)
        assert end.state is State.FAILED
        assert "not every joint reached its set-point within 1 s" in end.message
        # the controller dies (no on_stop): the watchdog makes the plant safe
        actuator, plant = g["actuator"], g.plant_node
        g.remove("controller", stop=False)
        timeout = actuator.watchdog_timeout_s
        t_dead = time.monotonic()
        assert g.spin_until(lambda: actuator.tripped and bool(plant.command.brakes[plant.passive]
                                                             .all()), timeout=30)
        assert time.monotonic() - t_dead < timeout + 1.0        # loaded machine: 1 s slack
        assert (plant.command.tau == 0.0).all() and actuator.trips >= 1
        assert hog.poll() is None                              # the hog ran throughout
        assert {n: node.faults for n, node in g.nodes.items()} == {n: {} for n in g.nodes}
