"""One rclpy context per test module, on this test process's own ROS domain, and nodes
built to be driven by hand (``make``)."""

from __future__ import annotations

import pytest

from tests.msgs.ros_env import ros_context


@pytest.fixture(scope="module")
def ctx():
    with ros_context() as context:
        yield context


@pytest.fixture
def make(ctx):
    """``make(NodeClass, **parameters)``: a node that the test drives itself -- messages
    handed to its inputs' ``receive``, ``run_cycle`` at chosen times -- so an
    input-triggered node gets the timer driver (whose timer never fires: nothing spins);
    destroyed after the test."""
    made = []

    def build(cls, **overrides):
        if any(s.name == "trigger" for s in cls.PARAMS):
            overrides.setdefault("trigger", "timer")
        node = cls(context=ctx, overrides=overrides)
        made.append(node)
        return node

    yield build
    for node in made:
        node.destroy_node()
