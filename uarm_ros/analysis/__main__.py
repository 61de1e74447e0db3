"""Entry point: ``python -m uarm_ros.analysis coupling|dexterity ...``."""

import sys

from uarm_ros.analysis.cli import main

sys.exit(main())
