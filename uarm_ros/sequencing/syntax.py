"""The grammar of the command language (lark) and its syntax tree, before validation.

Commands resemble C function calls (section 4.8.2)::

    program  := [call] (";" [call])*          # a(); b()  runs a, then b
    call     := NAME "(" [arg ("," arg)*] ")"
    arg      := value | NAME "=" value        # keyword arguments after positional ones
    value    := call | list | number | NAME
    list     := "[" [value ("," value)*] "]"
    number   := [+-] digits [. digits] [e [+-] digits] [unit]   # 90, -45.5, 1.5rad, 500ms

Whitespace and newlines are free; ``// ...`` and ``/* ... */`` are comments. A unit is
written attached to its number (``90deg``, ``2s``); which units a value accepts is decided
by validation (:mod:`uarm_ros.sequencing.validate`), not here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.tree import Meta

from uarm_ros.sequencing.errors import CommandError

GRAMMAR = r"""
program: [call] (";" [call])*
call: NAME "(" [arg ("," arg)*] ")"
?arg: value
    | NAME "=" value       -> kwarg
?value: call
      | "[" [value ("," value)*] "]"   -> list_value
      | QUANTITY           -> number
      | NAME               -> word
NAME: /[A-Za-z_][A-Za-z0-9_]*/
QUANTITY: /[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?([A-Za-z_][A-Za-z0-9_]*)?/
COMMENT: /\/\/[^\n]*/ | /\/\*(.|\n)*?\*\//
%ignore /\s+/
%ignore COMMENT
"""

_NUMBER = re.compile(r"([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)(.*)", re.S)


@dataclass(frozen=True)
class Span:
    """Where a piece of text sits: 1-based line and column of its first character, and of the
    character after its last one (``end_column`` is exclusive)."""

    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.line}:{self.column}"


@dataclass(frozen=True)
class Node:
    span: Span
    text: str


@dataclass(frozen=True)
class Number(Node):
    value: float
    unit: str        # "" when none was written


@dataclass(frozen=True)
class Word(Node):
    name: str


@dataclass(frozen=True)
class ListValue(Node):
    items: tuple[Value, ...]


@dataclass(frozen=True)
class Arg(Node):
    name: str | None     # None for a positional argument
    value: Value


@dataclass(frozen=True)
class Call(Node):
    name: str
    name_span: Span
    args: tuple[Arg, ...]


Value = Number | Word | ListValue | Call


@dataclass(frozen=True)
class Program(Node):
    calls: tuple[Call, ...]


def _span_of_meta(meta: Meta) -> Span:
    return Span(meta.line, meta.column, meta.end_line, meta.end_column)


def _span_of_token(tok: Token) -> Span:
    return Span(tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


class _Build(Transformer):
    def __init__(self, text: str) -> None:
        super().__init__()
        self._text = text

    def _slice(self, meta: Meta) -> str:
        return self._text[meta.start_pos:meta.end_pos]

    @v_args(meta=True)
    def program(self, meta: Meta, items: list[Call | None]) -> Program:
        calls = tuple(c for c in items if c is not None)
        if meta.empty:
            return Program(Span(1, 1, 1, 1), "", calls)
        return Program(_span_of_meta(meta), self._slice(meta), calls)

    @v_args(meta=True)
    def call(self, meta: Meta, items: list[Token | Value | Arg | None]) -> Call:
        name = items[0]
        assert isinstance(name, Token)
        args = []
        for item in items[1:]:
            if item is None:
                continue
            if isinstance(item, Arg):
                args.append(item)
            else:
                assert not isinstance(item, Token)
                args.append(Arg(item.span, item.text, None, item))
        return Call(_span_of_meta(meta), self._slice(meta), str(name), _span_of_token(name),
                    tuple(args))

    @v_args(meta=True)
    def kwarg(self, meta: Meta, items: list[Token | Value]) -> Arg:
        name, value = items
        assert isinstance(name, Token) and not isinstance(value, Token)
        return Arg(_span_of_meta(meta), self._slice(meta), str(name), value)

    @v_args(meta=True)
    def list_value(self, meta: Meta, items: list[Value | None]) -> ListValue:
        return ListValue(_span_of_meta(meta), self._slice(meta),
                         tuple(v for v in items if v is not None))

    def number(self, items: list[Token]) -> Number:
        tok = items[0]
        m = _NUMBER.fullmatch(str(tok))
        assert m is not None
        return Number(_span_of_token(tok), str(tok), float(m.group(1)), m.group(2))

    def word(self, items: list[Token]) -> Word:
        tok = items[0]
        return Word(_span_of_token(tok), str(tok), str(tok))


@cache
def _parser() -> Lark:
    return Lark(GRAMMAR, start="program", parser="lalr", propagate_positions=True,
                maybe_placeholders=True)


_TERMINALS = {
    "NAME": "a name", "QUANTITY": "a number", "LPAR": "'('", "RPAR": "')'", "COMMA": "','",
    "SEMICOLON": "';'", "EQUAL": "'='", "LSQB": "'['", "RSQB": "']'", "$END": "the end",
}


def _expected(names: set[str] | frozenset[str]) -> str:
    words = sorted({_TERMINALS.get(n, n) for n in names})
    return " or ".join(words) if words else "nothing more"


def _syntax_error(text: str, exc: UnexpectedInput) -> CommandError:
    line, column = exc.line, exc.column
    if isinstance(exc, UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        if text.startswith("/*", exc.pos_in_stream):
            return CommandError("unterminated comment: '/*' has no closing '*/'", line, column)
        return CommandError(f"unexpected character {char!r}; expected {_expected(exc.allowed)}",
                            line, column)
    if isinstance(exc, UnexpectedToken):
        # (the lark-stubs that ros-rosidl-parser's lark-parser installs lack .token)
        tok: Token = exc.token  # type: ignore[attr-defined]
        allowed = exc.accepts or exc.expected
        if tok.type == "$END":
            return CommandError(f"unexpected end of the command; expected {_expected(allowed)}",
                                *_end_position(text))
        kind = {"NAME": "name ", "QUANTITY": "number "}.get(tok.type, "")
        what = f"{kind}{str(tok)!r}"
        hint = ""
        before = text[:tok.start_pos].rstrip() if tok.start_pos is not None else ""
        if tok.type == "NAME" and before[-1:].isdigit():
            hint = " (write a unit attached to its number: 90deg, 1.5rad, 2s, 500ms)"
        elif tok.type == "NAME" and before.endswith(")"):
            hint = " (separate commands with ';' or list them in seq(...) / par(...))"
        return CommandError(f"unexpected {what}; expected {_expected(allowed)}{hint}",
                            line, column)
    if isinstance(exc, UnexpectedEOF):
        names = {str(t) for t in exc.expected}
        return CommandError(f"unexpected end of the command; expected {_expected(names)}",
                            *_end_position(text))
    return CommandError(str(exc), line, column)  # pragma: no cover - lark's other kinds


def _end_position(text: str) -> tuple[int, int]:
    lines = text.split("\n")
    return len(lines), len(lines[-1]) + 1


def parse(text: str) -> Program:
    """Parse a command text into its syntax tree; :class:`CommandError` on a syntax error."""
    if not isinstance(text, str):
        raise CommandError(f"a command is text, got {type(text).__name__}", 1, 1)
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as exc:
        raise _syntax_error(text, exc) from None
    program = _Build(text).transform(tree)
    assert isinstance(program, Program)
    return program
