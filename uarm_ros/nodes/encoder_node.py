"""The ``encoder`` node: the encoder module of Figure 4.21 (section 4.8).

Reads the raw counts on ``/uarm/plant/encoder_counts``, turns them into joint angles and
velocities with :class:`uarm_ros.sensing.Encoder` (counts -> rad; backward difference and
a first-order low-pass filter, section 4.8.1) and publishes ``/uarm/joint_states``:
position rad, velocity rad/s, effort N m = the torque the motors applied over the step
that led to this sample (the hardware reports it in the counts message's effort; 0 for
passive joints; zeros when the hardware reports none), stamped with the counts' sample
time.

A cycle without a new counts sample publishes nothing (the state keeps its latest value).
The number of joints is taken from the first counts message.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sensor_msgs.msg import JointState

from uarm_msgs_py.convert import (
    CountsArrays,
    joint_state_to_msg,
    msg_to_counts,
)
from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.names import ENCODER_COUNTS, JOINT_STATES
from uarm_ros.nodes.base import Tick, UarmNode
from uarm_ros.nodes.params import ParamSpec, positive, rate_spec, trigger_spec
from uarm_ros.sensing import COUNTS_PER_REV, Encoder, EncoderConfig, EncoderError


class EncoderNode(UarmNode):
    """Counts in, joint states out."""

    NAME = "encoder"
    PARAMS = (
        rate_spec(1000.0),
        trigger_spec(),
        ParamSpec("cutoff_hz", EncoderConfig.cutoff_hz, "-3 dB frequency of the low-pass "
                  "filter on the differentiated angles", "Hz", read_only=True, check=positive),
        ParamSpec("counts_per_rev", COUNTS_PER_REV, "encoder counts per joint revolution "
                  "(HEDS 5540 x4 = 4096)", read_only=True, lo=1),
    )

    def setup(self) -> None:
        self.n: int | None = None
        self.encoder: Encoder | None = None
        self.config = EncoderConfig(self.p.counts_per_rev, self.p.cutoff_hz)
        self._origin_ns: int | None = None
        self._msg = JointState()
        self.published = 0
        self.counts = self.state_input(ENCODER_COUNTS, JointState, self._convert_counts, delay=0,
                                       trigger=True)
        self.joint_states = self.output(JOINT_STATES, JointState)

    def _convert_counts(self, msg: JointState) -> CountsArrays:
        n = self.n if self.n is not None else len(msg.name)
        if n < 1:
            raise MessageError("encoder counts: no joint named")
        counts = msg_to_counts(msg, n)
        if self.n is None:
            self.n = n
            self.encoder = Encoder(n, self.config)
        return counts

    def cycle(self, tick: Tick) -> None:
        c = self.counts
        if c.value is None or not c.fresh or self.encoder is None:
            return
        if self._origin_ns is None:
            self._origin_ns = c.stamp_ns
        try:
            q, qd = self.encoder.update(c.value.counts, (c.stamp_ns - self._origin_ns) * 1e-9)
        except EncoderError as exc:
            self.warn_once("encoder", f"encoder: {exc}")
            return
        tau = c.value.tau if c.value.tau is not None else np.zeros_like(q)
        self.joint_states.publish(joint_state_to_msg(q, qd, tau, c.stamp_ns, self._msg))
        self.published += 1

    def diagnostics(self) -> dict[str, Any]:
        return {"published": self.published, "refused_counts": self.counts.refused}
