"""The grammar: C-like calls, nested lists, units, comments, positions, syntax errors."""

from __future__ import annotations

import pytest

from uarm_ros.sequencing import CommandError, parse
from uarm_ros.sequencing.syntax import Call, ListValue, Number, Word


def test_parse_reads_nested_lists_with_positions():
    text = "seq(ptp(0, 0, 0),\n    par(move(1, 30, 2s), wait(500ms)))"
    (top,) = parse(text).calls
    assert top.name == "seq" and top.text == text
    ptp, par = (a.value for a in top.args)
    assert isinstance(ptp, Call) and ptp.name == "ptp"
    assert isinstance(par, Call) and par.name == "par"
    assert (par.span.line, par.span.column) == (2, 5)
    move, wait = (a.value for a in par.args)
    assert move.text == "move(1, 30, 2s)" and (move.span.line, move.span.column) == (2, 9)
    dur = move.args[2].value
    assert isinstance(dur, Number) and (dur.value, dur.unit) == (2.0, "s")
    ms = wait.args[0].value
    assert isinstance(ms, Number) and (ms.value, ms.unit) == (500.0, "ms")


def test_numbers_signs_exponents_and_units():
    (call,) = parse("f(-45.5, +3, .5, 1e3, 1.5e-3s, 90deg, 2e)").calls
    got = [(a.value.value, a.value.unit) for a in call.args]
    assert got == [(-45.5, ""), (3.0, ""), (0.5, ""), (1000.0, ""), (1.5e-3, "s"),
                   (90.0, "deg"), (2.0, "e")]


def test_keywords_words_and_lists():
    (call,) = parse("ptp(1, 2, sequence=[3, 2, 1]); controller(vsc)").calls[:1]
    kw = call.args[2]
    assert kw.name == "sequence" and isinstance(kw.value, ListValue)
    assert [x.value for x in kw.value.items] == [3.0, 2.0, 1.0]
    word = parse("controller(vsc)").calls[0].args[0].value
    assert isinstance(word, Word) and word.name == "vsc"


def test_semicolons_comments_and_whitespace():
    text = "// first\nwait(1); /* two\nlines */ wait(2);;\n  wait(3);"
    calls = parse(text).calls
    assert [c.text for c in calls] == ["wait(1)", "wait(2)", "wait(3)"]
    assert [(c.span.line, c.span.column) for c in calls] == [(2, 1), (3, 10), (4, 3)]
    assert parse("").calls == () and parse(" ; ; ").calls == ()


@pytest.mark.parametrize(("text", "line", "column", "match"), [
    ("ptp(@)", 1, 5, r"unexpected character '@'; expected .*a number"),
    ("ptp(90", 1, 7, r"unexpected end of the command; expected '\)' or ','"),
    ("ptp(90))", 1, 8, r"unexpected '\)'; expected ';' or the end"),
    ("ptp(9) wait(1)", 1, 8, r"unexpected name 'wait'.*separate commands with ';'"),
    ("wait(1)\nwait(2)", 2, 1, r"unexpected name 'wait'"),
    ("ptp(90 deg)", 1, 8, r"write a unit attached to its number"),
    ("ptp(1,)", 1, 7, r"unexpected '\)'; expected '\[' or a name or a number"),
    ("x = 3", 1, 3, r"unexpected '='; expected '\('"),
    ("/* no end", 1, 1, r"unterminated comment"),
    ("seq(wait(1),\n  wait(2)", 2, 10, r"unexpected end of the command"),
    ("ptp([1, 2", 1, 10, r"expected ',' or '\]'"),
])
def test_syntax_errors_carry_line_and_column(text, line, column, match):
    with pytest.raises(CommandError, match=match) as info:
        parse(text)
    assert (info.value.line, info.value.column) == (line, column)
    assert str(info.value).startswith(f"line {line}, column {column}: ")


def test_pointer_shows_the_column():
    with pytest.raises(CommandError) as info:
        parse("wait(1);\nptp(@)")
    assert info.value.pointer("wait(1);\nptp(@)") == "ptp(@)\n    ^"


def test_non_text_is_refused():
    with pytest.raises(CommandError, match="a command is text, got int"):
        parse(3)  # type: ignore[arg-type]
