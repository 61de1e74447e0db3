"""Shared arms, roles and obstacle files of the planning tests (chapter 5)."""

from __future__ import annotations

import numpy as np
import pytest

from uarm_ros.model import Arm, JointRoles, Link
from uarm_ros.planning import load_obstacles

UARM2 = "config/arms/uarm2.yaml"     # Table 5.1
UARM3 = "config/arms/uarm3.yaml"     # Table 4.17
BINS = "config/obstacles/bins.yaml"
ENCLOSED = "config/obstacles/enclosed_goal.yaml"
SHELF = "config/obstacles/uarm3_shelf.yaml"

# Table 5.1, for closed forms written independently of the model
M1, I1, L1, LC1 = 0.994, 0.0270, 0.262, 0.108
M2, I2, L2, LC2 = 0.932, 0.0322, 0.464, 0.237


def deg(*v: float) -> np.ndarray:
    return np.radians(np.array(v, dtype=float))


@pytest.fixture(scope="session")
def arm2() -> Arm:
    return Arm.from_yaml(UARM2)


@pytest.fixture(scope="session")
def arm3() -> Arm:
    return Arm.from_yaml(UARM3)


@pytest.fixture(scope="session")
def roles2() -> JointRoles:
    return JointRoles.parse([1], n=2)


@pytest.fixture(scope="session")
def bins():
    return load_obstacles(BINS)


def random_arm(rng: np.random.Generator, n: int) -> Arm:
    links = []
    for _ in range(n):
        length = rng.uniform(0.1, 1.0)
        links.append(Link(mass=rng.uniform(0.2, 3.0), inertia=rng.uniform(0.001, 0.2),
                          length=length, com=rng.uniform(0.0, length)))
    return Arm(links=tuple(links))
