"""Frames of the runs the simulator makes: a PTP run (:func:`ptp_frames`, for
``simulate --animate``) and a plan executed closed loop (:func:`plan_frames`, for
``plan --animate``). Bags have their own reader (:mod:`uarm_ros.recording.animate`).
Pure Python."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from uarm_ros.visualization.animation import (
    DEFAULT_FPS,
    DEFAULT_MAX_FRAMES,
    Frames,
    constant_rows,
    frame_times,
    latest_index,
    per_joint_brakes,
)
from uarm_ros.visualization.scene import phase_caption

if TYPE_CHECKING:
    from uarm_ros.simulation.plan_execution import PlanRun
    from uarm_ros.simulation.run import CartesianResult, SimulationResult


def ptp_frames(result: SimulationResult | CartesianResult, *, fps: float = DEFAULT_FPS,
               speed: float = 1.0, max_frames: int = DEFAULT_MAX_FRAMES) -> Frames:
    """The frames of a simulated run recorded with its trace: the true angles, the brakes as
    commanded and the phase of each cycle; a PTP run's set-point ``q_goal`` as the ghost (a
    Cartesian run has none: its reference is the tip's coordinate)."""
    from uarm_ros.simulation.run import SimulationResult

    tr = result.trace
    if tr is None:
        raise ValueError("the result has no trace: simulate with record=True to animate it")
    ft = frame_times(float(tr.t[0]), float(tr.t[-1]), fps, speed, max_frames)
    i = latest_index(tr.t, ft)
    n = result.arm.n
    if isinstance(result, SimulationResult):
        by_index = {ph.index: k for k, ph in enumerate(result.phases)}
        phase = np.array([by_index.get(int(p), -1) for p in tr.phase[i]], dtype=np.intp)
        captions = tuple(f"phase {k + 1}: " + phase_caption(ph.strategy, ph.controlled,
                                                             ph.locked)
                         for k, ph in enumerate(result.phases))
        ghost = constant_rows(result.q_goal, len(ft), n)
        seq = "{" + ",".join(str(j) for j in result.sequence_joints) + "}"
        what = f"sequence {seq}"
    else:
        names = ", ".join(result.motion.coordinate_names)
        phase = np.zeros(len(ft), dtype=np.intp)
        captions = (f"Cartesian control of the tip's {names} (section 4.7)",)
        ghost = constant_rows(None, len(ft), n)
        what = f"Cartesian {names}"
    return Frames(result.arm, result.roles, tr.t[i] - tr.t[0], tr.q[i],
                  per_joint_brakes(result.roles, tr.brakes[i]), ghost, phase, captions, (), fps,
                  speed, f"{result.arm.name} {result.roles.label()}, {what}, {result.plant} plant")


def plan_frames(run: PlanRun, *, fps: float = DEFAULT_FPS, speed: float = 1.0,
                max_frames: int = DEFAULT_MAX_FRAMES) -> Frames:
    """The frames of a plan executed closed loop: the true angles, the brakes as commanded,
    each step's planned end configuration as the ghost, the step's motion as the phase, the
    plan's obstacles."""
    ex, plan = run.execution, run.plan
    ft = frame_times(float(ex.t[0]), float(ex.t[-1]), fps, speed, max_frames)
    i = latest_index(ex.t, ft)
    step_of = ex.step_index[i]
    roles = plan.roles
    if run.records:
        bt = np.concatenate([r.t_start + (r.trace.t - r.trace.t[0]) for r in run.records])
        bv = np.vstack([per_joint_brakes(roles, r.trace.brakes) for r in run.records])
        brakes = bv[latest_index(bt, ft)]
    else:
        brakes = np.full((len(ft), roles.n), np.nan)
    ghost = np.array([run.steps[s].end_q for s in step_of]) if run.steps else \
        constant_rows(None, len(ft), roles.n)
    captions = tuple(f"step {k + 1}/{len(run.steps)}: " + phase_caption(
        st.strategy.value, st.motion.controlled_joints, st.motion.locked_joints)
        for k, st in enumerate(run.steps))
    letters = " ".join(plan.strategies) or "no motion"
    return Frames(plan.arm, roles, ex.t[i] - ex.t[0], ex.q[i], brakes, ghost,
                  step_of.astype(np.intp) if run.steps else np.full(len(ft), -1, np.intp),
                  captions, tuple(ob.polygon for ob in plan.obstacles.items), fps, speed,
                  f"{plan.arm.name} {roles.label()}: plan {letters}, {run.plant} plant")
