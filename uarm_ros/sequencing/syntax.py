"""The grammar of the command language and its syntax tree, before validation.

Commands resemble C function calls (section 4.8.2)::

    program  := [call] (";" [call])*          # a(); b()  runs a, then b
    call     := NAME "(" [arg ("," arg)*] ")"
    arg      := value | NAME "=" value        # keyword arguments after positional ones
    value    := call | list | number | NAME
    list     := "[" [value ("," value)*] "]"
    number   := [+-] digits [. digits] [e [+-] digits] [unit]   # 90, -45.5, 1.5rad, 500ms
    NAME     := [A-Za-z_][A-Za-z0-9_]*        # ASCII letters, digits and _ only

Whitespace and newlines are free; ``// ...`` and ``/* ... */`` are comments (which may hold
any printable text). A unit is written attached to its number (``90deg``, ``2s``); which
units a value accepts is decided by validation (:mod:`uarm_ros.sequencing.validate`), not
here. Digits are ASCII: ``９０`` is refused where it stands.

The parser is a hand-written recursive descent over one regular-expression tokenizer: its
work is linear in the text and it enforces the limits of :mod:`.limits` as it reads (the
text's length and characters first, then nesting depth and item counts), so a refused text
costs no more than the prefix read up to the limit.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

from uarm_ros.sequencing.errors import CommandError
from uarm_ros.sequencing.limits import (
    MAX_CHARS,
    MAX_DEFINITION_FILE_CHARS,
    MAX_DEPTH,
    MAX_ITEMS,
    check_text,
    describe_character,
    excerpt,
)


@dataclass(frozen=True)
class Span:
    """Where a piece of text sits: 1-based line and column of its first character, and of the
    character after its last one (``end_column`` is exclusive). A node that came from a
    command definition (:mod:`.definitions`) sits at the call the user wrote, and
    ``origin`` says where in the definitions file it was written."""

    line: int
    column: int
    end_line: int
    end_column: int
    origin: str = ""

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


def unparse(node: Value | Arg) -> str:
    """A value or argument written out as the parser reads it (one space after commas;
    numbers as they were written): how an expanded definition shows in statuses."""
    if isinstance(node, Number):
        return node.text
    if isinstance(node, Word):
        return node.name
    if isinstance(node, ListValue):
        return "[" + ", ".join(unparse(v) for v in node.items) + "]"
    if isinstance(node, Arg):
        return unparse(node.value) if node.name is None else f"{node.name}={unparse(node.value)}"
    return f"{node.name}(" + ", ".join(unparse(a) for a in node.args) + ")"


_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<comment>//[^\n]*|/\*.*?\*/)
  | (?P<QUANTITY>(?P<num>[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)
                 (?P<unit>[A-Za-z_][A-Za-z0-9_]*)?)
  | (?P<NAME>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<punct>[()\[\],;=])
  | (?P<other>.)
""", re.S | re.X)
_PUNCT = {"(": "LPAR", ")": "RPAR", ",": "COMMA", ";": "SEMICOLON", "=": "EQUAL",
          "[": "LSQB", "]": "RSQB"}
_END = "$END"
T = TypeVar("T")
_VALUE_START = ("LSQB", "NAME", "QUANTITY")

_TERMINALS = {
    "NAME": "a name", "QUANTITY": "a number", "LPAR": "'('", "RPAR": "')'", "COMMA": "','",
    "SEMICOLON": "';'", "EQUAL": "'='", "LSQB": "'['", "RSQB": "']'", _END: "the end",
}


def _expected(names: tuple[str, ...]) -> str:
    words = sorted({_TERMINALS.get(n, n) for n in names})
    return " or ".join(words) if words else "nothing more"


class _Token(NamedTuple):
    """One token: its kind (a terminal name), text, offsets, 1-based line and column
    (a token never spans lines), and for a number its value and unit."""

    kind: str
    text: str
    start: int
    end: int
    line: int
    column: int
    number: float = 0.0
    unit: str = ""

    @property
    def end_column(self) -> int:
        return self.column + (self.end - self.start)

    @property
    def span(self) -> Span:
        return Span(self.line, self.column, self.line, self.end_column)


def _tokens(text: str) -> Iterator[_Token]:
    """The tokens of ``text`` as the parser asks for them, and a final end token. A
    character no token starts with is a token of kind ``OTHER``, which the parser accepts
    nowhere (its error names the character and what the parser expected there)."""
    line, line_start = 1, 0
    punct = _PUNCT
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup
        start, end = m.span()
        if kind == "space" or kind == "comment":
            newlines = text.count("\n", start, end)
            if newlines:
                line += newlines
                line_start = text.rindex("\n", start, end) + 1
        elif kind == "punct":
            tok = m.group()
            yield _Token(punct[tok], tok, start, end, line, start - line_start + 1)
        elif kind == "QUANTITY":
            yield _Token(kind, m.group(), start, end, line, start - line_start + 1,
                         float(m.group("num")), m.group("unit") or "")
        else:
            yield _Token("OTHER" if kind == "other" else "NAME", m.group(), start, end, line,
                         start - line_start + 1)
    end = len(text)
    yield _Token(_END, "", end, end, line, end - line_start + 1)


