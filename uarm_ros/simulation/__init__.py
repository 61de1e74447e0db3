"""Simulation of whole motions on the simulated plant (Appendix B's simulator): the loop
(:mod:`.run`), the closed-loop execution of chapter 5's plans (:mod:`.plan_execution`),
Figure 4.5's plot (:mod:`.plot`), rosbag2 output (:mod:`.bag`, rosbags only), the
``python -m uarm_ros.simulate`` CLI (:mod:`.cli`) and section 4.5's robustness study, a Monte
Carlo over du (:mod:`.robustness`, ``python -m uarm_ros.robustness``). Pure Python: no ROS.
"""

from uarm_ros.simulation.plan_execution import (
    DEFAULT_PLAN_GAINS,
    ClosedLoopRunner,
    PlanRun,
    PlanTimings,
    StepEvent,
    StepEventKind,
    StepRecord,
    simulate_plan,
)
from uarm_ros.simulation.run import (
    CartesianResult,
    PhaseInfo,
    SimulationError,
    SimulationResult,
    Trace,
    criterion_for,
    plant_config,
    simulate_cartesian,
    simulate_ptp,
)

__all__ = ["DEFAULT_PLAN_GAINS", "CartesianResult", "ClosedLoopRunner", "PhaseInfo", "PlanRun",
           "PlanTimings", "SimulationError", "SimulationResult", "StepEvent", "StepEventKind",
           "StepRecord", "Trace", "criterion_for", "plant_config", "simulate_cartesian",
           "simulate_plan", "simulate_ptp"]
