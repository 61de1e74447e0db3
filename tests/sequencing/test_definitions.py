"""Composite commands (uarm_ros.sequencing.definitions): the expanded tree, parameters
substituted; refusals of a definitions file at its file, line and column; recursion; the
command limits kept by the expansion; errors inside an expanded body.

Arm: the UARM of Table 4.17 (config/arms/uarm3.yaml, limits +-120 deg) as 3APP."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from uarm_ros.model import Arm
from uarm_ros.sequencing import (
    ArmSpec,
    CommandError,
    Move,
    Par,
    Ptp,
    Seq,
    Wait,
    compile_command,
)
from uarm_ros.sequencing.definitions import DefinitionError, Definitions
from uarm_ros.sequencing.limits import MAX_CHARS, MAX_DEPTH

ROOT = Path(__file__).resolve().parents[2]
APP = ArmSpec.from_arm(Arm.from_yaml(ROOT / "config/arms/uarm3.yaml"), "3APP")
DEG = math.pi / 180
FILE = """// test definitions
define pick(x) = seq(ptp(x, 0, 0), wait(0.5), ptp(0, 0, 0))
define round(a, b) = seq(pick(a), pick(x=b))
define twice(c) = seq(c, c)
define swing(j, a, t) = move(j, [a, 0], [t, 2s], profile=cubic)
"""
DEFS = Definitions.parse(FILE, "t.def")


def test_a_call_expands_into_the_body_with_its_parameters_substituted():
    cmd = compile_command("pick(30)", APP, DEFS)
    assert isinstance(cmd, Seq) and cmd.text == "seq(ptp(30, 0, 0), wait(0.5), ptp(0, 0, 0))"
    first, pause, home = cmd.children
    assert isinstance(first, Ptp) and isinstance(pause, Wait) and isinstance(home, Ptp)
    assert first.target == pytest.approx((30 * DEG, 0.0, 0.0), rel=1e-15)
    assert pause.duration == 0.5 and home.target == (0.0, 0.0, 0.0)
    assert first.label == "1:1 ptp(30, 0, 0)"           # at the user's call, as it runs


def test_definitions_call_definitions_and_take_commands_and_keywords():
    cmd = compile_command("round(10, 20deg); twice(swing(1, 45, 500ms))", APP, DEFS)
    assert isinstance(cmd, Seq) and len(cmd.children) == 2
    tour, twice = cmd.children
    assert tour.text == ("seq(seq(ptp(10, 0, 0), wait(0.5), ptp(0, 0, 0)), "
                         "seq(ptp(20deg, 0, 0), wait(0.5), ptp(0, 0, 0)))")
    assert isinstance(tour, Seq)
    targets = [c.target[0] for s in tour.children for c in s.children if isinstance(c, Ptp)]
    assert targets == pytest.approx([10 * DEG, 0.0, 20 * DEG, 0.0], rel=1e-15)
    assert isinstance(twice, Seq) and len(twice.children) == 2
    for move in twice.children:
        assert isinstance(move, Move)
        assert (move.joint, move.profile, move.via_times, move.duration) == (0, "cubic", (0.5,),
                                                                             2.0)
        assert move.via == pytest.approx((45 * DEG,), rel=1e-15)
        assert move.label == "1:25 move(1, [45, 0], [500ms, 2s], profile=cubic)"
    # the parallel rule sees the expanded tree
    with pytest.raises(CommandError, match=r"both drive joint 1") as info:
        compile_command("par(pick(10), swing(1, 20, 1))", APP, DEFS)
    assert info.value.column == 15


@pytest.mark.parametrize(("text", "column", "match"), [
    ("pick(130)", 6, r"ptp: target: 130 deg is outside the limits of joint 1, \[-120, 120\] deg$"),
    ("round(10, 200)", 11, r"ptp: target: 200 deg is outside the limits of joint 1"),
    ("pick()", 6, r"pick: missing x; usage: pick\(x\)"),
    ("pick(1, 2)", 9, r"pick: too many arguments \(1\); usage: pick\(x\)"),
    ("pick(y=1)", 6, r"pick: unknown keyword 'y'; its parameters: x"),
    ("swing(1, 30, 3s)", 1, r"move: time 2: 2s \(2 s\) is not after time 1 \(3 s\); the times "
     r"of the points must increase strictly \(in the definition of swing, t.def, line 5, "
     r"column 45\)"),
    ("twice(1)", 7, r"seq: takes commands such as move\(\.\.\.\), got '1'"),
])
def test_errors_of_an_expanded_command_point_at_the_users_text(text, column, match):
    with pytest.raises(CommandError, match=match) as info:
        compile_command(text, APP, DEFS)
    assert (info.value.line, info.value.column) == (1, column), str(info.value)


def test_an_error_in_a_body_names_where_the_definition_wrote_it():
    defs = Definitions.parse("\n  define home() = seq(wait(1),\n      ptp(0, 0))", "h.def")
    with pytest.raises(CommandError) as info:
        compile_command("wait(1); home()", APP, defs)
    err = info.value
    assert (err.line, err.column) == (1, 10)                 # the user's home()
    assert err.message.startswith("ptp: expected 3 angles (one per joint, degrees), got 2")
    assert err.message.endswith("(in the definition of home, h.def, line 3, column 7)")
    nested = Definitions.parse("define inner() = ptp(0, 0)\ndefine outer() = seq(inner())",
                               "n.def")
    with pytest.raises(CommandError) as info:
        compile_command("outer()", APP, nested)
    assert info.value.message.endswith(
        "(in the definition of inner, n.def, line 1, column 18, called from the definition of "
        "outer, n.def, line 2, column 22)")


@pytest.mark.parametrize(("text", "line", "column", "match"), [
    ("define a() = b()\ndefine b() = seq(wait(1), a())", 2, 27,
     r"recursive definition: a calls b \(f.def, line 1, column 14\), b calls a \(f.def, line "
     r"2, column 27\); a definition cannot call itself, directly or through others"),
    ("define p(x) = seq(wait(x), p(x))", 1, 28, r"recursive definition: p calls p"),
    ("define a() = b()\ndefine b() = c()\n// c\ndefine c() = par(wait(1), a())", 4, 27,
     r"recursive definition: a calls b .*, b calls c .*, c calls a \(f.def, line 4, column 27\)"),
    ("define move(x) = wait(x)", 1, 8, r"move is a command of the language"),
    ("define p(x) = wait(x)\n define p(y) = wait(y)", 2, 9,
     r"p is defined twice: first at f.def, line 1, column 8"),
    ("define p(x, x) = wait(x)", 1, 13, r"parameter x is named twice"),
    ("define p(x) = wat(x)", 1, 15, r"p: unknown command 'wat' \(did you mean 'wait'\?\)"),
    ("define p(x) = seq(wait(x)", 1, 26, r"unexpected end of the file; expected '\)' or ','"),
    ("define p(x) = seq(wait(x)) define", 1, 34, r"expected a name"),
    ("p(x) = wait(x)", 1, 1, r"expected 'define NAME\(parameters\) = command', got 'p'"),
    ("define p(x) = x(1)", 1, 15, r"parameter x is a value, not a command"),
    ("define q(a) = wait(a)\ndefine p(x) = q(1, 2)", 2, 20, r"p: q: too many arguments"),
    ("define p(x) = 5", 1, 15, r"expected a name"),
])
def test_a_bad_definitions_file_is_refused_at_its_file_line_and_column(text, line, column,
                                                                       match):
    with pytest.raises(DefinitionError, match=match) as info:
        Definitions.parse(text, "f.def")
    err = info.value
    assert (err.source, err.line, err.column) == ("f.def", line, column), str(err)
    assert str(err).startswith(f"f.def, line {line}, column {column}: ")


def test_files_are_checked_together(tmp_path):
    a = tmp_path / "a.def"
    b = tmp_path / "b.def"
    a.write_text("define go(x) = seq(there(x), wait(1))\n")
    b.write_text("define there(x) = ptp(x, 0, 0)\n")
    defs = Definitions.load([a, b])
    assert defs.names == ("go", "there")
    assert compile_command("go(5)", APP, defs).text == "seq(ptp(5, 0, 0), wait(1))"
    b.write_text("define there(x) = go(x)\n")
    with pytest.raises(DefinitionError, match=r"recursive definition: go calls there") as info:
        Definitions.load([a, b])
    assert info.value.source == str(b)                      # the call that closes the loop
    with pytest.raises(DefinitionError, match=r"unknown command 'there'") as info:
        Definitions.load([a])
    assert (info.value.line, info.value.column) == (1, 20)


def test_an_expansion_keeps_the_command_limits():
    # twice(twice(...)) doubles per level: 2^12 waits are beyond what a command can hold
    text = "twice(" * 12 + "wait(1)" + ")" * 12
    t0 = time.perf_counter()
    with pytest.raises(CommandError, match=rf"more than {MAX_CHARS} values; the limit of a "
                                           rf"command is {MAX_CHARS} characters") as info:
        compile_command(text, APP, DEFS)
    assert time.perf_counter() - t0 < 2.0                   # refused without a blow-up
    assert (info.value.line, info.value.column) == (1, 1)
    ok = compile_command("twice(" * 6 + "wait(1)" + ")" * 6, APP, DEFS)   # 64 waits: fine
    assert ok.text.count("wait(1)") == 64 and ok.text.count("seq(") == 63
    # a short text whose expansion is too long in characters
    long = Definitions.parse("define w() = seq(" + ", ".join(["wait(1)"] * 200) + ")", "l.def")
    with pytest.raises(CommandError, match=rf"has \d+ characters; the limit of a command is "
                                           rf"{MAX_CHARS}"):
        compile_command("w(); w(); w()", APP, long)
    assert isinstance(compile_command("w(); w()", APP, long), Seq)     # 3 603 characters
    # nesting: each seq of the body is a level
    deep = Definitions.parse("define d(c) = seq(seq(c))", "d.def")
    ok_depth = "d(" * ((MAX_DEPTH - 2) // 2) + "wait(1)" + ")" * ((MAX_DEPTH - 2) // 2)
    assert isinstance(compile_command(ok_depth, APP, deep), Seq)       # 30 seqs + wait: 31
    too_deep = "d(" * (MAX_DEPTH // 2) + "wait(1)" + ")" * (MAX_DEPTH // 2)
    with pytest.raises(CommandError, match=rf"nested deeper than {MAX_DEPTH} levels, the "
                                           "limit, once the definitions are expanded"):
        compile_command(too_deep, APP, deep)


def test_without_definitions_a_call_is_an_unknown_command():
    with pytest.raises(CommandError, match=r"unknown command 'pick'"):
        compile_command("pick(30)", APP)
    assert isinstance(compile_command("par(wait(1), wait(2))", APP, DEFS), Par)


def test_the_shipped_examples_load_and_expand():
    defs = Definitions.load([ROOT / "config/commands/examples.def"])
    assert {"pick", "swing", "twice"} <= set(defs.names)
    cmd = compile_command("swing(40, 1, 2)", APP, defs)
    assert isinstance(cmd, Move) and cmd.via == pytest.approx((40 * DEG,), rel=1e-15)
