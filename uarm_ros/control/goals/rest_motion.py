"""The one rest-motion rule, on the joint roles: the motion once some of a motion's unlocked
passive joints are locked.

The passive joints still ``pending`` (unlocked, not yet at their targets) stay controlled,
with as many active joints as make n_a controlled coordinates (section 4.2 controls every
unlocked joint): ``prefer`` first when it has exactly that many (a sequence's AP joints),
else the active joints the motion already controlled, then the lowest-numbered ones. With
none pending this is the A motion of the active joints, every brake engaged: the motion
that holds the arm. Used by the point-to-point runner (the rest of a group of n_a > 1
passive joints), by follow goals and plan steps (lock, then hold).
"""

from __future__ import annotations

from collections.abc import Sequence

from uarm_ros.model import Motion


def rest_motion(motion: Motion, pending: Sequence[int],
                prefer: Sequence[int] | None = None) -> Motion:
    """The motion controlling the ``pending`` passive joints (0-based) of ``motion`` with
    enough active joints (module docstring)."""
    roles = motion.roles
    k = roles.n_a - len(pending)
    if prefer is not None and len(prefer) == k:
        extra = [int(j) for j in prefer]
    else:
        mine = [j for j in motion.controlled if j in roles.active]
        extra = (mine + [j for j in roles.active if j not in mine])[:k]
    return roles.motion(controlled=(*extra, *pending))
