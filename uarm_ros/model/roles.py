"""Joint roles and the partitions of the dynamic equations (1.1)-(1.2), (3.3)-(3.7).

Inside, joint indices are 0-based tuples; users name joints 1-based (as the
text does) through :meth:`JointRoles.parse` and read them back through
:meth:`JointRoles.label` and the ``*_joints`` properties.

The sets of one instant of a motion: active ``a`` (I_a), passive ``p`` (I_p),
unlocked ``u`` (I_u) and locked ``l`` (I_l) passive joints, controlled ``c``
(q_c, n_a of them) and remaining ``r`` (q_r: the active and unlocked joints
not controlled). Locked joints are eliminated as after (3.4): their row is
dropped (their brake absorbs it) and their column multiplies qdd_l = 0.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from uarm_ros.model.errors import JointRolesError

Array = NDArray[np.float64]
Index = tuple[int, ...]


class Strategy(StrEnum):
    """The control strategies of section 4.2 (Table 4.1)."""

    A = "A"    # only active joints controlled, every passive joint locked (4.2)
    P = "P"    # only passive (unlocked) joints controlled (4.4)
    AP = "AP"  # unlocked passive joints plus some active joints controlled (4.5)


def _one_based(idx: Index) -> list[int]:
    return [i + 1 for i in idx]


@dataclass(frozen=True)
class JointRoles:
    """Which joints have motors (active) and which only brakes (passive)."""

    n: int
    active: Index

    def __post_init__(self) -> None:
        active = tuple(sorted(int(i) for i in self.active))
        object.__setattr__(self, "active", active)
        if self.n < 2:
            raise JointRolesError(f"an arm has at least 2 joints, got n={self.n}")
        if len(set(active)) != len(active):
            raise JointRolesError(f"active joints {_one_based(active)} list a joint twice")
        if not active:
            raise JointRolesError("at least one joint must be active")
        if any(not 0 <= i < self.n for i in active):
            raise JointRolesError(
                f"active joints {_one_based(active)}: joints are numbered 1..{self.n}"
            )

    @classmethod
    def parse(cls, spec: str | Sequence[int], n: int | None = None) -> JointRoles:
        """From an Appendix B configuration string (``"3PAP"``, ``"2AP"``) or a list of
        1-based active joint numbers (with ``n``)."""
        if isinstance(spec, str):
            m = re.fullmatch(r"\s*(\d+)([AaPp]+)\s*", spec)
            if m:
                count, letters = int(m.group(1)), m.group(2).upper()
                if count != len(letters):
                    raise JointRolesError(
                        f"configuration {spec!r}: {count} links but {len(letters)} letters A/P"
                    )
                if n is not None and n != count:
                    raise JointRolesError(f"configuration {spec!r} is for {count} links, arm has {n}")
                return cls(count, tuple(i for i, ch in enumerate(letters) if ch == "A"))
            if n is None:
                raise JointRolesError(
                    f"{spec!r}: expected a configuration such as '3PAP' or '2AP' (Appendix B)"
                )
            try:
                numbers = [int(x) for x in spec.split(",") if x.strip()]
            except ValueError:
                raise JointRolesError(
                    f"{spec!r}: expected a configuration such as '3PAP' or active joints '1,3'"
                ) from None
            spec = numbers
        if n is None:
            raise JointRolesError("the number of joints n is needed with a list of active joints")
        numbers = list(spec)
        for j in numbers:
            if not 1 <= int(j) <= n:
                raise JointRolesError(f"active joint {j} does not exist; joints are numbered 1..{n}")
        return cls(n, tuple(int(j) - 1 for j in numbers))

    @property
    def passive(self) -> Index:
        return tuple(i for i in range(self.n) if i not in self.active)

    @property
    def n_a(self) -> int:
        return len(self.active)

    @property
    def n_p(self) -> int:
        return self.n - self.n_a

    @property
    def active_joints(self) -> list[int]:
        """Active joints, 1-based, for display."""
        return _one_based(self.active)

    @property
    def passive_joints(self) -> list[int]:
        return _one_based(self.passive)

    def label(self) -> str:
        """The Appendix B configuration string, e.g. ``"3APP"``."""
        return f"{self.n}" + "".join("A" if i in self.active else "P" for i in range(self.n))

    def motion(self, controlled: Sequence[int], unlocked: Sequence[int] | None = None) -> Motion:
        """The joint sets of a motion controlling the 0-based joints ``controlled``.

        By default the unlocked passive joints are exactly the controlled passive
        ones: every other passive joint stays locked, as section 4.2 chooses.
        """
        c = tuple(int(i) for i in controlled)
        u = tuple(i for i in c if i in self.passive) if unlocked is None else tuple(unlocked)
        return Motion(self, unlocked=u, controlled=c)


def _ix(rows: Index, cols: Index) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.asarray(rows, dtype=np.intp)[:, None], np.asarray(cols, dtype=np.intp)[None, :]


@dataclass(frozen=True)
class Blocks:
    """The sub-matrices of (3.4) and (3.6) for one M and b (or a stack of them)."""

    M_aa: Array
    M_au: Array
    M_ua: Array
    M_uu: Array
    M_ac: Array
    M_ar: Array
    M_uc: Array
    M_ur: Array
    b_a: Array
    b_u: Array


@dataclass(frozen=True)
class Motion:
    """The joint sets of one instant: unlocked passive and controlled joints (0-based).

    Valid when: unlocked is a subset of the passive joints with n_u <= n_a
    (section 3.1); controlled is a subset of active + unlocked with exactly n_a
    joints that includes every unlocked joint (section 4.2: the unlocked joints
    are the controlled passive ones).
    """

    roles: JointRoles
    unlocked: Index
    controlled: Index
    _ix_cache: dict[str, tuple[NDArray[np.intp], NDArray[np.intp]]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        r = self.roles
        u = tuple(sorted(int(i) for i in self.unlocked))
        c = tuple(int(i) for i in self.controlled)
        object.__setattr__(self, "unlocked", u)
        object.__setattr__(self, "controlled", c)
        bad_u = [i for i in u if i not in r.passive]
        if bad_u:
            raise JointRolesError(
                f"joints {_one_based(tuple(bad_u))} cannot be unlocked: only passive joints "
                f"{r.passive_joints} have brakes"
            )
        if len(u) > r.n_a:
            raise JointRolesError(
                f"{len(u)} unlocked passive joints {_one_based(u)} but only {r.n_a} actuators: "
                "at most n_a passive joints may be unlocked (section 3.1)"
            )
        if len(set(c)) != len(c):
            raise JointRolesError(f"controlled joints {_one_based(c)} list a joint twice")
        if len(c) != r.n_a:
            raise JointRolesError(
                f"controlled joints {_one_based(c)}: exactly n_a = {r.n_a} joints are controlled "
                "at a time (section 3.1)"
            )
        free = set(r.active) | set(u)
        bad_c = [i for i in c if i not in free]
        if bad_c:
            raise JointRolesError(
                f"controlled joints {_one_based(tuple(bad_c))} are locked passive joints; "
                f"controllable now: {sorted(_one_based(tuple(free)))}"
            )
        missing = [i for i in u if i not in c]
        if missing:
            raise JointRolesError(
                f"unlocked joints {_one_based(tuple(missing))} must be controlled (section 4.2 "
                "keeps every passive joint that is not controlled locked)"
            )

    @property
    def locked(self) -> Index:
        return tuple(i for i in self.roles.passive if i not in self.unlocked)

    @property
    def remaining(self) -> Index:
        """q_r: active and unlocked joints that are not controlled (3.6)."""
        return tuple(i for i in sorted(set(self.roles.active) | set(self.unlocked))
                     if i not in self.controlled)

    @property
    def strategy(self) -> Strategy:
        if not self.unlocked:
            return Strategy.A
        if all(i in self.roles.passive for i in self.controlled):
            return Strategy.P
        return Strategy.AP

    @property
    def controlled_joints(self) -> list[int]:
        return _one_based(self.controlled)

    @property
    def locked_joints(self) -> list[int]:
        return _one_based(self.locked)

    @cached_property
    def index(self) -> dict[str, tuple[NDArray[np.intp], NDArray[np.intp]]]:
        a, u, c, rr = self.roles.active, self.unlocked, self.controlled, self.remaining
        return {"aa": _ix(a, a), "au": _ix(a, u), "ua": _ix(u, a), "uu": _ix(u, u),
                "ac": _ix(a, c), "ar": _ix(a, rr), "uc": _ix(u, c), "ur": _ix(u, rr)}

    def blocks(self, M: Array, b: Array) -> Blocks:
        """Partition M (..., n, n) and b (..., n) per (3.4) and (3.6); works on stacks too."""
        ix = self.index
        a = np.asarray(self.roles.active, dtype=np.intp)
        u = np.asarray(self.unlocked, dtype=np.intp)
        return Blocks(
            M_aa=M[..., ix["aa"][0], ix["aa"][1]], M_au=M[..., ix["au"][0], ix["au"][1]],
            M_ua=M[..., ix["ua"][0], ix["ua"][1]], M_uu=M[..., ix["uu"][0], ix["uu"][1]],
            M_ac=M[..., ix["ac"][0], ix["ac"][1]], M_ar=M[..., ix["ar"][0], ix["ar"][1]],
            M_uc=M[..., ix["uc"][0], ix["uc"][1]], M_ur=M[..., ix["ur"][0], ix["ur"][1]],
            b_a=b[..., a], b_u=b[..., u],
        )

    def describe(self) -> str:
        return (f"{self.strategy.value} motion: controlled {self.controlled_joints}, "
                f"locked {self.locked_joints}")


def submatrix(M: Array, rows: Sequence[int], cols: Sequence[int]) -> Array:
    """M[rows][:, cols] on the last two axes, for any stack of matrices."""
    r, c = _ix(tuple(rows), tuple(cols))
    return M[..., r, c]
