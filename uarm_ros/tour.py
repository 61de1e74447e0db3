"""Entry point: ``python -m uarm_ros.tour TOUR.yaml --arm FILE --active 1`` (Example 4.4; see
:mod:`uarm_ros.simulation.tour_cli`). Imports no rclpy."""

import sys

from uarm_ros.simulation.tour_cli import main

if __name__ == "__main__":
    sys.exit(main())
