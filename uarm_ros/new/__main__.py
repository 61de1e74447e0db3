"""``python -m uarm_ros.new control-law NAME [--dir D]`` (or ``chain-element``,
``trajectory``): a package skeleton for a new control object (see :mod:`uarm_ros.new`)."""

import sys

from uarm_ros.new import main

if __name__ == "__main__":
    sys.exit(main())
