"""Synthetic bags for the tests: messages serialized with rosbags, as the graph would send them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from uarm_msgs_py import names as N
from uarm_ros.model import Arm
from uarm_ros.recording import BagWriter

STORE = get_typestore(Stores.ROS2_JAZZY)
JS = STORE.types["sensor_msgs/msg/JointState"]
HEADER = STORE.types["std_msgs/msg/Header"]
TIME = STORE.types["builtin_interfaces/msg/Time"]
STRING = STORE.types["std_msgs/msg/String"]
TRAJ = STORE.types["trajectory_msgs/msg/JointTrajectory"]
POINT = STORE.types["trajectory_msgs/msg/JointTrajectoryPoint"]
DURATION = STORE.types["builtin_interfaces/msg/Duration"]
T0_NS = 1_700_000_000_000_000_000


def stamp(t: float):
    sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
    return TIME(sec=sec, nanosec=nsec)


def joint_state(t: float, names, position=(), velocity=(), effort=()):
    return JS(header=HEADER(stamp=stamp(t), frame_id=""), name=list(names),
              position=np.asarray(position, dtype=float),
              velocity=np.asarray(velocity, dtype=float),
              effort=np.asarray(effort, dtype=float))


def cdr(msg) -> bytes:
    return bytes(STORE.serialize_cdr(msg, msg.__msgtype__))


def ptp_motion(t: float) -> tuple[list[float], list[float]]:
    """A made-up run: joint angles ramping to 90 deg, a torque on joint 1 (rad, N m)."""
    q = [math.pi / 2 * min(t / d, 1.0) for d in (3.0, 1.0, 2.0)]
    return q, [math.sin(t), 0.0, 0.0]


def write_run(path: Path, storage: str = "mcap", n: int = 101, dt: float = 0.05,
              topics: tuple[str, ...] = (N.JOINT_STATES, N.COUPLING, N.ACTUATOR_ACTUATION,
                                         N.REFERENCE, N.ROBOT_DESCRIPTION),
              arm: Arm | None = None) -> dict[str, int]:
    """A bag of a 3-joint run with ``n`` samples per state topic; the counts per topic."""
    names = N.joint_names(3)
    with BagWriter(path, storage) as w:
        for topic in topics:
            w.add_topic(topic, N.topic(topic).msgtype)
        if N.ROBOT_DESCRIPTION in topics:
            urdf = (arm or Arm.from_yaml(Path(__file__).resolve().parents[2]
                                         / "config/arms/uarm3.yaml")).to_urdf()
            w.write(N.ROBOT_DESCRIPTION, T0_NS, cdr(STRING(data=urdf)))
        for k in range(n):
            t = k * dt
            t_ns = T0_NS + round(t * 1e9) + 1000
            q, tau = ptp_motion(t)
            if N.JOINT_STATES in topics:
                w.write(N.JOINT_STATES, t_ns, cdr(joint_state(t, names, q, [0.0] * 3, tau)))
            if N.COUPLING in topics:
                w.write(N.COUPLING, t_ns, cdr(joint_state(t, ["rho_tau"], [0.1 + 0.01 * t])))
            if N.ACTUATOR_ACTUATION in topics:
                w.write(N.ACTUATOR_ACTUATION, t_ns,
                        cdr(joint_state(t, names, [0.0, 1.0, 1.0], [], tau)))
            if N.REFERENCE in topics:
                point = POINT(positions=np.array([math.pi / 2]), velocities=np.array([0.0]),
                              accelerations=np.array([0.0]), effort=np.array([]),
                              time_from_start=DURATION(sec=0, nanosec=0))
                msg = TRAJ(header=HEADER(stamp=stamp(t), frame_id=""), joint_names=["joint2"],
                           points=[point])
                w.write(N.REFERENCE, t_ns, cdr(msg))
        return dict(w.counts)
