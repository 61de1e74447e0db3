"""Simulation of whole motions on the simulated plant (Appendix B's simulator): the loop
(:mod:`.run`), Figure 4.5's plot (:mod:`.plot`), rosbag2 output (:mod:`.bag`, rosbags only)
and the ``python -m uarm_ros.simulate`` CLI (:mod:`.cli`). Pure Python: no ROS.
"""

from uarm_ros.simulation.run import (
    SETTLE_TIME,
    CartesianResult,
    PhaseInfo,
    SimulationError,
    SimulationResult,
    Trace,
    plant_config,
    simulate_cartesian,
    simulate_ptp,
)

__all__ = ["SETTLE_TIME", "CartesianResult", "PhaseInfo", "SimulationError", "SimulationResult",
           "Trace", "plant_config", "simulate_cartesian", "simulate_ptp"]
