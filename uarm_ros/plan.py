"""Entry point: ``python -m uarm_ros.plan --arm FILE --active 1 --from DEG,... --to DEG,...``."""

import sys

from uarm_ros.planning.cli import main

if __name__ == "__main__":
    sys.exit(main())
