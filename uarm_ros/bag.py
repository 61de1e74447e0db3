"""`python -m uarm_ros.bag`: see :mod:`uarm_ros.recording.bagtool`."""

from uarm_ros.recording.bagtool import main

if __name__ == "__main__":
    raise SystemExit(main())
