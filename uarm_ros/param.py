"""`python -m uarm_ros.param`: see :mod:`uarm_ros.introspection.param`."""

from uarm_ros.introspection.param import main

if __name__ == "__main__":
    raise SystemExit(main())
