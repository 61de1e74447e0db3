"""The MuJoCo model (MJCF) of an :class:`~uarm_ros.model.Arm`: the plant's own engine.

Built from the arm's description only (links, masses, inertias, lengths, gravity), never
from the Pinocchio model, so that the two engines check each other (tests/plant). Same
conventions as the model: joint i sits at the tip of link i-1, a hinge about +z, q = 0
stretches the arm along +x, gravity along -y, SI units, radians.

Each body's frame is placed at its link's centre of mass, with the joint ``pos`` at
``(-com, -com_lateral)`` in it. (With the frame at the joint and ``<inertial pos="com">``, MuJoCo's
compiler treats a centre of mass closer than ~1e-6 m to the joint as coincident with it
(``body_sameframe``) and M differs from the model's by m l com, 1e-8 in the tests.)

Per joint (see :class:`~uarm_ros.plant.plant_config.PlantConfig`):

- ``damping`` = the arm's viscous friction (+ ``motor_viscous`` on active joints);
- ``frictionloss`` (MuJoCo's Coulomb friction) = the arm's Coulomb friction
  (+ ``motor_coulomb`` on active joints, + ``bearing_friction`` on passive joints: their
  brakes start released; :class:`~uarm_ros.plant.Plant` raises it to ``brake_torque`` when a
  brake engages);
- ``solreffriction``/``solimpfriction`` = ``friction_solref``/``friction_solimp``: nearly
  hard friction rows, made exact by the no-slip pass (``noslip_iterations``);
- ``armature`` = ``motor_armature`` on active joints;
- joint ranges (``limited="true"``, stiff ``solreflimit``/``solimplimit``) where the arm has
  limits and the joint's limit mode is "stop".

Active joints get a ``motor`` actuator with ``gear`` = the gear ratio: its control is the
motor-shaft torque, the joint receives gear x control.

MuJoCo refuses a body with zero rotational inertia, so a link whose inertia is 0 (a point
mass) is given ``MIN_INERTIA`` = 1e-12 kg m^2, far below anything the tests resolve.
"""

from __future__ import annotations

import mujoco

from uarm_ros.model import Arm, JointRoles
from uarm_ros.plant.plant_config import PlantConfig

MIN_INERTIA = 1e-12
"""kg m^2: the inertia given to a link described as a point mass (MuJoCo needs > 0)."""


def _f(x: float) -> str:
    """A float as MJCF text without losing a digit."""
    return repr(float(x))


def _vec(values: tuple[float, ...]) -> str:
    return " ".join(_f(v) for v in values)


def stop_joints(arm: Arm, roles: JointRoles, config: PlantConfig) -> tuple[int, ...]:
    """0-based joints that have a mechanical limiter (a MuJoCo joint range)."""
    if arm.limits is None:
        return ()
    out = []
    for j in range(arm.n):
        mode = config.active_limit if j in roles.active else config.passive_limit
        if mode == "stop" and arm.limits[j] is not None:
            out.append(j)
    return tuple(out)


def power_cut_joints(arm: Arm, roles: JointRoles, config: PlantConfig) -> tuple[int, ...]:
    """0-based active joints whose motor power is cut outside the arm's limits."""
    if arm.limits is None or config.active_limit != "power_cut":
        return ()
    return tuple(j for j in roles.active if arm.limits[j] is not None)


def base_friction(arm: Arm, roles: JointRoles, config: PlantConfig) -> tuple[list[float],
                                                                            list[float]]:
    """(Coulomb N m, viscous N m s/rad) per joint with every brake released."""
    assert arm.friction is not None
    coulomb = list(arm.friction.coulomb)
    viscous = list(arm.friction.viscous)
    for j in range(arm.n):
        if j in roles.active:
            coulomb[j] += config.motor_coulomb
            viscous[j] += config.motor_viscous
        else:
            coulomb[j] += config.bearing_friction
    return coulomb, viscous


def arm_to_mjcf(arm: Arm, roles: JointRoles, config: PlantConfig) -> str:
    """The MJCF text of the plant: the arm, its actuators, friction, limiters and options."""
    if roles.n != arm.n:
        raise ValueError(f"roles are for {roles.n} joints, the arm has {arm.n}")
    coulomb, viscous = base_friction(arm, roles, config)
    stops = set(stop_joints(arm, roles, config))
    bodies = []
    for j, link in enumerate(arm.links):
        # body frame at the link's centre of mass (see the module docstring), joint behind it
        prev = arm.links[j - 1] if j > 0 else None
        to_joint = (0.0, 0.0) if prev is None else (prev.length - prev.com, -prev.com_lateral)
        inertia = max(link.inertia, MIN_INERTIA)
        joint = (f'<joint name="joint{j + 1}" type="hinge" axis="0 0 1"'
                 f' pos="{_f(-link.com)} {_f(-link.com_lateral)} 0"'
                 f' damping="{_f(viscous[j])}" frictionloss="{_f(coulomb[j])}"'
                 f' solreffriction="{_vec(config.friction_solref)}"'
                 f' solimpfriction="{_vec(config.friction_solimp)}"')
        if j in roles.active and config.motor_armature > 0:
            joint += f' armature="{_f(config.motor_armature)}"'
        if j in stops:
            assert arm.limits is not None and arm.limits[j] is not None
            lo, hi = arm.limits[j]  # type: ignore[misc]
            joint += (f' limited="true" range="{_f(lo)} {_f(hi)}"'
                      f' solreflimit="{_vec(config.stop_solref)}"'
                      f' solimplimit="{_vec(config.stop_solimp)}"')
        else:
            joint += ' limited="false"'
        joint += "/>"
        bodies.append(
            f'<body name="link{j + 1}" pos="{_f(to_joint[0] + link.com)} '
            f'{_f(to_joint[1] + link.com_lateral)} 0">'
            f"{joint}"
            f'<inertial pos="0 0 0" mass="{_f(link.mass)}"'
            f' diaginertia="{_f(inertia)} {_f(inertia)} {_f(inertia)}"/>'
            # drawing only: no mass (the inertial above rules), no contacts
            f'<geom type="capsule" fromto="{_f(-link.com)} {_f(-link.com_lateral)} 0 '
            f'{_f(link.length - link.com)} {_f(-link.com_lateral)} 0"'
            f' size="0.01" contype="0" conaffinity="0" mass="0"/>'
        )
    chain = "".join(bodies) + "</body>" * arm.n
    motors = "".join(
        f'<motor name="motor{j + 1}" joint="joint{j + 1}" gear="{_f(config.gear_ratio)}"'
        f' ctrllimited="false"/>'
        for j in roles.active
    )
    return (
        f'<mujoco model="{arm.name}">'
        '<compiler angle="radian" inertiafromgeom="false" autolimits="false"/>'
        f'<option timestep="{_f(config.dt)}" integrator="RK4" gravity="0 {_f(-arm.gravity)} 0"'
        f' iterations="{config.solver_iterations}" tolerance="{_f(config.solver_tolerance)}"'
        f' noslip_iterations="{config.noslip_iterations}"'
        f' noslip_tolerance="{_f(config.noslip_tolerance)}">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{chain}</worldbody>"
        f"<actuator>{motors}</actuator>"
        "</mujoco>"
    )


def build_model(arm: Arm, roles: JointRoles, config: PlantConfig) -> mujoco.MjModel:
    """``mujoco.MjModel`` of :func:`arm_to_mjcf`."""
    return mujoco.MjModel.from_xml_string(arm_to_mjcf(arm, roles, config))
