"""What the controller and the sequencer nodes agree on, in pure Python: the motion of a
``move`` or a brake command and the Cartesian motion's unlocked joints (the gains table
they share is :class:`uarm_ros.control.gains.GainsTable`).

- :func:`move_motion`: ``move(j, ...)`` of an active joint is the A motion of the active
  joints (every brake engaged); of a passive joint the motion controlling it with the
  lowest-numbered n_a - 1 active joints (P for one actuator, AP otherwise), its brake
  released, every other brake engaged (section 4.2).
- :func:`brake_motion`: the motion after ``lock(...)`` / ``unlock(...)`` from the current
  one: the unlocked passive joints are controlled (section 4.2 controls every unlocked joint),
  completed by the lowest-numbered active joints.
- :func:`cartesian_motion`: section 4.7 needs exactly two free joints: the active ones and
  the lowest-numbered passive joints that make two, unless the goal names them.

Joints 0-based. Raises ValueError (JointRolesError) with the reason.
"""

from __future__ import annotations

from collections.abc import Sequence

from uarm_ros.control.cartesian import CartesianMotion
from uarm_ros.model import JointRoles, JointRolesError, Motion


def move_motion(roles: JointRoles, joint: int) -> Motion:
    """The motion of ``move(joint, ...)`` (module docstring)."""
    if not 0 <= joint < roles.n:
        raise JointRolesError(f"joint {joint + 1}: the arm has joints 1..{roles.n}")
    if joint in roles.active:
        return roles.motion(controlled=roles.active)
    others = tuple(roles.active[:roles.n_a - 1])
    return roles.motion(controlled=(joint, *others))


def brake_motion(roles: JointRoles, current: Motion, lock: Sequence[int] = (),
                 unlock: Sequence[int] = ()) -> Motion:
    """The motion once ``lock`` joints are braked and ``unlock`` ones released."""
    bad = [j + 1 for j in (*lock, *unlock) if j not in roles.passive]
    if bad:
        raise JointRolesError(f"joints {bad} have no brake; the passive joints are "
                              f"{roles.passive_joints}")
    unlocked = [j for j in current.unlocked if j not in lock]
    unlocked += [j for j in unlock if j not in unlocked]
    if len(unlocked) > roles.n_a:
        raise JointRolesError(
            f"unlocking {[j + 1 for j in unlocked]}: at most n_a = {roles.n_a} passive joint(s) "
            "may be unlocked at a time, each of them controlled (sections 3.1, 4.2)")
    extra = tuple(roles.active[:roles.n_a - len(unlocked)])
    return roles.motion(controlled=(*sorted(unlocked), *extra), unlocked=unlocked)


def cartesian_motion(roles: JointRoles, axis: str,
                     unlocked: Sequence[int] | None = None) -> CartesianMotion:
    """Section 4.7's motion of the tip coordinate ``axis`` (module docstring)."""
    if unlocked is None:
        need = max(0, 2 - roles.n_a)
        if len(roles.passive) < need:
            raise JointRolesError(f"Cartesian control needs {need} passive joint(s) to unlock; "
                                  f"the arm has {roles.passive_joints}")
        unlocked = roles.passive[:need]
    return CartesianMotion.make(roles, axis, tuple(unlocked))
