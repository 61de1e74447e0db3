"""Sequencing: the high-level command language and its executor (section 4.8.2).

"A text-based command-parser and a separate thread which executes these commands and
checks their status at a fixed cycle rate"; commands "resemble function calls in the
C-language" and are "grouped recursively into lists of commands that are to be executed
either sequentially or in parallel". Pure Python: no ROS. The sequencer node implements
:class:`Robot` on top of the graph and feeds :class:`Executor`.

- :mod:`.limits`: the stated limits of a command text, checked before parsing work grows.
- :mod:`.syntax`: the grammar (a recursive-descent parser) and the syntax tree.
- :mod:`.validate`: the commands, their arguments, units and checks against the arm
  (:class:`ArmSpec`); :func:`compile_command`; the parallel-conflict rule (:func:`claims`).
- :mod:`.definitions`: the user's composite commands (``define pick(x) = seq(...)``),
  expanded into the language's own commands before validation.
- :mod:`.commands`: validated commands (SI units, radians, 0-based joints).
- :mod:`.tasks`: py_trees-style behaviours, sequence and parallel composites.
- :mod:`.robot`: the :class:`Robot` Protocol the executor drives.
- :mod:`.executor`: the queue, abort, and the status events.
"""

from uarm_ros.sequencing.commands import (
    Abort,
    Cartesian,
    Command,
    GainValue,
    Lock,
    Move,
    Par,
    Plan,
    Ptp,
    PtpXy,
    Reset,
    Seq,
    SetController,
    SetGains,
    SetTrajectory,
    Unlock,
    Wait,
)
from uarm_ros.sequencing.errors import CommandError, RobotError
from uarm_ros.sequencing.executor import Executor
from uarm_ros.sequencing.robot import MotionHandle, MotionState, MotionStatus, Robot
from uarm_ros.sequencing.syntax import Span, parse
from uarm_ros.sequencing.tasks import Behaviour, Status, build_tree
from uarm_ros.sequencing.validate import BUILDERS, ArmSpec, Claims, claims, compile_command

__all__ = [
    "BUILDERS", "Abort", "ArmSpec", "Behaviour", "Cartesian", "Claims", "Command",
    "CommandError", "Executor", "GainValue", "Lock", "MotionHandle", "MotionState",
    "MotionStatus", "Move", "Par", "Plan", "Ptp", "PtpXy", "Reset", "Robot", "RobotError", "Seq",
    "SetController", "SetGains", "SetTrajectory", "Span", "Status", "Unlock", "Wait",
    "build_tree", "claims", "compile_command", "parse",
]
