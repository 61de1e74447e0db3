"""`python -m uarm_ros.controller`: the controller node (:mod:`uarm_ros.nodes.controller_node`).

Options: ``--config FILE``, ``--arm FILE``, ``--lockstep``, ``--ros-args ...``
(:func:`uarm_ros.nodes.run.run_node`).
"""

from uarm_ros.nodes.run import run_node


def main() -> int:
    return run_node("controller")


if __name__ == "__main__":
    raise SystemExit(main())
