"""Parameter specs: coercion, validation with reasons, documentation (pure Python)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uarm_ros.nodes.params import (
    MAX_RATE_HZ,
    ParamError,
    ParamSpec,
    all_of,
    non_empty,
    positive,
    rate_spec,
    spec_table_markdown,
    unique_joints,
)


def test_integers_become_floats_and_lists_tuples():
    spec = ParamSpec("torque_limit", (15.0,), "limit", "N m", check=positive)
    assert spec.validate([10, 2.5]) == (10.0, 2.5)
    assert isinstance(rate_spec(1000.0).validate(500), float)


@pytest.mark.parametrize(("value", "reason"), [
    ("fast", r"rate_hz: 'fast'; expected a number"),
    (True, r"rate_hz: True; expected a number"),
    (-5.0, r"rate_hz: -5.0 Hz; must be > 0"),
    (0, r"rate_hz: 0.0 Hz; must be > 0"),
    (math.inf, r"rate_hz: inf Hz; must be finite"),
    (math.nan, r"rate_hz: nan Hz; must be finite"),
])
def test_a_bad_rate_is_refused_with_the_reason(value, reason):
    with pytest.raises(ParamError, match=reason):
        rate_spec(1000.0).validate(value)


def test_choices_ranges_and_checks_give_reasons():
    profile = ParamSpec("profile", "quintic", "p", choices=("setpoint", "quintic"))
    with pytest.raises(ParamError, match=r"profile: 'spline'; allowed: setpoint, quintic"):
        profile.validate("spline")
    seed = ParamSpec("encoder_seed", -1, "seed", lo=-1, hi=100)
    with pytest.raises(ParamError, match=r"encoder_seed: -2; must be >= -1"):
        seed.validate(-2)
    with pytest.raises(ParamError, match=r"encoder_seed: 101; must be <= 100"):
        seed.validate(101)
    with pytest.raises(ParamError, match=r"encoder_seed: 1.5; expected an integer"):
        seed.validate(1.5)
    joints = ParamSpec("controlled", (1,), "joints", check=unique_joints)
    with pytest.raises(ParamError, match=r"controlled: \[1, 1\]; lists a joint twice"):
        joints.validate([1, 1])
    with pytest.raises(ParamError, match=r"controlled: \[0\]; joints are numbered from 1"):
        joints.validate([0])


def test_lists_must_not_be_empty_nor_hold_the_wrong_type():
    spec = ParamSpec("q0_deg", (0.0,), "angles", "deg")
    with pytest.raises(ParamError, match=r"q0_deg: \[\]; a list parameter must not be empty"):
        spec.validate([])
    with pytest.raises(ParamError, match=r"q0_deg: 'x'; expected a number"):
        spec.validate([1.0, "x"])
    with pytest.raises(ParamError, match=r"q0_deg: 3.0; expected a list of float values"):
        spec.validate(3.0)


def test_a_bad_default_or_kind_is_a_programming_error():
    with pytest.raises(ValueError, match=r"default of rate_hz: -1.0 Hz; must be > 0"):
        ParamSpec("rate_hz", -1.0, "rate", "Hz", check=positive)
    with pytest.raises(ValueError, match="cannot tell the kind of the default"):
        ParamSpec("x", (), "empty")
    with pytest.raises(ValueError, match="kind 'complex'"):
        ParamSpec("x", 1.0, "x", kind="complex")


def test_all_of_reports_the_first_failing_check():
    check = all_of(non_empty, positive)
    assert check((1.0,)) is None
    assert check((-1.0,)) == "must be > 0"
    assert "not empty" in (check.__doc__ or "") and "> 0" in (check.__doc__ or "")


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_rate_accepted_exactly_when_finite_positive_and_at_most_the_bound(v):
    spec = rate_spec(100.0)
    ok = math.isfinite(v) and 0 < v <= MAX_RATE_HZ
    assert (spec.reason(v) is None) == ok


def test_a_rate_above_the_bound_is_refused_with_the_bound():
    """Issue 13: rate_hz 1e9 was accepted and the controller spun at 48 kHz."""
    assert rate_spec(100.0).reason(1e9) == f"rate_hz: 1000000000.0 Hz; must be <= {MAX_RATE_HZ:g}"


def test_table_lists_every_spec_with_unit_and_constraint():
    specs = [rate_spec(1000.0), ParamSpec("profile", "quintic", "default profile",
                                          choices=("linear", "quintic"), read_only=True)]
    table = spec_table_markdown(("trajectory", s) for s in specs).splitlines()
    assert len(table) == 2 + len(specs)
    assert "| trajectory | `rate_hz` | float | `1000.0` | Hz |" in table[2]
    assert "one of linear, quintic; read-only (at start)" in table[3]
