"""`python -m uarm_ros.topic`: see :mod:`uarm_ros.introspection.topic`."""

from uarm_ros.introspection.topic import main

if __name__ == "__main__":
    raise SystemExit(main())
