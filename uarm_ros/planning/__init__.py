"""Motion planning in the constrained configuration space among obstacles (chapter 5).

Sensitivity S (5.1)/(5.3) and the map of Figure 5.1; the velocity gain G_rc and the
A, P and AP surfaces of (5.4); polygon obstacles and the C-space bitmap (Figure 5.4);
a planner with the fewest switches (section 5.3); execution steps and the check of
an executed path. Everything in SI units and radians; joints 0-based.
"""

from uarm_ros.planning.errors import (
    NoPathError,
    ObstacleConfigError,
    PlanningAssumptionError,
    PlanningError,
    SingularGainError,
)
from uarm_ros.planning.execution import (
    DeviationReport,
    Execution,
    ExecutionStep,
    StepAborted,
    StepRunner,
    check_path,
    execute,
    execution_steps,
    ideal_runner,
)
from uarm_ros.planning.obstacles import (
    Contact,
    CSpaceMap,
    Obstacle,
    Obstacles,
    collisions_at,
    configurations_collide,
    cspace_obstacles,
    link_clearance,
    load_obstacles,
    obstacles_from_dict,
)
from uarm_ros.planning.planner import Plan, PlanStats, Segment, all_motions, plan_path
from uarm_ros.planning.sensitivity import (
    MotionSamples,
    PMotionSimulator,
    SensitivityMap,
    fastest_speed,
    kinetic_energy_sensitivity,
    max_sensitivity,
    sensitivity_many,
    sensitivity_map,
    simulate_ideal_p_motion,
)
from uarm_ros.planning.surfaces import (
    SurfacePath,
    require_gravity_free,
    surface_curve,
    surface_path,
    velocity_gain,
)

__all__ = [
    "CSpaceMap", "Contact", "DeviationReport", "Execution", "ExecutionStep", "MotionSamples",
    "NoPathError", "Obstacle", "ObstacleConfigError", "Obstacles", "PMotionSimulator", "Plan",
    "PlanStats", "PlanningAssumptionError", "PlanningError", "Segment", "SensitivityMap",
    "SingularGainError", "StepAborted", "StepRunner", "SurfacePath", "all_motions", "check_path",
    "collisions_at", "configurations_collide", "cspace_obstacles", "execute", "execution_steps",
    "fastest_speed", "ideal_runner", "kinetic_energy_sensitivity", "link_clearance",
    "load_obstacles",
    "max_sensitivity", "obstacles_from_dict", "plan_path", "require_gravity_free",
    "sensitivity_many", "sensitivity_map", "simulate_ideal_p_motion", "surface_curve",
    "surface_path", "velocity_gain",
]
