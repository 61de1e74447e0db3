"""A simulated run as a rosbag2 (mcap) with the graph's topic names and layouts
(:data:`uarm_msgs_py.names.TOPICS`), written with rosbags only: no rclpy, no ROS message
packages. ``python -m uarm_ros.bag info|export|plot DIR`` reads it like a recorded run.

Topics (header stamps and receive times are the simulated time, from 0):

- ``/uarm/joint_states``: what the controller read (position rad, velocity rad/s) and the
  torque the plant applied (effort N m, 0 at passive joints);
- ``/uarm/plant/true_state``: the plant's true state and applied torque;
- ``/uarm/controller/actuation``: effort = the controller's torque command, position = brake
  command (1.0 engaged, 0.0 released or no brake), velocity empty;
- ``/uarm/controller/coupling``: rho_tau of the motion (NaN in an A motion);
- ``/uarm/trajectory/reference``: the controlled joints' reference (Cartesian runs: ``x``/``y``);
- ``/uarm/controller/mode``: the mode JSON at every phase start (:class:`uarm_msgs_py.mode.Mode`);
- ``/uarm/robot_description``: the arm's URDF, once.

``every`` writes one cycle in ``every`` (the mode and description are always written).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uarm_msgs_py.mode import Mode
from uarm_msgs_py.names import (
    CARTESIAN_NAMES,
    CONTROLLER_ACTUATION,
    COUPLING,
    COUPLING_NAME,
    JOINT_STATES,
    MODE,
    REFERENCE,
    ROBOT_DESCRIPTION,
    TRUE_STATE,
    joint_names,
)
from uarm_ros.simulation.run import CartesianResult, SimulationResult, Trace

_NS = 1_000_000_000
_TYPES = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    TRUE_STATE: "sensor_msgs/msg/JointState",
    CONTROLLER_ACTUATION: "sensor_msgs/msg/JointState",
    COUPLING: "sensor_msgs/msg/JointState",
    REFERENCE: "trajectory_msgs/msg/JointTrajectory",
    MODE: "std_msgs/msg/String",
    ROBOT_DESCRIPTION: "std_msgs/msg/String",
}


class _Messages:
    """Builds and serialises the messages through the rosbags typestore."""

    def __init__(self) -> None:
        from uarm_ros.recording.bagfile import typestore

        self.store = store = typestore()
        t = store.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Duration = t["builtin_interfaces/msg/Duration"]
        self.Header = t["std_msgs/msg/Header"]
        self.JointState = t["sensor_msgs/msg/JointState"]
        self.String = t["std_msgs/msg/String"]
        self.Trajectory = t["trajectory_msgs/msg/JointTrajectory"]
        self.Point = t["trajectory_msgs/msg/JointTrajectoryPoint"]
        self._empty = np.zeros(0)

    def header(self, ns: int) -> Any:
        sec, nanosec = divmod(ns, _NS)
        return self.Header(stamp=self.Time(sec=sec, nanosec=nanosec), frame_id="")

    def joint_state(self, ns: int, names: list[str], position: Any, velocity: Any,
                    effort: Any) -> bytes:
        msg = self.JointState(header=self.header(ns), name=names,
                              position=np.asarray(position, dtype=np.float64),
                              velocity=np.asarray(velocity, dtype=np.float64),
                              effort=np.asarray(effort, dtype=np.float64))
        return bytes(self.store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))

    def string(self, text: str) -> bytes:
        return bytes(self.store.serialize_cdr(self.String(data=text), "std_msgs/msg/String"))

    def reference(self, ns: int, names: list[str], q: Any) -> bytes:
        zero = np.zeros(len(names))
        point = self.Point(positions=np.asarray(q, dtype=np.float64), velocities=zero,
                           accelerations=zero, effort=self._empty,
                           time_from_start=self.Duration(sec=0, nanosec=0))
        msg = self.Trajectory(header=self.header(ns), joint_names=names, points=[point])
        return bytes(self.store.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory"))


def _check_every(every: int) -> int:
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every: {every!r}; write one cycle in every N >= 1")
    return every


def _write_common(writer: Any, m: _Messages, tr: Trace, roles: Any, names: list[str],
                  every: int, ref_names: list[str] | None) -> None:
    """The per-cycle topics of a trace."""
    n = len(names)
    passive = np.asarray(roles.passive, dtype=np.intp)
    empty = np.zeros(0)
    for i in range(0, len(tr.t), every):
        ns = round(float(tr.t[i]) * _NS)
        writer.write(JOINT_STATES, ns, m.joint_state(ns, names, tr.q_meas[i], tr.qd_meas[i],
                                                     tr.tau[i]))
        writer.write(TRUE_STATE, ns, m.joint_state(ns, names, tr.q[i], tr.qd[i], tr.tau[i]))
        brakes = np.zeros(n)
        brakes[passive] = tr.brakes[i].astype(float)
        writer.write(CONTROLLER_ACTUATION, ns, m.joint_state(ns, names, brakes, empty,
                                                             tr.tau_cmd[i]))
        writer.write(COUPLING, ns, m.joint_state(ns, [COUPLING_NAME], [tr.rho_tau[i]], empty,
                                                 empty))
        row = tr.ref[i]
        if ref_names is None:                      # joint references: the controlled joints
            sel = np.flatnonzero(~np.isnan(row))
            writer.write(REFERENCE, ns, m.reference(ns, [names[j] for j in sel], row[sel]))
        else:
            writer.write(REFERENCE, ns, m.reference(ns, ref_names, row))


def _open(path: str | Path, storage: str) -> Any:
    from uarm_ros.recording.bagfile import BagWriter

    writer = BagWriter(path, storage)
    for topic, msgtype in _TYPES.items():
        writer.add_topic(topic, msgtype)
    return writer


def write_ptp_bag(result: SimulationResult, path: str | Path, every: int = 1,
                  storage: str = "mcap") -> Path:
    """Write the PTP run ``result`` (with its trace) as a new bag directory ``path``."""
    every = _check_every(every)
    tr = result.trace
    if tr is None:
        raise ValueError("the result has no trace: simulate with record=True to write a bag")
    m = _Messages()
    names = list(joint_names(result.arm.n))
    writer = _open(path, storage)
    try:
        writer.write(ROBOT_DESCRIPTION, 0, m.string(result.arm.to_urdf()))
        for ph in result.phases:
            mode = Mode(id=ph.index, controller=ph.controller, strategy=ph.strategy,
                        controlled=tuple(j - 1 for j in ph.controlled),
                        locked=tuple(j - 1 for j in ph.locked), trajectory="setpoint")
            writer.write(MODE, round(ph.t_start * _NS), m.string(mode.to_json()))
        _write_common(writer, m, tr, result.roles, names, every, None)
    finally:
        writer.close()
    return Path(path)


def write_cartesian_bag(result: CartesianResult, path: str | Path, every: int = 1,
                        storage: str = "mcap") -> Path:
    """Write the Cartesian run ``result`` as a new bag directory ``path``."""
    every = _check_every(every)
    m = _Messages()
    names = list(joint_names(result.arm.n))
    writer = _open(path, storage)
    try:
        writer.write(ROBOT_DESCRIPTION, 0, m.string(result.arm.to_urdf()))
        _write_common(writer, m, result.trace, result.roles, names, every,
                      [CARTESIAN_NAMES[c] for c in result.motion.coordinates])
    finally:
        writer.close()
    return Path(path)
