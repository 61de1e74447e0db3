"""The stated limits of a command text (uarm_ros.sequencing.limits), each reproduction of
issue 13 that is about a text: refused with the limit named, where it was exceeded, quoting
at most a short excerpt, before the work grows with the input; and the law that every text
gets an answer (a command or a CommandError, never another exception)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uarm_ros.model import Arm
from uarm_ros.sequencing import ArmSpec, CommandError, compile_command, parse
from uarm_ros.sequencing.commands import Command, Lock, Seq, Wait
from uarm_ros.sequencing.limits import (
    EXCERPT_CHARS,
    MAX_CHARS,
    MAX_DEPTH,
    MAX_DURATION_S,
    MAX_ITEMS,
    MAX_MAGNITUDE,
    MIN_DURATION_S,
    excerpt,
)

ROOT = Path(__file__).resolve().parents[2]
APP = ArmSpec.from_arm(Arm.from_yaml(ROOT / "config/arms/uarm3.yaml"), "3APP")
SHORT = 2 * EXCERPT_CHARS + 200
"""The longest a refusal's message may be: the reason and an excerpt, never the input."""
BOUND_S = 0.05
"""A refusal of any text costs far less than this (issue 13: 23 s for 1 MB; measured here
about 2 us for the length check, under 3 ms for a text of the longest allowed length)."""


def refused(text: str, arm: ArmSpec = APP) -> tuple[CommandError, float]:
    t0 = time.perf_counter()
    with pytest.raises(CommandError) as info:
        compile_command(text, arm)
    return info.value, time.perf_counter() - t0


def test_a_one_megabyte_text_is_refused_at_once_by_its_length():
    text = "lock(" + "2," * 524288 + "2)"                   # issue 13, reproduction 2
    err, dt = refused(text)
    assert dt < BOUND_S
    assert err.message.startswith(f"the command has {len(text)} characters; the limit is "
                                  f"{MAX_CHARS} (it starts 'lock(2,2,")
    assert len(str(err)) < SHORT
    err, _ = refused(";" * 1_000_000)
    assert "the limit is 4096" in err.message


def test_nesting_beyond_the_limit_is_refused_where_it_goes_too_deep():
    deep = "seq(" * 400 + "wait(0.05)" + ")" * 400          # issue 13, reproduction 1
    err, dt = refused(deep)
    assert dt < BOUND_S
    assert (err.line, err.column) == (1, 4 * MAX_DEPTH + 4)  # the '(' of the 33rd seq
    assert err.message == f"calls and lists are nested deeper than {MAX_DEPTH} levels, the limit"
    ok = "seq(" * (MAX_DEPTH - 1) + "wait(0.05)" + ")" * (MAX_DEPTH - 1)
    cmd = compile_command(ok, APP)
    for _ in range(MAX_DEPTH - 1):
        assert isinstance(cmd, Seq)
        (cmd,) = cmd.children
    assert isinstance(cmd, Wait)
    lists = "ptp(0, 0, 0, sequence=" + "[" * MAX_DEPTH + "]" * MAX_DEPTH + ")"
    assert "nested deeper than" in refused(lists)[0].message


def test_lists_and_argument_lists_are_bounded():
    err, _ = refused("lock(" + "2, " * MAX_ITEMS + "2)")
    assert err.message == f"more than {MAX_ITEMS} arguments in one call, the limit"
    err, _ = refused("gains(P, gamma=[" + "1, " * MAX_ITEMS + "1])")
    assert err.message == f"more than {MAX_ITEMS} items in one list, the limit"
    err, _ = refused("wait(1ms);" * (MAX_ITEMS + 1))
    assert err.message == f"more than {MAX_ITEMS} commands separated by ';', the limit"
    assert len(compile_command("wait(1ms);" * MAX_ITEMS, APP).children) == MAX_ITEMS  # type: ignore[attr-defined]


@pytest.mark.parametrize(("text", "column", "char"), [
    ("wait(0.2)\x00 garbage((((", 10, "U+0000"),                # issue 13, reproduction 7
    ("wait(1) \x1b[2J", 9, "U+001B"),                          # a terminal escape
    ("wait(1) /* \u202e)1(tiaw */", 12, "U+202E (RIGHT-TO-LEFT OVERRIDE)"),   # hidden text
    ("wait(\u200b1)", 6, "U+200B (ZERO WIDTH SPACE)"),
    ("wait(1)\x7f", 8, "U+007F"),
])
def test_control_and_invisible_characters_are_refused_with_their_position(text, column, char):
    err, _ = refused(text)
    assert (err.line, err.column) == (1, column)
    assert err.message.startswith(f"character {char}")
    assert "tab, line feed and carriage return are the only control characters" in err.message


