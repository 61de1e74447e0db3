"""The whole graph with the real controller and sequencer on one in-process executor (in
lockstep unless asked otherwise), and a user's node beside it that sends command texts and
collects what a user would see: the sequencer's statuses, the controller's statuses, the
joint states, the plant's true state. Waits spin until a condition holds, with a timeout
(never a fixed sleep)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import yaml
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from uarm_msgs_py.controller_msgs import ControllerStatus, parse_controller_status
from uarm_msgs_py.convert import JointStateArrays, msg_to_joint_state
from uarm_msgs_py.names import (
    CONTROLLER_STATUS,
    JOINT_STATES,
    SEQUENCER_COMMAND,
    SEQUENCER_STATUS,
    TRUE_STATE,
)
from uarm_msgs_py.qos import COMMAND_QOS, STATE_LOG_QOS, STATUS_QOS
from uarm_msgs_py.status import StatusEvent, is_tagged, parse_status, tag_command
from uarm_ros.nodes.bringup import Graph
from uarm_ros.nodes.param_file import DEFAULT_CONFIG

COUNT = 2 * math.pi / 4096            # one encoder count, rad (section 4.8.1)
TIMEOUT = 120.0                        # wall seconds any single wait may take
_ids = itertools.count(1)


def write_config(path: Path, *, arm: str | None = None, roles: str | None = None,
                 servo_hz: float | None = None, **sections: dict[str, Any]) -> Path:
    """config/uarm.yaml with changes: the arm and roles of every node, the servo rate of
    the encoder, controller and actuator, and per node parameters."""
    data = yaml.safe_load(DEFAULT_CONFIG.read_text())
    common = data["/**"]["ros__parameters"]
    if arm is not None:
        common["arm"] = arm
    if roles is not None:
        common["roles"] = roles
    if servo_hz is not None:
        for name in ("encoder", "controller", "actuator"):
            data[name]["ros__parameters"]["rate_hz"] = float(servo_hz)
    for name, values in sections.items():
        values = dict(values)
        if name == "plant" and "preset" in values:     # the graph's plant: every node's
            common["preset"] = values.pop("preset")
        data[name]["ros__parameters"].update(values)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class Session:
    """A graph and a user (see the module docstring)."""

    def __init__(self, ctx: Any, config: Path, *, record: str | None = None,
                 names: list[str] | None = None, true_state: bool = False,
                 joint_states: bool = False, lockstep: bool = True) -> None:
        self.graph = Graph(names, config=str(config), lockstep=lockstep, context=ctx,
                           record=record)
        g = self.graph
        self.node = Node(f"test_user_{next(_ids)}", context=ctx)
        self.events: list[tuple[float, StatusEvent]] = []
        self.controller: list[ControllerStatus] = []
        self.true: list[JointStateArrays] = []
        self.joint_states: list[JointStateArrays] = []
        self._tag = itertools.count(1)
        n = g.plant_node.n
        self.node.create_subscription(String, SEQUENCER_STATUS, self._on_status, STATUS_QOS)
        self.node.create_subscription(String, CONTROLLER_STATUS, lambda m: self.controller.append(
            parse_controller_status(m.data)), STATUS_QOS)
        if true_state:
            self.node.create_subscription(JointState, TRUE_STATE, lambda m: self.true.append(
                msg_to_joint_state(m, n)), STATE_LOG_QOS)
        if joint_states:
            self.node.create_subscription(JointState, JOINT_STATES, lambda m: self.joint_states
                                          .append(msg_to_joint_state(m, n)), STATE_LOG_QOS)
        self.pub = self.node.create_publisher(String, SEQUENCER_COMMAND, COMMAND_QOS)
        g.executor.add_node(self.node)
        assert g.spin_until(lambda: self.pub.get_subscription_count() > 0, timeout=30), \
            "the sequencer does not subscribe to its commands"

    def _on_status(self, msg: String) -> None:
        self.events.append((self.graph.plant_node.sim_time, parse_status(msg.data)))

    @property
    def t(self) -> float:
        """The plant's simulated time (s)."""
        return float(self.graph.plant_node.sim_time)

    # ------------------------------------------------------------ commands
    def send(self, text: str) -> int:
        """Publish a command (tagged with a client id, as ``send`` does); its id."""
        client = f"test{next(self._tag)}"
        self.pub.publish(String(data=tag_command(text, client)))
        ok = self.graph.spin_until(lambda: self._first(client) is not None, timeout=TIMEOUT)
        assert ok, f"no status for {text[:200]!r}"
        first = self._first(client)
        assert first is not None
        return first.id

    def _first(self, client: str) -> StatusEvent | None:
        return next((e for _, e in self.events if is_tagged(e, client)), None)

    def of(self, cid: int) -> list[StatusEvent]:
        return [e for _, e in self.events if e.id == cid]

    def timed(self, cid: int) -> list[tuple[float, StatusEvent]]:
        return [(t, e) for t, e in self.events if e.id == cid]

    def end(self, cid: int) -> StatusEvent | None:
        return next((e for e in self.of(cid) if e.terminal), None)

    def wait(self, cid: int, timeout: float = TIMEOUT) -> StatusEvent:
        """Spin until command ``cid`` ends; its terminal event."""
        assert self.graph.spin_until(lambda: self.end(cid) is not None, timeout=timeout), \
            f"command {cid} did not end: {[e.to_json() for e in self.of(cid)]}"
        end = self.end(cid)
        assert end is not None
        return end

    def run(self, text: str, timeout: float = TIMEOUT) -> tuple[int, StatusEvent]:
        cid = self.send(text)
        return cid, self.wait(cid, timeout)

    def close(self) -> dict[str, Any]:
        report = self.graph.close()
        self.node.destroy_node()
        return report

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
