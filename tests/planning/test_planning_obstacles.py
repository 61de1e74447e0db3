"""Obstacle files, link collisions and the C-space bitmap (Figure 5.4) against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.planning.conftest import BINS, deg
from uarm_ros.planning import (
    ObstacleConfigError,
    Obstacles,
    collisions_at,
    configurations_collide,
    cspace_obstacles,
    link_clearance,
    load_obstacles,
    obstacles_from_dict,
)
from uarm_ros.planning.obstacles import segment_distance

SQUARE = [[0.52, 0.36], [0.64, 0.36], [0.64, 0.50], [0.52, 0.50]]   # the issue's example


def test_bins_file_loads():
    ob = load_obstacles(BINS)
    assert [o.name for o in ob.items] == ["upper bin", "lower bin"]
    assert ob.link_radius == 0.02
    assert ob.items[0].polygon.shape == (4, 2)


def brute_distance(p0, p1, q0, q1, k=801):
    s = np.linspace(0, 1, k)[:, None]
    a = p0 + s * (p1 - p0)
    b = q0 + s * (q1 - q0)
    return np.min(np.linalg.norm(a[:, None] - b[None], axis=2))


@given(st.lists(st.floats(-1, 1), min_size=8, max_size=8))
@settings(max_examples=60, deadline=None)
def test_segment_distance_matches_dense_sampling(v):
    """Exact segment-segment distance vs the minimum over 801 x 801 samples (within the
    sampling error, the segments' length / 800)."""
    p0, p1, q0, q1 = (np.array(v[i:i + 2]) for i in range(0, 8, 2))
    d = float(segment_distance(p0, p1, q0, q1))
    ref = brute_distance(p0, p1, q0, q1)
    tol = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 800 + 1e-12
    assert d <= ref + 1e-12
    assert d >= ref - tol


def test_capsule_radius_decides_near_misses(arm2):
    """A link passing 15 mm from a polygon touches it as a 20 mm capsule, not as a 10 mm one."""
    # the stretched arm lies on y = 0 from x = 0 to 0.726; a box 15 mm above it
    box = {"polygon": [[0.3, 0.015], [0.4, 0.015], [0.4, 0.1], [0.3, 0.1]]}
    thick = obstacles_from_dict({"obstacles": [box], "link_radius": 0.02})
    thin = thick.with_radius(0.01)
    assert collisions_at(arm2, thick, [0.0, 0.0])
    assert not collisions_at(arm2, thin, [0.0, 0.0])
    # a link lying wholly inside a polygon collides
    inside = obstacles_from_dict({"obstacles": [{"polygon": [[-1, -1], [1, -1], [1, 1], [-1, 1]]}]})
    assert configurations_collide(arm2, inside, [[0.0, 0.0]])[0]


def test_contacts_name_link_and_obstacle(arm2, bins):
    """The straight swing of section 5.3 hits the upper bin with link 2 (at q1 = 40 deg)."""
    contacts = collisions_at(arm2, bins, deg(40, 0))
    assert [(c.link, c.obstacle) for c in contacts] == [(1, 0)]


def test_bitmap_agrees_with_per_configuration_checks(arm2, bins):
    """Figure 5.4 at 1 deg (241 x 241): 400 random cells checked one by one (no disagreement)."""
    cmap = cspace_obstacles(arm2, bins, deg(1)[0])
    assert cmap.shape == (241, 241)
    rng = np.random.default_rng(5)
    idx = rng.integers(0, 241, size=(400, 2))
    for i, j in idx:
        q = np.array([cmap.axes[0][i], cmap.axes[1][j]])
        assert cmap.collision[i, j] == bool(collisions_at(arm2, bins, q))
    # both bins appear, and the start and goal of section 5.3 are free
    assert 1000 < np.count_nonzero(cmap.collision) < 20000
    for q in (deg(0, 0), deg(90, 0)):
        assert not cmap.occupied[tuple(cmap.cell_of(q)[0])]


def test_three_link_bitmap_agrees_with_per_configuration_checks(arm3):
    ob = load_obstacles("config/obstacles/uarm3_shelf.yaml")
    cmap = cspace_obstacles(arm3, ob, deg(10)[0])
    rng = np.random.default_rng(6)
    idx = np.stack([rng.integers(0, s, 300) for s in cmap.shape], axis=1)
    Q = cmap.centre(idx)
    brute = np.array([bool(collisions_at(arm3, ob, q)) for q in Q])
    assert np.array_equal(cmap.collision[tuple(idx.T)], brute)
    assert np.array_equal(configurations_collide(arm3, ob, Q), brute)


def test_joint_limits_are_marked_on_a_wider_span(arm2):
    """Figure 5.4 shows the joint limits: over [-180, 180]^2 the cells beyond +-120 deg are
    occupied though no obstacle is there."""
    cmap = cspace_obstacles(arm2, Obstacles(), deg(5)[0], span=deg(-180, 180, -180, 180).reshape(2, 2))
    assert cmap.shape == (73, 73)
    inside = np.abs(np.degrees(cmap.axes[0])) <= 120 + 1e-9
    assert not cmap.occupied[np.ix_(inside, inside)].any()
    assert cmap.occupied[~inside, :].all() and cmap.occupied[:, ~inside].all()
    assert not cmap.collision.any()


def write(tmp_path, text):
    p = tmp_path / "obstacles.yaml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("text, match", [
    ("[1, 2]", "must hold a mapping"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[1,1]]} ]\nextra: 1", "unknown key.*extra"),
    ("obstacles: 3", "obstacles: expected a list"),
    ("obstacles: [ 5 ]", r"obstacles\[0\]: expected a mapping"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[1,1]], colour: red} ]", r"obstacles\[0\]: unknown key.*colour"),
    ("obstacles: [ {polygon: [[0,0],[1,0]]} ]", r"obstacles\[0\].polygon: expected a list of at least 3"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[1]]} ]", r"obstacles\[0\].polygon\[2\]: expected \[x, y\]"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[1, a]]} ]", r"obstacles\[0\].polygon\[2\]\[1\]: 'a' is not"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[2,0]]} ]", "zero area"),
    ("obstacles: [ {polygon: [[0,0],[1,1],[1,0],[0,1]]} ]", "edges 1 and 3 cross"),
    ("obstacles: [ {polygon: [[0,0],[1,0],[1,1]], name: 3} ]", r"obstacles\[0\].name: 3 is not a string"),
    ("obstacles: []\nlink_radius: -0.1", "link_radius: -0.1; must be >= 0"),
    ("obstacles: [\n", "not valid YAML"),
])
def test_bad_files_name_the_file_and_the_field(tmp_path, text, match):
    path = write(tmp_path, text)
    with pytest.raises(ObstacleConfigError, match=match) as info:
        load_obstacles(path)
    assert str(info.value).startswith(path)


