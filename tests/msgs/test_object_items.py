"""Control objects on the wire and in files (uarm_msgs_py.mode.ObjectItem): name(key=value)
text both ways, the mode's params and elements through JSON, refusals that say what is
wrong."""

from __future__ import annotations

import pytest

from uarm_msgs_py.errors import MessageError
from uarm_msgs_py.mode import Mode, ObjectItem, parse_mode, parse_object


@pytest.mark.parametrize("text, name, params, back", [
    ("vsc", "vsc", (), "vsc"),
    (" torque_limiter ( limit = 15 ) ", "torque_limiter", (("limit", 15.0),),
     "torque_limiter(limit=15)"),
    ("mylaw(kp=[1, 2.5], kd=0.2)", "mylaw", (("kp", (1.0, 2.5)), ("kd", 0.2)),
     "mylaw(kp=[1, 2.5], kd=0.2)"),
    ("f()", "f", (), "f"),
])
def test_object_text_both_ways(text, name, params, back):
    item = parse_object(text)
    assert (item.name, item.params) == (name, params)
    assert item.text() == back and parse_object(item.text()) == item


@pytest.mark.parametrize("text, why", [
    ("9lives", r"expected name or name\(key=value, \.\.\.\)"),
    ("f(k=)", r"parameters must be key=value"),
    ("f(k='a')", r"parameters must be key=value"),
    ('f(k="a")', r"f params.k: 'a' is not a number"),
    ("f(k=[])", r"f params.k: an empty list"),
    ("f(k=true)", r"f params.k: True is not a number"),
])
def test_bad_object_texts_are_refused(text, why):
    with pytest.raises(MessageError, match=why):
        parse_object(text)


def test_a_mode_carries_a_law_its_params_and_the_elements():
    m = Mode(2, controller="mylaw", params=(("kp", 3.0),),
             elements=(ObjectItem("torque_limiter", (("limit", (1.0, 2.0)),)),))
    assert m.to_json() == ('{"id": 2, "controller": "mylaw", "params": {"kp": 3.0}, '
                           '"elements": [{"name": "torque_limiter", "params": {"limit": '
                           '[1.0, 2.0]}}]}')
    assert parse_mode(m.to_json()) == m
    assert parse_mode('{"elements": []}').elements == ()
    with pytest.raises(MessageError, match=r"mode elements\[0\]: 'x'; expected"):
        parse_mode('{"elements": ["x"]}')
