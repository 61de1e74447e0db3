"""`python -m uarm_ros.markers`: the markers node (:mod:`uarm_ros.nodes.markers_node`): the
arm for RViz2/Foxglove on ``/uarm/markers`` and its tip on ``/uarm/tip_pose``.

Options: ``--config FILE``, ``--arm FILE``, ``--ros-args ...``
(:func:`uarm_ros.nodes.run.run_node`).
"""

from uarm_ros.nodes.run import run_node


def main() -> int:
    return run_node("markers")


if __name__ == "__main__":
    raise SystemExit(main())
