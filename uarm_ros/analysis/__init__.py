"""Design analyses of underactuated arms: dexterity (ch. 2), dynamic coupling (ch. 3) and
controllability (section 4.4). ``python -m uarm_ros.analysis --help`` is the CLI."""
