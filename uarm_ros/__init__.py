"""uarm_ros: control of underactuated planar manipulators (Bergerman, CMU 1996).

The core (``model``, ``analysis``, ``control``, ``plant``, ``planning``,
``sequencing``) imports no ROS; ``nodes`` and the entry points wrap it in rclpy.
All quantities inside are SI units and radians; degrees appear only at the
user-facing edge (commands, CLI, config files) and are converted in
:mod:`uarm_ros.units`.
"""

__version__ = "0.1.0"
