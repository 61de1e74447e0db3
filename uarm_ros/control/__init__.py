"""Control of underactuated arms (chapter 4): strategies A/P/AP with feedback
linearisation, run-time control objects (VSC, PID, torque limiter), the brake limit
(what a cycle may ask of the engaged brakes), gains files,
trajectories, the optimal control sequence of the passive joints, Cartesian control, and the
goals every driver runs (:mod:`uarm_ros.control.goals`).

Pure Python: no ROS. SI units and radians inside; joints 0-based inside, 1-based in
every message and result a user reads.
"""

from uarm_ros.control.brake_limit import HOLD_SHARE, BrakeLimit
from uarm_ros.control.cartesian import CartesianController, CartesianMotion, CartesianOutput
from uarm_ros.control.errors import (
    ControlError,
    GainsError,
    NotInvertibleError,
    SequenceError,
    TorqueLimitError,
    TrajectoryError,
)
from uarm_ros.control.gains import GainSet, PIDGains, VSCGains, gains_from_dict, load_gains
from uarm_ros.control.goals import (
    GoalRunner,
    GoalState,
    PointToPoint,
    PTPCommand,
    PtpGoal,
    PTPStatus,
    RestCriterion,
)
from uarm_ros.control.joint_control import ControlOutput, JointController
from uarm_ros.control.laws import (
    ControlLaw,
    PIDController,
    TorqueLimiter,
    VariableStructureController,
    sat,
)
from uarm_ros.control.library import Chain, Library, LibraryError, Param
from uarm_ros.control.optimal_sequence import (
    ControlSequence,
    OptimalSequence,
    TransitionTree,
    TreeCounts,
    optimal_sequence,
    parse_sequence,
    phase_motions,
    transition_tree,
    tree_counts,
)
from uarm_ros.control.strategies import (
    DEFAULT_MAX_CONDITION,
    OpenLoop,
    StrategyPlan,
    check_motion,
    feedback_linearisation,
    joint_torques,
    open_loop,
)
from uarm_ros.control.trajectories import (
    CubicSplineTrajectory,
    LinearInterpolation,
    QuinticTrajectory,
    Reference,
    SetPoint,
    Sinusoid,
    Trajectory,
)

__all__ = [
    "Chain", "Library", "LibraryError", "Param",
    "GoalRunner", "GoalState", "PTPCommand", "PTPStatus", "PointToPoint", "PtpGoal",
    "RestCriterion",
    "CartesianController", "CartesianMotion", "CartesianOutput", "ControlSequence",
    "OptimalSequence", "TransitionTree", "TreeCounts", "optimal_sequence", "parse_sequence",
    "phase_motions", "transition_tree", "tree_counts",
    "BrakeLimit", "HOLD_SHARE",
    "DEFAULT_MAX_CONDITION", "ControlError", "ControlLaw", "ControlOutput",
    "CubicSplineTrajectory", "GainSet", "GainsError", "JointController", "LinearInterpolation",
    "NotInvertibleError", "OpenLoop", "PIDController", "PIDGains", "QuinticTrajectory",
    "Reference", "SequenceError", "SetPoint", "Sinusoid", "StrategyPlan", "TorqueLimitError",
    "TorqueLimiter", "Trajectory", "TrajectoryError", "VSCGains", "VariableStructureController",
    "check_motion", "feedback_linearisation", "gains_from_dict", "joint_torques", "load_gains",
    "open_loop", "sat",
]
