"""The trajectory goal and goal-status JSON (uarm_msgs_py.trajectory_goal): round trips and refusals."""

from __future__ import annotations

import json

import pytest

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.trajectory_goal import Goal, GoalStatus, parse_goal, parse_goal_status


def test_joint_goal_round_trip_is_1_based_on_the_wire():
    g = Goal.for_joints((1,), [0.5], 2.0, "cubic", id=4, via=((0.2,),), via_times=(1.0,))
    data = json.loads(g.to_json())
    assert data == {"id": 4, "joints": [2], "target": [0.5], "duration": 2.0,
                    "profile": "cubic", "via": [[0.2]], "via_times": [1.0]}
    back = parse_goal(g.to_json())
    assert back == g and back.joints == (1,) and back.names == ("joint2",)


def test_tip_goal_round_trip():
    g = parse_goal('{"tip": ["x", "y"], "target": [0.3, 0.1], "duration": 1, "start": [0.5, 0]}')
    assert g.cartesian and g.joints == () and g.names == ("x", "y") and g.start == (0.5, 0.0)
    assert parse_goal(g.to_json()) == g


@pytest.mark.parametrize(("text", "reason"), [
    ("nope", r"goal: not JSON"),
    ("[1]", r"goal: expected a JSON object"),
    ('{"joints": [1], "target": [0], "speed": 1}', r"unknown key\(s\) \['speed'\]"),
    ('{"target": [0]}', r"exactly one of 'joints'"),
    ('{"joints": [1], "tip": ["x"], "target": [0]}', r"exactly one of 'joints'"),
    ('{"joints": [1]}', r"missing key 'target'"),
    ('{"joints": [0], "target": [0]}', r"joint numbers >= 1"),
    ('{"tip": ["z"], "target": [0]}', r"list of 'x' and/or 'y'"),
    ('{"joints": [1, 1], "target": [0, 0]}', r"names a coordinate twice"),
    ('{"joints": [1], "target": [0, 1]}', r"2 values for 1 coordinates"),
    ('{"joints": [1], "target": [NaN]}', r"non-finite"),
    ('{"joints": [1], "target": [0], "duration": -1}', r"duration: -1; must be a number of "
                                                      r"seconds >= 0"),
    ('{"joints": [1], "target": [0], "profile": "spline-1", "duration": 1}',
     r"profile: 'spline-1'; expected a trajectory object's name \(setpoint, linear, cubic, "
     r"quintic or a plug-in\)"),
    ('{"joints": [1], "target": [0], "profile": "quintic"}',
     r"0 s with profile 'quintic'; a moving profile needs a duration > 0"),
    ('{"joints": [1], "target": [0], "duration": 1, "profile": "quintic", "via": [[0.1]], '
     '"via_times": [0.5]}', r"via points need profile 'linear' or 'cubic'"),
    ('{"joints": [1], "target": [0], "duration": 1, "profile": "linear", "via": [[0.1]], '
     '"via_times": [1.5]}', r"via_times: \[1.5\]; must increase strictly inside \(0, duration"),
    ('{"joints": [1], "target": [0], "duration": 1, "profile": "linear", "via": [[0.1]]}',
     r"0 times for 1 via points"),
    ('{"id": -1, "joints": [1], "target": [0]}', r"goal id: -1"),
])
def test_bad_goals_are_refused_with_the_reason(text, reason):
    with pytest.raises(MessageError, match=reason):
        parse_goal(text)


def test_goal_status_round_trip_and_refusal():
    s = GoalStatus(3, "finished", "done", ("joint1",), 1.25)
    assert parse_goal_status(s.to_json()) == s
    with pytest.raises(MessageError, match=r"state: 'done'; allowed: running, finished"):
        GoalStatus(3, "done")
    with pytest.raises(MessageError, match=r"missing key 'id'"):
        parse_goal_status('{"state": "running"}')
