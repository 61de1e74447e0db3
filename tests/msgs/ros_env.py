"""rclpy in tests: a ROS domain of this test process's own, localhost only, and waiting on
conditions (never fixed sleeps)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

DOMAIN_ID = os.environ.get("UARM_TEST_DOMAIN_ID") or str(1 + os.getpid() % 100)
"""This test process's ROS domain: from the pid, or UARM_TEST_DOMAIN_ID where several test
runs share a machine (each its own id, 0-101; a pid-derived id can collide)."""


def ros_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """An environment for this test process (or a subprocess it starts): own domain id,
    discovery on localhost only."""
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = DOMAIN_ID
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


@contextmanager
def ros_context() -> Iterator[object]:
    """An initialised rclpy Context on this process's own domain."""
    os.environ.update(ros_env({}))
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def spin_until(executor, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` s pass; the result of the
    last check."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return condition()
        executor.spin_once(timeout_sec=0.02)
    return True
