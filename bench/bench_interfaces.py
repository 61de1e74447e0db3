"""Costs of the graph's interfaces and of the sequencer's work per cycle (prints figures).

    .venv/bin/python bench/bench_interfaces.py

- converters of uarm_msgs_py (hot path: every encoder, controller and actuator cycle);
- compiling a command text (once per command) and an executor tick (every sequencer cycle);
  the command limits: the longest text accepted, and refusals of texts beyond the limits
  (issue 13: 23 s for 1 MB, a RecursionError for a nesting of 400);
- writing raw messages to a bag (the recorder's cost per message, without rclpy).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from uarm_msgs_py.convert import (
    actuation_to_msg,
    joint_state_to_msg,
    msg_to_actuation,
    msg_to_joint_state,
    stamp_from_seconds,
)
from uarm_ros.model import Arm
from uarm_ros.recording import BagWriter
from uarm_ros.sequencing import (
    ArmSpec,
    CommandError,
    Executor,
    MotionState,
    MotionStatus,
    compile_command,
)

ROOT = Path(__file__).resolve().parents[1]


def per_call_us(fn, n: int = 20000) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


class Busy:
    """A robot whose one motion never ends: the executor polls it every tick."""

    def start_ptp(self, target, sequence):
        return 1

    def motion_status(self, handle):
        return MotionStatus(MotionState.RUNNING)

    def __getattr__(self, name):
        return lambda *a, **k: None


def main() -> None:
    q, qd, tau = np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3)
    brakes = np.array([False, True, True])
    stamp = stamp_from_seconds(1.0)
    js = joint_state_to_msg(q, qd, tau, stamp)
    act = actuation_to_msg(tau, brakes, stamp)
    print("uarm_msgs_py converters, 3 joints (us per call):")
    for label, fn in (
            ("joint_state_to_msg (new message)", lambda: joint_state_to_msg(q, qd, tau, stamp)),
            ("joint_state_to_msg (reused)", lambda: joint_state_to_msg(q, qd, tau, stamp, js)),
            ("msg_to_joint_state", lambda: msg_to_joint_state(js, 3)),
            ("actuation_to_msg (reused)", lambda: actuation_to_msg(tau, brakes, stamp, act)),
            ("msg_to_actuation", lambda: msg_to_actuation(act, 3))):
        print(f"  {label:36s} {per_call_us(fn):6.2f}")

    arm = ArmSpec.from_arm(Arm.from_yaml(ROOT / "config/arms/uarm3.yaml"), "3APP")
    text = "seq(ptp(0, 0, 0), par(seq(wait(1), lock(2)), wait(2)), move(2, 30, 2, quintic))"
    print("sequencing:")
    cost = per_call_us(lambda: compile_command(text, arm), 2000)
    print(f"  compile_command ({len(text)} chars)        {cost:6.1f} us")
    longest = "seq(" + ", ".join(["move(1, 30, 2s)"] * 240) + ")"
    longest += " " * (4096 - len(longest))
    for label, bad, n in (("the longest accepted (4096 chars)", longest, 50),
                          ("refused: 1 MB", "lock(" + "2," * 524288 + "2)", 200),
                          ("refused: nesting of 400", "seq(" * 400 + "wait(1)" + ")" * 400, 200),
                          ("refused: 257 items", "lock(" + "2," * 2000 + "2)", 200),
                          ("refused: a NUL at 4000", " " * 4000 + "\x00", 200)):
        def run(bad=bad):
            try:
                compile_command(bad, arm)
            except CommandError:
                pass
        print(f"  {label:36s} {per_call_us(run, n):8.1f} us")
    ex = Executor(Busy(), arm)
    ex.submit("ptp(90, 90, 90)")
    t = [0.0]

    def tick():
        t[0] += 0.01
        ex.tick(t[0])

    print(f"  executor tick, one motion running   {per_call_us(tick):6.2f} us")

    with tempfile.TemporaryDirectory() as tmp:
        for storage in ("mcap", "sqlite3"):
            data = bytes(120)
            with BagWriter(Path(tmp) / storage, storage) as w:
                w.add_topic("/uarm/joint_states", "sensor_msgs/msg/JointState")
                k = [0]

                def write(w=w, k=k, data=data):
                    k[0] += 1
                    w.write("/uarm/joint_states", k[0], data)

                cost = per_call_us(write, 50000)
            print(f"  bag write ({storage}, 120 B){' ' * (11 - len(storage))}{cost:6.2f} us per message")


if __name__ == "__main__":
    main()
