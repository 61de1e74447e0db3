"""`python -m uarm_ros.record`: see :mod:`uarm_ros.recording.recorder`."""

from uarm_ros.recording.recorder import main

if __name__ == "__main__":
    raise SystemExit(main())
