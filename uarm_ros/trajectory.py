"""`python -m uarm_ros.trajectory`: the trajectory node (:mod:`uarm_ros.nodes.trajectory_node`).

Options: ``--config FILE``, ``--arm FILE``, ``--lockstep``, ``--ros-args ...``
(:func:`uarm_ros.nodes.run.run_node`).
"""

from uarm_ros.nodes.run import run_node


def main() -> int:
    return run_node("trajectory")


if __name__ == "__main__":
    raise SystemExit(main())
