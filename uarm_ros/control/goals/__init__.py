"""Goals: what the controller does, as core objects with a lifecycle, and the one runner
every driver (the simulation loop, plan execution, the controller node) calls each cycle.

Lifecycle (py_trees behaviours, ros2_control controllers): ``initialise`` at the goal's first
cycle from the measured state (it may reject the goal before anything moves), ``update``
every control cycle (the command; the goal judges itself), ``terminate`` with its verdict or
the reason it was stopped (:mod:`uarm_ros.control.goals.base`).

- :class:`PtpGoal` (:mod:`.ptp`): the sequential point-to-point runner
  (:class:`PointToPoint`, :mod:`.sequential`) plus its settle window, verdict and timeout;
  :meth:`PtpGoal.from_steps` the same from a list of steps (one follow goal each).
- :class:`FollowGoal` (:mod:`.follow`): a motion tracking a reference (its own, or a
  published one: :class:`ExternalReference`), then lock, hold, rest.
- :class:`CartesianGoal` (:mod:`.cartesian`): a tip coordinate (section 4.7).
- :class:`RestGoal`, :class:`SafeGoal` (:mod:`.hold`): between goals.
- :class:`GoalRunner` (:mod:`.runner`): holds the current goal, replaces it, checks the
  staleness of the measurements, the power range and the brakes' slips, and turns failures
  into the hold or the safe state.
- One rest criterion (:class:`RestCriterion`, :class:`Settle`, :mod:`.criterion`), one
  rest-motion rule (:func:`rest_motion`), one slip monitor (:class:`SlipMonitor`).

Verdicts (:class:`GoalState`): a goal succeeds only when every joint is within its band and
the arm at rest when it is judged; a joint that reached and then left its band makes it
``settled_outside``. Pure Python: no ROS.
"""

from uarm_ros.control.goals.base import Goal, GoalCommand, GoalContext
from uarm_ros.control.goals.cartesian import CartesianGoal
from uarm_ros.control.goals.criterion import (
    DEFAULT_LOCK_TOL,
    ENCODER_COUNTS,
    REST_VELOCITY,
    RestCriterion,
    Settle,
)
from uarm_ros.control.goals.events import (
    EventKind,
    Failure,
    FinalErrors,
    GoalEvent,
    GoalRejected,
    GoalResult,
    GoalState,
)
from uarm_ros.control.goals.external import ExternalReference
from uarm_ros.control.goals.follow import FollowGoal, ReferenceSource, TrajectoryReference
from uarm_ros.control.goals.hold import RestGoal, SafeGoal
from uarm_ros.control.goals.ptp import PtpGoal, StepsGoal
from uarm_ros.control.goals.rest_motion import rest_motion
from uarm_ros.control.goals.runner import GoalRunner
from uarm_ros.control.goals.sequential import (
    PointToPoint,
    PTPCommand,
    PTPStatus,
    setpoint_profile,
    wrap_angles,
)
from uarm_ros.control.goals.slips import DEFAULT_SLIP_THRESHOLD, SlipMonitor

__all__ = [
    "DEFAULT_LOCK_TOL", "DEFAULT_SLIP_THRESHOLD", "ENCODER_COUNTS", "REST_VELOCITY",
    "CartesianGoal", "EventKind", "ExternalReference", "Failure", "FinalErrors", "FollowGoal",
    "Goal", "GoalCommand", "GoalContext", "GoalEvent", "GoalRejected", "GoalResult",
    "GoalRunner", "GoalState", "RestGoal", "PTPCommand", "PTPStatus", "PointToPoint", "PtpGoal",
    "ReferenceSource", "RestCriterion", "SafeGoal", "Settle", "SlipMonitor", "StepsGoal",
    "TrajectoryReference", "rest_motion", "setpoint_profile", "wrap_angles",
]
