"""The controller node's goal, status and gains-table JSON (uarm_msgs_py.controller_msgs): every
kind round-trips (1-based joints on the wire, 0-based inside), every refusal names the key
and what is allowed."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uarm_msgs_py.controller_msgs import (
    ControllerGoal,
    ControllerStatus,
    SinusoidSpec,
    check_gain_entry,
    gains_table_to_json,
    parse_controller_goal,
    parse_controller_status,
    parse_gains_table,
)
from uarm_msgs_py.errors import MessageError

GOALS = [
    ControllerGoal(1, "ptp", target=(0.1, 0.2, 0.3)),
    ControllerGoal(2, "ptp", target=(0.1, 0.2, 0.3), sequence=(2, 1, 0)),
    ControllerGoal(3, "follow", controlled=(1,), trajectory_goal=7, duration=1.5,
                   target=(0.5,)),
    ControllerGoal(4, "follow", controlled=(0,)),
    ControllerGoal(11, "follow", controlled=(1,), trajectory_goal=9, duration=0.5, step=True),
    ControllerGoal(5, "cartesian", axis="x", trajectory_goal=8, duration=2.0),
    ControllerGoal(6, "cartesian", axis="y", unlocked=(1,), duration=3.0,
                   sinusoid=SinusoidSpec(0.13, 1.0, None)),
    ControllerGoal(7, "cancel", goal=3),
    ControllerGoal(8, "hold"),
    ControllerGoal(9, "gains", controller="vsc", strategy="P2",
                   values={"gamma": 10.0, "p": [10.0], "eps": 0.2}),
    ControllerGoal(10, "gains", controller="pid", strategy="A",
                   values={"kp": 100.0, "kd": 20.0, "ki": 0.0}),
]


@pytest.mark.parametrize("goal", GOALS, ids=[f"{g.kind}{g.id}" for g in GOALS])
def test_goals_round_trip(goal):
    assert parse_controller_goal(goal.to_json()) == goal


def test_joints_are_one_based_on_the_wire():
    d = json.loads(GOALS[1].to_json())
    assert d["sequence"] == [3, 2, 1]
    d = json.loads(GOALS[2].to_json())
    assert d["controlled"] == [2] and d["trajectory_goal"] == 7 and d["target"] == [0.5]
    assert parse_controller_goal('{"id": 1, "kind": "follow", "controlled": [3]}').controlled \
        == (2,)
    assert json.loads(GOALS[4].to_json())["step"] is True     # a plan step; a move has no key
    assert "step" not in json.loads(GOALS[2].to_json())


@pytest.mark.parametrize(("text", "match"), [
    ("[1]", r"controller goal: expected a JSON object"),
    ("{", r"controller goal: not JSON"),
    ('{"id": 1, "kind": "jump"}', r"kind: 'jump'; allowed: ptp, follow, cartesian"),
    ('{"kind": "hold"}', r"missing key 'id'"),
    ('{"id": -1, "kind": "hold"}', r"id: -1; must be an integer >= 0"),
    ('{"id": 1, "kind": "hold", "goal": 2}', r"hold: unknown key\(s\) \['goal'\]"),
    ('{"id": 1, "kind": "ptp"}', r"ptp: no target"),
    ('{"id": 1, "kind": "ptp", "target": [1, "a"]}', r"target: 'a'; expected a finite number"),
    ('{"id": 1, "kind": "ptp", "target": [1], "sequence": [0]}', r"sequence: \[0\]; expected a "
     r"list of joint numbers"),
    ('{"id": 1, "kind": "follow", "controlled": [2, 2]}', r"lists a joint twice"),
    ('{"id": 1, "kind": "follow", "controlled": []}', r"follow: no controlled joint"),
    ('{"id": 1, "kind": "follow", "controlled": [2], "step": 1}', r"step: 1; expected true or "
     r"false"),
    ('{"id": 1, "kind": "ptp", "target": [1], "step": true}', r"ptp: unknown key\(s\) "
     r"\['step'\]"),
    ('{"id": 1, "kind": "cartesian", "axis": "z", "trajectory_goal": 1}', r"axis: 'z'"),
    ('{"id": 1, "kind": "cartesian", "axis": "x"}', r"exactly one of 'trajectory_goal' or "
     r"'sinusoid'"),
    ('{"id": 1, "kind": "cartesian", "axis": "x", "sinusoid": {"amplitude": 0.1}}',
     r"expected keys amplitude, period"),
    ('{"id": 1, "kind": "cartesian", "axis": "x", "sinusoid": {"amplitude": 0.1, '
     '"period": 0}, "duration": 1}', r"period: 0; must be > 0"),
    ('{"id": 1, "kind": "cartesian", "axis": "x", "sinusoid": {"amplitude": 0.1, '
     '"period": 1}}', r"a sinusoid needs a duration > 0 s"),
    ('{"id": 1, "kind": "cancel"}', r"cancel: no 'goal' to cancel"),
    ('{"id": 1, "kind": "gains", "controller": "lqr", "strategy": "A", "values": {}}',
     r"controller: 'lqr'; allowed: vsc, pid"),
    ('{"id": 1, "kind": "gains", "controller": "vsc", "strategy": "A2", "values": {}}',
     r"strategy: 'A2'; allowed: A, P, AP, P1"),
    ('{"id": 1, "kind": "gains", "controller": "vsc", "strategy": "A", "values": '
     '{"gamma": 1, "p": 1}}', r"a vsc entry has exactly \['gamma', 'p', 'eps'\]"),
    ('{"id": 1, "kind": "gains", "controller": "vsc", "strategy": "A", "values": '
     '{"gamma": 1, "p": 0, "eps": 1}}', r"VSC gains must be > 0"),
    ('{"id": 1, "kind": "gains", "controller": "pid", "strategy": "A", "values": '
     '{"kp": -1, "kd": 0, "ki": 0}}', r"kp: -1; must be >= 0"),
])
def test_bad_goals_are_refused_with_the_reason(text, match):
    with pytest.raises(MessageError, match=match):
        parse_controller_goal(text)


def test_gain_entries():
    assert check_gain_entry("pid", {"kp": 1, "kd": [2, 3], "ki": 0}, "e") == \
        {"kp": 1.0, "kd": [2.0, 3.0], "ki": 0.0}
    with pytest.raises(MessageError, match=r"e.kd: \[\]; expected a non-empty list"):
        check_gain_entry("pid", {"kp": 1, "kd": [], "ki": 0}, "e")


@given(st.integers(0, 10**6), st.sampled_from(("running", "succeeded", "failed")),
       st.dictionaries(st.integers(1, 9), st.floats(-10, 10, allow_nan=False)),
       st.lists(st.integers(1, 9), max_size=3), st.text(max_size=30))
def test_statuses_round_trip(gid, state, times, slipped, message):
    s = ControllerStatus(gid, "ptp", state, message, 1.25, times, {j: -v for j, v in
                                                                   times.items()}, tuple(slipped))
    back = parse_controller_status(s.to_json())
    assert back == s
    assert back.terminal is (state != "running")


@pytest.mark.parametrize(("text", "match"), [
    ('{"id": 1, "kind": "ptp"}', r"missing key\(s\) \['state'\]"),
    ('{"id": 1, "kind": "ptp", "state": "done"}', r"state: 'done'; allowed: running"),
    ('{"id": 1, "kind": "fly", "state": "running"}', r"kind: 'fly'"),
    ('{"id": 1, "kind": "ptp", "state": "running", "reach_times": {"a": 1}}',
     r"reach_times: key 'a' is not a joint number"),
    ('{"id": 1, "kind": "ptp", "state": "running", "errors": [1]}', r"errors: \[1\]"),
    ('{"id": 1, "kind": "ptp", "state": "running", "slipped": ["2"]}', r"slipped"),
])
def test_bad_statuses_are_refused(text, match):
    with pytest.raises(MessageError, match=match):
        parse_controller_status(text)


def test_gains_table_round_trip():
    table = {"vsc": {"A": {"gamma": 10.0, "p": 20.0, "eps": 0.2}},
             "pid": {"P": {"kp": 100.0, "kd": 20.0, "ki": 0.0}}}
    back, source = parse_gains_table(gains_table_to_json(table, "file.yaml"))
    assert back == table and source == "file.yaml"
    with pytest.raises(MessageError, match=r"gains table vsc.A: keys \['kp'\]"):
        parse_gains_table('{"vsc": {"A": {"kp": 1}}}')
    with pytest.raises(MessageError, match=r"gains table pid: expected strategy -> entry"):
        parse_gains_table('{"pid": []}')


def test_non_finite_numbers_are_refused():
    with pytest.raises(MessageError, match=r"duration: inf; expected a finite number"):
        parse_controller_goal(json.dumps({"id": 1, "kind": "follow", "controlled": [1],
                                          "duration": math.inf}))