class _Tokens:
    """The tokens read so far, read on as the parser looks further: a text refused at a
    limit costs no more than its prefix up to there."""

    def __init__(self, text: str) -> None:
        self._it = _tokens(text)
        self._seen: list[_Token] = []

    def __getitem__(self, i: int) -> _Token:
        seen = self._seen
        while len(seen) <= i:
            seen.append(next(self._it))
        return seen[i]

    def __len__(self) -> int:
        return len(self._seen)


class _Parser:
    """Recursive descent over the tokens (the grammar of the module docstring)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _Tokens(text)
        self.i = 0
        self.depth = 0

    # ------------------------------------------------------------ helpers
    def error(self, tok: _Token, expected: tuple[str, ...]) -> CommandError:
        """The syntax error at ``tok`` where one of ``expected`` was allowed."""
        text = self.text
        if tok.kind == "OTHER":
            if text.startswith("/*", tok.start):
                return CommandError("unterminated comment: '/*' has no closing '*/'",
                                    tok.line, tok.column)
            char = tok.text
            hint = ""
            if not char.isascii():
                what = "digit" if char.isdigit() else "character"
                hint = (f" ({describe_character(char)}, a non-ASCII {what}: names and "
                        "numbers are written in ASCII letters and digits)")
            return CommandError(f"unexpected character {char!r}{hint}; expected "
                                f"{_expected(expected)}", tok.line, tok.column)
        if tok.kind == _END:
            return CommandError(f"unexpected end of the command; expected "
                                f"{_expected(expected)}", tok.line, tok.column)
        kind = {"NAME": "name ", "QUANTITY": "number "}.get(tok.kind, "")
        what = f"{kind}{excerpt(tok.text)!r}"
        hint = ""
        before = text[:tok.start].rstrip()
        if tok.kind == "NAME" and before[-1:].isdigit():
            hint = " (write a unit attached to its number: 90deg, 1.5rad, 2s, 500ms)"
        elif tok.kind == "NAME" and before.endswith(")"):
            hint = " (separate commands with ';' or list them in seq(...) / par(...))"
        return CommandError(f"unexpected {what}; expected {_expected(expected)}{hint}",
                            tok.line, tok.column)

    def span(self, first: _Token, last: _Token) -> Span:
        return Span(first.line, first.column, last.line, last.end_column)

    def slice(self, first: _Token, last: _Token) -> str:
        return self.text[first.start:last.end]

    def enter(self, tok: _Token) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise CommandError(f"calls and lists are nested deeper than {MAX_DEPTH} levels, "
                               "the limit", tok.line, tok.column)

    def count(self, n: int, tok: _Token, what: str) -> None:
        if n > MAX_ITEMS:
            raise CommandError(f"more than {MAX_ITEMS} {what}, the limit", tok.line, tok.column)

    # ------------------------------------------------------------ rules
    def program(self) -> Program:
        toks = self.toks
        calls: list[Call] = []
        while True:
            tok = toks[self.i]
            if tok.kind == "NAME":
                calls.append(self.call())
                self.count(len(calls), tok, "commands separated by ';'")
                tok = toks[self.i]
                if tok.kind == _END:
                    break
                if tok.kind != "SEMICOLON":
                    raise self.error(tok, ("SEMICOLON", _END))
            elif tok.kind == _END:
                break
            elif tok.kind != "SEMICOLON":
                raise self.error(tok, ("NAME", "SEMICOLON", _END))
            self.i += 1
        if self.i == 0:
            return Program(Span(1, 1, 1, 1), "", ())
        first, last = toks[0], toks[self.i - 1]
        return Program(self.span(first, last), self.slice(first, last), tuple(calls))

    def items(self, close: str, item: Callable[[tuple[str, ...]], T], what: str
              ) -> tuple[list[T], _Token]:
        """The comma-separated items after an opening token (``self.i`` on the first), up
        to the ``close`` token; the items and that token (``self.i`` after it)."""
        toks = self.toks
        items: list[T] = []
        tok = toks[self.i]
        if tok.kind != close:
            expected: tuple[str, ...] = (close, *_VALUE_START)
            while True:
                items.append(item(expected))
                self.count(len(items), tok, what)
                tok = toks[self.i]
                if tok.kind == close:
                    break
                if tok.kind != "COMMA":
                    raise self.error(tok, ("COMMA", close))
                self.i += 1
                tok = toks[self.i]
                expected = _VALUE_START
        self.i += 1
        self.depth -= 1
        return items, tok

    def call(self) -> Call:
        toks = self.toks
        name = toks[self.i]
        lpar = toks[self.i + 1]
        if lpar.kind != "LPAR":
            raise self.error(lpar, ("LPAR",))
        self.enter(lpar)
        self.i += 2
        args, rpar = self.items("RPAR", self.arg, "arguments in one call")
        return Call(self.span(name, rpar), self.slice(name, rpar), name.text, name.span,
                    tuple(args))

    def arg(self, expected: tuple[str, ...]) -> Arg:
        toks = self.toks
        tok = toks[self.i]
        if tok.kind == "NAME":
            after = toks[self.i + 1]
            if after.kind == "EQUAL":
                self.i += 2
                value = self.value(_VALUE_START)
                last = toks[self.i - 1]
                return Arg(self.span(tok, last), self.slice(tok, last), tok.text, value)
            if after.kind not in ("LPAR", "COMMA", "RPAR"):
                raise self.error(after, ("LPAR", "EQUAL", "COMMA", "RPAR"))
        value = self.value(expected)
        return Arg(value.span, value.text, None, value)

    def value(self, expected: tuple[str, ...]) -> Value:
        toks = self.toks
        tok = toks[self.i]
        kind = tok.kind
        if kind == "QUANTITY":
            self.i += 1
            return Number(tok.span, tok.text, tok.number, tok.unit)
        if kind == "NAME":
            if toks[self.i + 1].kind == "LPAR":
                return self.call()
            self.i += 1
            return Word(tok.span, tok.text, tok.text)
        if kind == "LSQB":
            return self.list_value()
        raise self.error(tok, expected)

    def list_value(self) -> ListValue:
        first = self.toks[self.i]
        self.enter(first)
        self.i += 1
        items, rsqb = self.items("RSQB", self.value, "items in one list")
        return ListValue(self.span(first, rsqb), self.slice(first, rsqb), tuple(items))


@dataclass(frozen=True)
class Definition(Node):
    """``define NAME(p1, ..., pk) = call``: a command of the user's (:mod:`.definitions`)."""

    name: str
    name_span: Span
    params: tuple[str, ...]
    param_spans: tuple[Span, ...]
    body: Call


