"""Seeing the arm: the scene of one instant (:mod:`.scene`, what the ``markers`` node
publishes and the animations draw), animations of a run (:mod:`.animation`) and the frames
of simulated runs (:mod:`.sources`). Pure Python: no ROS."""

from uarm_ros.visualization.animation import (
    DEFAULT_FPS,
    FORMATS,
    AnimationError,
    AnimationResult,
    Frames,
    find_ffmpeg,
    frame_times,
    render,
)
from uarm_ros.visualization.scene import (
    COLOURS,
    LOOK_COLOURS,
    JointLook,
    Scene,
    TipTrace,
    build_scene,
    joint_looks,
    phase_caption,
)

__all__ = ["COLOURS", "DEFAULT_FPS", "FORMATS", "LOOK_COLOURS", "AnimationError",
           "AnimationResult", "Frames", "JointLook", "Scene", "TipTrace", "build_scene",
           "find_ffmpeg", "frame_times", "joint_looks", "phase_caption", "render"]
