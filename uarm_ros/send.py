"""`python -m uarm_ros.send`: see :mod:`uarm_ros.recording.send`."""

from uarm_ros.recording.send import main

if __name__ == "__main__":
    raise SystemExit(main())
