"""A guarded point-to-point motion on the simulated plant (issue 9): the guard of
:mod:`uarm_ros.control.guard` decides before anything moves, then the control sequence it
chose runs through :func:`~uarm_ros.simulation.simulate_ptp`, or its plan's steps through
:func:`~uarm_ros.simulation.simulate_plan`; a refusal runs nothing (no plant is stepped).

The guard predicts on the controller's model (the nominal arm, or ``arm.scaled(du)``) with
the friction the plant adds to it (:func:`plant_friction`: the motor's and the bearings'
assumed values of the plant file, none on the "ideal" plant), so its prediction of the
uncontrolled joints' drift is that of the plant's own assumptions; and it keeps the joints
inside the limits the plant enforces (:func:`guarded_limits`: on the "uarm" plant joint 1's
power range and the limiters of joints 2 and 3; on the "ideal" plant, the text's simulator,
none: Example 4.3's {2,3,1} turns joint 1 to -140 deg there, as the text's run did).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from uarm_ros.control.gains import GainSet
from uarm_ros.control.goals import RestCriterion
from uarm_ros.control.guard import GuardedPtp, GuardMargins, MotionRefused, guarded_ptp
from uarm_ros.control.optimal_sequence import ControlSequence
from uarm_ros.model import Arm, JointRoles
from uarm_ros.model.arm import Friction
from uarm_ros.planning.obstacles import Obstacles
from uarm_ros.plant import PlantConfig
from uarm_ros.plant.mjcf import base_friction
from uarm_ros.simulation.plan_execution import PlanRun, simulate_plan
from uarm_ros.simulation.run import (
    Progress,
    SimulationResult,
    _du,
    criterion_for,
    plant_brake_torque,
    plant_config,
    simulate_ptp,
)


def guarded_limits(arm: Arm, roles: JointRoles, plant: str | PlantConfig) -> Arm:
    """``arm`` with the limits the plant enforces: an active joint's when it cuts the power or
    has a limiter there, a passive joint's when it has limiters ("ideal": none)."""
    cfg = PlantConfig.preset(plant) if isinstance(plant, str) else plant
    if arm.limits is None:
        return arm
    keep = [(cfg.active_limit if j in roles.active else cfg.passive_limit) != "none"
            for j in range(arm.n)]
    return arm.replace(limits=tuple(lim if k else None
                                    for lim, k in zip(arm.limits, keep, strict=True)))


def plant_torque_limit(plant: str | PlantConfig) -> float | None:
    """The most torque the plant's actuators give (N m: gear x stall torque), or None when
    unlimited (the "ideal" plant): what the guard's rollouts clip to."""
    cfg = PlantConfig.preset(plant) if isinstance(plant, str) else plant
    return cfg.torque_limit if math.isfinite(cfg.torque_limit) else None


def plant_friction(arm: Arm, roles: JointRoles, plant: str | PlantConfig) -> Friction | None:
    """The friction the plant adds to the arm's own (motor at the active joints, bearings at
    the passive ones), or None when it adds none (the "ideal" plant)."""
    cfg = PlantConfig.preset(plant) if isinstance(plant, str) else plant
    coulomb, viscous = base_friction(arm.replace(friction=None), roles, cfg)
    f = Friction(viscous=tuple(viscous), coulomb=tuple(coulomb))
    return None if f.is_zero else f


