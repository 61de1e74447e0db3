"""QoS profiles of the graph (rclpy). Which topic uses which: :data:`uarm_msgs_py.names.TOPICS`.

Reasoning, once:

- State variables (joint states, actuation, references, coupling) are Chimera's state
  variable table: the latest value wins, so the history is keep-last 1 and volatile.
  They are RELIABLE rather than best-effort because (a) a reliable publisher is matched by
  both reliable and best-effort subscribers, so a user's plain
  ``create_subscription(JointState, "/uarm/joint_states", cb, 10)`` receives them, while a
  best-effort publisher silently matches no reliable subscriber; (b) in ``--lockstep`` the
  plant waits for each step's actuation, which a best-effort sample lost on the way would
  stall. With keep-last 1 a reliable writer never blocks: a newer sample replaces an
  unacknowledged older one, which is exactly "latest value wins".
- Subscribers that want every sample of a state topic (recorders, loggers) use
  :data:`STATE_LOG_QOS`: same contract, a deep reader-side queue.
- Commands are reliable, keep-all and volatile: none is replaced by a later one (a burst of
  500 on a keep-last 100 queue lost 33), and a restarted sequencer never replays commands
  sent before it started. Keep-all holds what a reader has not taken yet, up to Fast DDS's
  default resource limit of 5000 samples in flight. A sample published before a reader
  matched is not delivered to it (volatile): publishers wait for the sequencer's
  subscription to match, and republish what the sequencer has not acknowledged with the
  same client id (:mod:`uarm_msgs_py.status`; ``uarm_ros.send`` does both).
- Statuses are reliable, keep-last 1000 and transient-local: a reader that falls behind by
  less than 1000 events (a burst of 1000 commands answered in one cycle) loses none, and a
  monitor that joins late still sees the recent events. Transient-local publishers also
  match volatile subscribers, so a default subscription works.
- Latched topics (mode, robot description): reliable, keep-last 1, transient-local.
- ``/clock``: rclpy's time source subscribes best-effort, keep-last 1; the plant publishes
  reliable keep-last 1, which that subscription (and any other) matches.
- Lockstep (``--lockstep``): state topics are published transient-local
  (:data:`LOCKSTEP_STATE_QOS`; it matches every subscriber the volatile profile matches)
  and a node subscribes to the ones it waits for with :data:`LOCKSTEP_INPUT_QOS`
  (transient-local, a reader-side queue of 10): a subscription matched late, or a node
  restarted mid-run, gets the producer's latest sample at once, and a message of the next
  tick arriving before the node has taken the current one does not replace it.
  Acknowledgements (``/lockstep/done``) are reliable and transient-local (``LOCKSTEP_QOS``):
  one sent before the master's subscription matched still arrives.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from uarm_msgs_py.names import topic

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""State variables: the latest value wins."""

STATE_LOG_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
"""Subscribing to a state topic when every sample matters (recorders)."""

COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""Commands: none lost, none replayed (keep-all)."""

STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Statuses: none lost; late joiners see the last 1000."""

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A slowly changing state a late joiner needs at once."""

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""``/clock`` publisher (matched by rclpy's best-effort time source)."""

LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Lockstep acknowledgements: none lost, delivered even when sent before matching."""

LOCKSTEP_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Publishing a state topic in lockstep: the latest value wins and a late reader gets it."""

LOCKSTEP_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Subscribing to a state topic a node waits for in lockstep."""

PROFILES: dict[str, QoSProfile] = {
    "state": STATE_QOS, "command": COMMAND_QOS, "status": STATUS_QOS,
    "latched": LATCHED_QOS, "clock": CLOCK_QOS, "lockstep": LOCKSTEP_QOS,
}


def qos_for(name: str) -> QoSProfile:
    """The QoS profile of a topic of the graph (publishers and ordinary subscribers)."""
    return PROFILES[topic(name).qos]
