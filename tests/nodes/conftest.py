"""One rclpy context per test module, on this test process's own ROS domain."""

from __future__ import annotations

import pytest

from tests.msgs.ros_env import ros_context


@pytest.fixture(scope="module")
def ctx():
    with ros_context() as context:
        yield context