@dataclass(frozen=True, eq=False)
class GuardedRun:
    """A guarded PTP run: ``guarded`` the guard's choice (None when refused: ``refused``), and
    the run of that choice: ``ptp`` (a sequence) or ``plan`` (a plan's steps; ``goal_tol`` its
    rest tolerance, plus half a count with encoders)."""

    guarded: GuardedPtp | None
    refused: MotionRefused | None
    ptp: SimulationResult | None = None
    plan: PlanRun | None = None
    goal_tol: float = math.nan      # rad: a plan's final true error must be within this

    @property
    def kind(self) -> Literal["refused", "sequence", "plan"]:
        return "refused" if self.guarded is None else self.guarded.kind

    @property
    def reached(self) -> bool:
        """The arm reached the goal: every joint (a sequence); or the plan completed without a
        slip, a collision or a limit, every final error within ``goal_tol`` (a plan: its
        deviation from the frictionless surfaces is the drift the guard predicted, not a
        failure)."""
        if self.ptp is not None:
            return self.ptp.done and self.ptp.error is None and not self.ptp.slipped
        if self.plan is not None:
            p = self.plan
            return (p.completed and not p.slips and p.report.collision_free
                    and bool(np.all(np.abs(p.report.final_error) <= self.goal_tol)))
        return False

    @property
    def message(self) -> str:
        if self.refused is not None:
            return f"refused before moving: {self.refused.reason}"
        assert self.guarded is not None
        return self.guarded.message

    def to_json_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"guard": self.kind, "guard_message": self.message}
        if self.ptp is not None:
            out.update(self.ptp.to_json_dict())
        if self.plan is not None:
            out["plan"] = self.plan.plan.to_json()
            out["executed"] = self.plan.to_json_dict()
        if self.refused is not None and self.refused.via is not None:
            out["via_deg"] = [round(math.degrees(v), 3) for v in self.refused.via]
        return out


def simulate_guarded_ptp(arm: Arm, roles: JointRoles, q0: ArrayLike, q_goal: ArrayLike,
                         gains: GainSet, *,
                         sequence: str | Sequence[int] | ControlSequence = "auto",
                         du: float | Sequence[float] = 1.0,
                         plant: str | PlantConfig = "ideal",
                         sensor: Literal["true", "encoder"] = "true",
                         criterion: RestCriterion | None = None,
                         margins: GuardMargins | None = None,
                         obstacles: Obstacles | None = None,
                         ap_active: Sequence[int] | None = None, dt: float = 1e-3,
                         max_time: float = 60.0, record: bool = False,
                         progress: Progress | None = None, brake_limit: bool = True,
                         **ptp_options: Any) -> GuardedRun:
    """Guard, then run (module docstring). ``ptp_options`` go to :func:`simulate_ptp`
    (settle, on_slip, wrap, ...). A plan runs with the same gains, plant, sensor and
    ``brake_limit`` (the controller's, :func:`~uarm_ros.simulation.run.brake_limit_for`), its
    rest tolerance at least the lock criterion's."""
    d = _du(du)
    est = arm if d == (1.0, 1.0, 1.0, 1.0) else arm.scaled(d)
    q0_ = np.asarray(q0, dtype=float)
    try:
        g = guarded_ptp(guarded_limits(est, roles, plant), roles, q0_, q_goal, gains,
                        sequence=sequence, criterion=criterion,
                        margins=margins, obstacles=obstacles,
                        friction=plant_friction(arm, roles, plant), ap_active=ap_active,
                        torque_limit=plant_torque_limit(plant),
                        brake_torque=plant_brake_torque(plant))
    except MotionRefused as exc:
        return GuardedRun(None, exc)
    if g.kind == "sequence":
        assert g.sequence is not None
        r = simulate_ptp(arm, roles, q0_, q_goal, gains, sequence=g.sequence, du=d, plant=plant,
                         sensor=sensor, criterion=criterion, dt=dt, max_time=max_time,
                         ap_active=ap_active, record=record, progress=progress,
                         brake_limit=brake_limit, **ptp_options)
        return GuardedRun(g, None, ptp=r)
    assert g.plan is not None
    cfg = plant_config(plant, dt)
    rest = criterion if criterion is not None else criterion_for(cfg, sensor)
    run = simulate_plan(arm, roles, g.plan, cfg, sensor, gains=gains, steps=g.steps,
                        obstacles=obstacles, du=d, criterion=rest, dt=dt,
                        brake_limit=brake_limit)
    quantum = math.pi / cfg.counts_per_rev if sensor == "encoder" else 0.0
    return GuardedRun(g, None, plan=run, goal_tol=rest.band + quantum)


__all__ = ["GuardedRun", "guarded_limits", "plant_brake_torque", "plant_friction",
           "plant_torque_limit", "simulate_guarded_ptp"]
