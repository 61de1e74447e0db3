"""Entry point: ``python -m uarm_ros.simulate --arm FILE --active 1 --from DEG,... --to DEG,...``
(see :mod:`uarm_ros.simulation.cli`). Imports no rclpy."""

import sys

from uarm_ros.simulation.cli import main

if __name__ == "__main__":
    sys.exit(main())
