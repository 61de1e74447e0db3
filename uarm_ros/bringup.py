"""`python -m uarm_ros.bringup`: the whole graph (:mod:`uarm_ros.nodes.bringup`)."""

from uarm_ros.nodes.bringup import main

if __name__ == "__main__":
    raise SystemExit(main())
