"""The lockstep protocol as plain classes (pure Python, no ROS): deterministic runs of the
graph on simulated time, faster than real time (``--lockstep``).

- :mod:`uarm_ros.lockstep.protocol`: the messages (:class:`Join`, :class:`Epoch`,
  :class:`Done`), the rules (:class:`Schedule`) and the protocol's description;
- :mod:`uarm_ros.lockstep.member`: :class:`LockstepMember`, every node but the plant;
- :mod:`uarm_ros.lockstep.master`: :class:`LockstepMaster`, the plant.

Both are driven by callbacks and answer through a port (a small Protocol the node's
adapter implements: ``uarm_ros.nodes.drivers``), so tests run them tick by tick without ROS.
"""

from uarm_ros.lockstep.master import LockstepMaster, MasterPort
from uarm_ros.lockstep.member import LockstepMember, MemberPort, TickBuffer
from uarm_ros.lockstep.protocol import (
    MASTER,
    Done,
    Epoch,
    Join,
    Member,
    Schedule,
    delay0_cycle,
    first_due,
    period_of,
)

__all__ = ["MASTER", "Done", "Epoch", "Join", "LockstepMaster", "LockstepMember", "MasterPort",
           "Member", "MemberPort", "Schedule", "TickBuffer", "delay0_cycle", "first_due",
           "period_of"]
