"""`python -m uarm_ros.plant`: the plant node (:mod:`uarm_ros.nodes.plant_node`).

``uarm_ros.plant`` is the simulation core (no ROS); only this entry point starts the node.
Options: ``--config FILE``, ``--arm FILE``, ``--lockstep``, ``--ros-args ...``
(:func:`uarm_ros.nodes.run.run_node`).
"""

from uarm_ros.nodes.run import run_node


def main() -> int:
    return run_node("plant")


if __name__ == "__main__":
    raise SystemExit(main())
