"""Section 5.4's resolutions: A and P surfaces spaced apart separately (5 deg and 20 deg in the
text's experiment), on section 5.3's scenario (issue 14 item 3)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.planning.conftest import BINS, SHELF, UARM2, deg
from tests.planning.test_planning_planner import assert_valid
from uarm_ros.model import JointRoles
from uarm_ros.planning import (
    configurations_collide,
    load_obstacles,
    obstacles_from_dict,
    plan_path,
    surface_path,
)
from uarm_ros.planning.cli import main

FIVE, TWENTY = deg(5)[0], deg(20)[0]


def fold_reach(arm2, q2_deg: float) -> float:
    """Distance of the folded arm's tip from the base, m."""
    l1, l2 = arm2.lengths
    return abs(l1 + l2 * np.exp(1j * math.radians(q2_deg)))


def test_5_and_20_deg_give_figure_5_6s_four_motions_folding_to_80(arm2, roles2, bins):
    """With A surfaces every 5 deg and P surfaces every 20 deg (1 deg map): fold (P) to exactly
    q2 = 80, swing (A) along it to q1 = 20 (a P surface every 20 deg of q1 there), unfold (P)
    onto q2 = 0 at q1 = 74.75 and swing (A) to the goal: P-A-P-A, the text's Figure 5.6 path,
    because no P surface of the 20 deg family passes over [90, 0] (the text says so). The plan
    reports the resolutions it used."""
    plan = plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, resolution=deg(1)[0],
                     resolution_a=FIVE, resolution_p=TWENTY)
    assert_valid(plan)
    assert plan.strategies == ["P", "A", "P", "A"]
    via = np.degrees(plan.via_points)
    assert via[1] == pytest.approx([-54.75, 80.0], abs=0.01)        # Figure 5.6: ~[-55, 80]
    # the A swing keeps the search's displacement from the exactly integrated fold: 1e-3 deg
    assert via[2] == pytest.approx([20.0, 80.0], abs=1e-3)
    assert via[3] == pytest.approx([74.75, 0.0], abs=0.01)          # Figure 5.6: ~[80, 0]
    assert plan.surface_resolutions == (FIVE, TWENTY)
    assert plan.to_json()["resolution_deg"] == {"map": 1.0, "A": 5.0, "P": 20.0}


def test_the_reconstructed_bins_do_not_allow_section_5_4s_65_deg_fold(arm2, roles2, bins):
    """Section 5.4 folds to 65 deg with the 5 deg A surfaces. The reconstructed upper bin's
    nearest corner is 0.597 m from the base; the arm folded to 65 deg reaches 0.622 m (plus the
    links' 2 cm half-width), so the swing along q2 = 65 hits it, as along 75; the least
    multiple of 5 deg that clears is 80 (the planner's 1 deg fold is 79: q2 >= 78 is needed)."""
    A, P = roles2.motion((0,)), roles2.motion((1,))
    assert fold_reach(arm2, 65) == pytest.approx(0.622, abs=5e-4)
    for fold, hits in ((65, True), (75, True), (80, False)):
        start = surface_path(arm2, P, deg(0, 0), deg(fold)).q[-1]
        swing = surface_path(arm2, A, start, start[:1] + deg(90)).q
        assert configurations_collide(arm2, bins, swing).any() == hits, fold


def test_bins_that_allow_65_show_what_the_fewest_switches_choose(arm2, roles2):
    """The upper bin moved outward (x 1.0888: its nearest corner at 0.650 m), where a 60 deg fold
    collides (reach 0.637 m + 2 cm) and 65 deg clears (0.622 m + 2 cm): the condition section
    5.4's 65 deg implies. At 1 deg the fold is 63 (P-A-P). At 5/20 the planner folds to 75, not
    65: from 75 a P surface 20 deg apart unfolds exactly onto the goal (P-A-P, 2 switches),
    while folding to 65 needs the final A swing (3 switches), and the fewest switches come
    first (section 5.3's cost). At 20 deg: 80 (the text's simulation)."""
    up = (np.array([[0.46, 0.38], [0.60, 0.38], [0.60, 0.52], [0.46, 0.52]]) * 1.0888).tolist()
    moved = obstacles_from_dict({"obstacles": [
        {"name": "upper bin, moved", "polygon": up},
        {"name": "lower bin", "polygon": [[0.40, -0.44], [0.54, -0.44], [0.54, -0.58],
                                          [0.40, -0.58]]}], "link_radius": 0.02})
    assert np.hypot(*up[0]) == pytest.approx(0.650, abs=1e-3)
    assert fold_reach(arm2, 60) + 0.02 > 0.650 > fold_reach(arm2, 65) + 0.02
    folds = {}
    for name, kw in (("1", {"resolution": deg(1)[0]}),
                     ("5/20", {"resolution": deg(1)[0], "resolution_a": FIVE,
                               "resolution_p": TWENTY}),
                     ("20", {"resolution": TWENTY})):
        plan = plan_path(arm2, roles2, deg(0, 0), deg(90, 0), moved, **kw)
        assert_valid(plan)
        assert plan.strategies == ["P", "A", "P"], name
        folds[name] = round(float(np.degrees(plan.segments[0].to_q[1])), 6)
    assert folds == {"1": 63.0, "5/20": 75.0, "20": 80.0}


def test_three_links_with_separate_resolutions(arm3):
    """The shelf of uarm3_shelf.yaml with A surfaces every 10 deg and P surfaces every 20 deg on a
    5 deg map: a valid plan whose first P motion stops on a multiple of 10 deg of its passive
    joint (from -120 deg)."""
    plan = plan_path(arm3, JointRoles.parse("3APP"), deg(0, 0, 0), deg(90, 30, -30),
                     load_obstacles(SHELF), resolution=FIVE, resolution_a=deg(10)[0],
                     resolution_p=TWENTY)
    assert_valid(plan)
    first = plan.segments[0]
    assert first.strategy.value == "P"
    j = first.controlled[0]
    assert (math.degrees(first.to_q[j]) + 120) % 10 == pytest.approx(0.0, abs=1e-6)


def test_bad_resolutions_are_refused(arm2, roles2, bins):
    with pytest.raises(ValueError, match=r"resolution_a: 7 deg is not a whole multiple of the "
                                         r"map's resolution 2 deg"):
        plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, resolution=deg(2)[0],
                  resolution_a=deg(7)[0])
    with pytest.raises(ValueError, match=r"resolution_p: -0.1 rad; must be > 0"):
        plan_path(arm2, roles2, deg(0, 0), deg(90, 0), bins, resolution_p=-0.1)


def test_cli_options_text_and_json(capsys):
    base = ["--arm", UARM2, "--active", "1", "--from", "0,0", "--to", "90,0", "--obstacles",
            BINS, "--resolution-a", "5", "--resolution-p", "20"]
    assert main(base) == 0
    out = capsys.readouterr().out
    assert out.startswith("4 motions, 3 switches")
    assert "(resolution 1 deg; A surfaces every 5 deg, P surfaces every 20 deg" in out
    assert main(base + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["resolution_deg"] == {"map": 1.0, "A": 5.0,
                                                                     "P": 20.0}


def test_cli_refuses_resolutions_that_are_not_multiples_of_the_map(capsys):
    base = ["--arm", UARM2, "--active", "1", "--from", "0,0", "--to", "90,0", "--obstacles",
            BINS]
    assert main(base + ["--resolution", "2", "--resolution-a", "5"]) == 2
    assert "--resolution-a 5: expected a whole multiple of --resolution (2 deg)" in \
        capsys.readouterr().err
