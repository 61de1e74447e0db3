"""The simulated UARM plant on MuJoCo (section 4.8): ``Plant.step(torque, brakes)``."""

from uarm_ros.plant.mjcf import MIN_INERTIA, arm_to_mjcf, build_model
from uarm_ros.plant.plant import (
    EventKind,
    Plant,
    PlantError,
    PlantEvent,
    PlantState,
    make_plant,
)
from uarm_ros.plant.plant_config import (
    ACTIVE_LIMIT_MODES,
    FB22_RATED_TORQUE,
    PASSIVE_LIMIT_MODES,
    PlantConfig,
    PlantConfigError,
)

__all__ = [
    "ACTIVE_LIMIT_MODES", "FB22_RATED_TORQUE", "MIN_INERTIA", "PASSIVE_LIMIT_MODES",
    "EventKind", "Plant", "PlantConfig", "PlantConfigError", "PlantError", "PlantEvent",
    "PlantState", "arm_to_mjcf", "build_model", "make_plant",
]
