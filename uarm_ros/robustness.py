"""Entry point: ``python -m uarm_ros.robustness [--example 4.1] [--laws vsc,pid] [--vary ...]``,
section 4.5's robustness study (see :mod:`uarm_ros.simulation.robustness_cli`). Imports no rclpy."""

import sys

from uarm_ros.simulation.robustness_cli import main

if __name__ == "__main__":
    sys.exit(main())