def test_missing_file(tmp_path):
    with pytest.raises(ObstacleConfigError, match="cannot read the obstacle file"):
        load_obstacles(tmp_path / "none.yaml")


def test_issue_example_square_and_empty_file(arm2):
    ob = obstacles_from_dict({"obstacles": [{"polygon": SQUARE}]})
    assert ob.link_radius == 0.0 and len(ob) == 1
    assert len(obstacles_from_dict({"obstacles": []})) == 0
    with pytest.raises(ValueError, match="resolution"):
        cspace_obstacles(arm2, ob, 0.0)


def brute_clearance(arm, obstacles, q, k=2001):
    """Points every ~0.3 mm along each link, distance to every edge (projection written out),
    0 inside a polygon (matplotlib's point-in-polygon), minus the radius."""
    from matplotlib.path import Path

    pts = arm.forward_kinematics(q)
    s = np.linspace(0, 1, k)[:, None]
    samples = np.vstack([pts[i] + s * (pts[i + 1] - pts[i]) for i in range(arm.n)])
    best = np.inf
    for ob in obstacles.items:
        poly = ob.polygon
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            t = np.clip((samples - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            best = min(best, float(np.min(np.linalg.norm(samples - (a + t[:, None] * (b - a)),
                                                          axis=1))))
        if Path(poly).contains_points(samples).any():
            best = 0.0
    return best - obstacles.link_radius


def test_link_clearance_matches_dense_sampling(arm2, bins):
    """link_clearance against brute_clearance at 200 random configurations (within the
    sampling error, 0.3 mm), and <= 0 exactly where configurations_collide says so."""
    rng = np.random.default_rng(5)
    Q = rng.uniform(-np.pi * 2 / 3, np.pi * 2 / 3, size=(200, 2))
    c = link_clearance(arm2, bins, Q)
    ref = np.array([brute_clearance(arm2, bins, q) for q in Q])
    assert np.all(c <= ref + 1e-12) and np.all(c >= ref - 3e-4)
    assert np.array_equal(c <= 0, configurations_collide(arm2, bins, Q))
    assert np.any(c <= 0) and np.any(c > 0.05)


def test_link_clearance_simple_cases(arm2):
    """The stretched arm on y = 0 and a box 15 mm above it: 15 mm minus the radius; a link
    inside a polygon: minus the radius; no obstacles: inf."""
    box = {"polygon": [[0.3, 0.015], [0.4, 0.015], [0.4, 0.1], [0.3, 0.1]]}
    ob = obstacles_from_dict({"obstacles": [box], "link_radius": 0.005})
    assert link_clearance(arm2, ob, [[0.0, 0.0]])[0] == pytest.approx(0.010, abs=1e-12)
    around = obstacles_from_dict({"obstacles": [{"polygon": [[-1, -1], [1, -1], [1, 1], [-1, 1]]}],
                                  "link_radius": 0.02})
    assert link_clearance(arm2, around, [[0.3, 0.2]])[0] == pytest.approx(-0.02)
    assert link_clearance(arm2, Obstacles(), np.zeros((3, 2))).tolist() == [np.inf] * 3