class _DefinitionParser(_Parser):
    """A file of definitions: ``(define NAME "(" [NAME ("," NAME)*] ")" "=" call [";"])*``."""

    def error(self, tok: _Token, expected: tuple[str, ...]) -> CommandError:
        err = super().error(tok, expected)
        if tok.kind != _END:
            return err
        return CommandError(err.message.replace("end of the command", "end of the file"),
                            err.line, err.column)

    def definitions(self) -> list[Definition]:
        toks = self.toks
        out: list[Definition] = []
        while True:
            tok = toks[self.i]
            if tok.kind == _END:
                return out
            if tok.kind == "SEMICOLON":
                self.i += 1
                continue
            if tok.kind != "NAME" or tok.text != "define":
                if tok.kind == "NAME":
                    raise CommandError(f"expected 'define NAME(parameters) = command', got "
                                       f"{excerpt(tok.text)!r}", tok.line, tok.column)
                raise self.error(tok, ("NAME",))
            out.append(self.definition())
            self.count(len(out), tok, "definitions in one file")

    def definition(self) -> Definition:
        toks = self.toks
        first = toks[self.i]
        name = toks[self.i + 1]
        if name.kind != "NAME":
            raise self.error(name, ("NAME",))
        lpar = toks[self.i + 2]
        if lpar.kind != "LPAR":
            raise self.error(lpar, ("LPAR",))
        self.i += 3
        params: list[_Token] = []
        tok = toks[self.i]
        if tok.kind != "RPAR":
            while True:
                tok = toks[self.i]
                if tok.kind != "NAME":
                    raise self.error(tok, ("NAME",) if params else ("NAME", "RPAR"))
                params.append(tok)
                self.count(len(params), tok, "parameters of one definition")
                self.i += 1
                tok = toks[self.i]
                if tok.kind == "RPAR":
                    break
                if tok.kind != "COMMA":
                    raise self.error(tok, ("COMMA", "RPAR"))
                self.i += 1
        self.i += 1
        equal = toks[self.i]
        if equal.kind != "EQUAL":
            raise self.error(equal, ("EQUAL",))
        self.i += 1
        head = toks[self.i]
        if head.kind != "NAME":
            raise self.error(head, ("NAME",))
        body = self.call()
        last = toks[self.i - 1]
        if last.end - head.start > MAX_CHARS:
            raise CommandError(f"the body of {name.text} has {last.end - head.start} characters; "
                               f"a command's limit is {MAX_CHARS}", head.line, head.column)
        return Definition(self.span(first, last), self.slice(first, last), name.text, name.span,
                          tuple(p.text for p in params), tuple(p.span for p in params), body)


def parse_definitions(text: str) -> list[Definition]:
    """Parse a file of command definitions (grammar of :class:`Definition`, comments and
    whitespace as in commands); :class:`CommandError` with the line and column in the file."""
    check_text(text, MAX_DEFINITION_FILE_CHARS, "the definitions file")
    return _DefinitionParser(text).definitions()


def parse(text: str) -> Program:
    """Parse a command text into its syntax tree; :class:`CommandError` on a syntax error or
    a text beyond the limits of :mod:`.limits`."""
    if not isinstance(text, str):
        raise CommandError(f"a command is text, got {type(text).__name__}", 1, 1)
    check_text(text)
    return _Parser(text).program()
