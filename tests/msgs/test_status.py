"""The status JSON of /uarm/sequencer/status (schema fixed by issue 4) and the mode JSON."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uarm_msgs_py import (
    MessageError,
    Mode,
    State,
    StatusEvent,
    build_status,
    parse_mode,
    parse_status,
)
from uarm_msgs_py.status import TERMINAL_STATES


def test_the_schema_keys_and_states():
    text = build_status(3, "ptp(90, 90, 90)", "failed", "M_ua is singular", "1:1 ptp(90, 90, 90)")
    assert list(json.loads(text)) == ["id", "command", "state", "message", "task"]
    assert json.loads(build_status(1, "wait(1)", State.ACCEPTED)) == {
        "id": 1, "command": "wait(1)", "state": "accepted", "message": ""}
    assert {s.value for s in State} == {"accepted", "running", "succeeded", "failed", "rejected",
                                        "aborted"}
    assert TERMINAL_STATES == {State.SUCCEEDED, State.FAILED, State.REJECTED, State.ABORTED}


def test_terminal_means_the_end_of_the_command():
    assert StatusEvent(1, "x", State.SUCCEEDED).terminal
    assert not StatusEvent(1, "x", State.SUCCEEDED, task="1:1 wait(1)").terminal
    assert not StatusEvent(1, "x", State.RUNNING).terminal


@given(st.integers(0, 2**40), st.text(), st.sampled_from(list(State)), st.text(),
       st.none() | st.text())
def test_status_round_trips(i, command, state, message, task):
    event = StatusEvent(i, command, state, message, task)
    assert parse_status(event.to_json()) == event
    assert "\n" not in event.to_json()          # one event per line, even for multi-line text


@pytest.mark.parametrize(("text", "match"), [
    ("nope", r"status: not JSON"),
    ("[1, 2]", r"expected a JSON object"),
    ('{"id": 1, "command": "a", "state": "running", "message": "", "when": 3}',
     r"unknown key\(s\) \['when'\]"),
    ('{"id": 1, "command": "a", "state": "running"}', r"missing key\(s\) \['message'\]"),
    ('{"id": -1, "command": "a", "state": "running", "message": ""}', r"id: -1; must be"),
    ('{"id": true, "command": "a", "state": "running", "message": ""}', r"id: True; must be"),
    ('{"id": "1", "command": "a", "state": "running", "message": ""}', r"id: '1'; must be"),
    ('{"id": 1, "command": 5, "state": "running", "message": ""}', r"command: 5; must be a str"),
    ('{"id": 1, "command": "a", "state": "done", "message": ""}',
     r"state: 'done'; allowed: accepted, running, succeeded, failed, rejected, aborted"),
    ('{"id": 1, "command": "a", "state": 3, "message": ""}', r"state: 3; allowed"),
    ('{"id": 1, "command": "a", "state": "running", "message": null}', r"message: None; must"),
    ('{"id": 1, "command": "a", "state": "running", "message": "", "task": 2}',
     r"task: 2; must be a string or absent"),
])
def test_malformed_statuses_are_refused(text, match):
    with pytest.raises(MessageError, match=match):
        parse_status(text)


def test_building_a_bad_status_is_refused():
    with pytest.raises(MessageError, match=r"state: 'finished'; allowed"):
        build_status(1, "a", "finished")


def test_mode_json_is_one_based():
    mode = Mode(id=7, controller="vsc", strategy="P", controlled=(1,), locked=(2,),
                trajectory="quintic")
    assert json.loads(mode.to_json()) == {"id": 7, "controller": "vsc", "strategy": "P",
                                          "controlled": [2], "locked": [3],
                                          "trajectory": "quintic"}
    assert parse_mode(mode.to_json()) == mode
    assert parse_mode("{}") == Mode() and Mode().to_json() == "{}"


@pytest.mark.parametrize(("text", "match"), [
    ("x", r"mode: not JSON"),
    ("3", r"expected a JSON object"),
    ('{"speed": 1}', r"unknown key\(s\) \['speed'\]"),
    ('{"controller": "1qr"}', r"control object name: '1qr'; expected letters, digits and _"),
    ('{"elements": [{"name": "f", "params": {"k": "x"}}]}', r"f params.k: 'x' is not a number"),
    ('{"strategy": "B"}', r"strategy: 'B'; allowed: A, P, AP"),
    ('{"trajectory": "9spline"}', r"expected a trajectory object's name \(setpoint, linear, "
                                  r"cubic, quintic or a plug-in\)"),
    ('{"controlled": [0]}', r"controlled: \[0\]; expected a list of joint numbers \(integers >= 1"),
    ('{"locked": [2, 2]}', r"locked: \[2, 2\] lists a joint twice"),
    ('{"locked": "2"}', r"locked: '2'; expected a list"),
    ('{"id": -2}', r"id: -2; must be an integer >= 0"),
])
def test_malformed_modes_are_refused(text, match):
    with pytest.raises(MessageError, match=match):
        parse_mode(text)