def test_tabs_line_breaks_and_non_ascii_comments_are_text():
    cmd = compile_command("seq(\twait(1),\r\n  wait(2)) /* 90\u00b0, fine */", APP)
    assert isinstance(cmd, Seq) and len(cmd.children) == 2


def test_non_ascii_digits_are_refused_where_they_stand():
    err, _ = refused("ptp(\uff19\uff10, 90, 90)")            # issue 13: ptp(９０, 90, 90)
    assert (err.line, err.column) == (1, 5)
    assert err.message.startswith("unexpected character '\uff19' (U+FF19 (FULLWIDTH DIGIT NINE), "
                                  "a non-ASCII digit: names and numbers are written in ASCII")
    err, _ = refused("ptp(9\u0660, 0, 0)")                     # ARABIC-INDIC DIGIT ZERO
    assert (err.line, err.column) == (1, 6)


@pytest.mark.parametrize(("text", "column", "match"), [
    ("wait(1e308)", 6, r"wait: duration: 1e308 \(1e\+308 s\) is outside the limits of "
                       r"durations, \[1 ms, 3600 s\]"),
    ("move(1, 30, 1e308s)", 13, r"move: duration: 1e308s .* outside the limits of durations"),
    ("move(1, 30, 1e-300s)", 13, r"move: duration: 1e-300s \(1e-300 s\) is outside the limits"),
    ("wait(0.5ms)", 6, r"outside the limits of durations, \[1 ms, 3600 s\]"),
    ("cartesian(x, amplitude=0.1, period=7200, duration=1)", 36, r"period: 7200 .* outside"),
    ("ptp(2e6, 0, 0)", 5, r"ptp: joint 1: 2e6 is beyond the limit of numbers, \|x\| <= 1e\+06"),
    ("gains(P, gamma=1e9)", 16, r"gamma: 1e9 is beyond the limit of numbers"),
])
def test_durations_and_numbers_have_limits(text, column, match):
    err, _ = refused(text)
    assert (err.line, err.column) == (1, column)
    import re
    assert re.search(match, err.message), err.message


def test_the_limits_themselves_are_accepted():
    assert compile_command(f"wait({MIN_DURATION_S * 1e3:g}ms)", APP).duration == MIN_DURATION_S  # type: ignore[attr-defined]
    assert compile_command(f"wait({MAX_DURATION_S:g})", APP).duration == MAX_DURATION_S  # type: ignore[attr-defined]
    assert compile_command(f"gains(P, gamma={MAX_MAGNITUDE:g})", APP) is not None
    longest = "seq(" + ", ".join(["lock(2)"] * 200) + ")"
    longest += " " * (MAX_CHARS - len(longest))
    assert len(longest) == MAX_CHARS
    cmd = compile_command(longest, APP)
    assert isinstance(cmd, Seq) and all(isinstance(c, Lock) for c in cmd.children)


def test_messages_quote_only_an_excerpt_of_a_long_token():
    name = "x" * 3000
    err, _ = refused(f"{name}()")
    assert len(str(err)) < SHORT and excerpt(name) in err.message
    err, _ = refused(f"controller({name})")
    assert len(str(err)) < SHORT
    err, _ = refused("wait(" + "1" * 4000 + ")")
    assert len(str(err)) < SHORT


_GRAMMAR = st.recursive(
    st.sampled_from(["90", "-45.5", "2s", "500ms", "1e3", "vsc", "x", "1.5rad", "[2, 3, 1]",
                     "[]", "2", "0"]),
    lambda inner: st.builds(lambda name, args: f"{name}({', '.join(args)})",
                            st.sampled_from(["ptp", "move", "lock", "unlock", "wait", "seq",
                                             "par", "gains", "cartesian", "plan", "reset",
                                             "controller", "trajectory", "abort", "nope"]),
                            st.lists(st.one_of(inner, st.builds(lambda k, v: f"{k}={v}",
                                     st.sampled_from(["sequence", "gamma", "period", "joint"]),
                                     inner)), max_size=4)),
    max_leaves=12)


@settings(max_examples=400, deadline=None)
@given(st.one_of(st.text(max_size=300), _GRAMMAR,
                 st.builds(lambda a, cut, junk: a[:cut] + junk + a[cut:], _GRAMMAR,
                           st.integers(0, 60), st.text(max_size=5))))
def test_every_text_gets_an_answer(text):
    """A command or a CommandError with a position inside the text, nothing else."""
    try:
        cmd = compile_command(text, APP)
    except CommandError as err:
        lines = text.split("\n")
        assert 1 <= err.line <= len(lines)
        assert 1 <= err.column <= len(lines[err.line - 1]) + 1
        assert len(str(err)) < 4 * SHORT
    else:
        assert isinstance(cmd, Command)


def test_parse_checks_the_text_before_anything_else():
    with pytest.raises(CommandError, match="character U\\+0000"):
        parse("wait(1)\x00")
