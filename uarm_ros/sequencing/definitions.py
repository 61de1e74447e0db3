"""Composite commands: the user's definitions, expanded into the language's own commands
before validation (section 4.8.2: "high-level commands are defined as combinations of
atomic tasks").

A definitions file (``config/commands/*.def``) holds definitions such as::

    // pick up at x: there, a pause, back home
    define pick(x) = seq(ptp(x, 0, 0), wait(0.5), ptp(0, 0, 0))
    define tour(a, b) = seq(pick(a), pick(b))

The body is one command, in the language of :mod:`.syntax`; a parameter stands for a value
(a number, a list, a name such as ``cubic``, or a command) wherever a value can be written.
A call such as ``pick(30)`` or ``pick(x=30)`` is replaced by its body with the parameters
substituted, and the result is validated as if the user had written it: angles, limits,
units and the parallel rule are checked on the expanded tree. So are the command limits of
:mod:`.limits`: the expanded command, written out, must keep :data:`~.limits.MAX_CHARS`
characters and :data:`~.limits.MAX_DEPTH` levels (a definition cannot make a command
longer or deeper than one a user could send); calls and lists keep their item counts.

Refused when the file is loaded, with the file, line and column: syntax errors; a name of
the language's own commands; a name defined twice (in one file or in two); a parameter
named twice; a call of an unknown command or of a definition with the wrong number of
arguments; a recursive definition (one that calls itself, directly or through others).
A validation error inside an expanded body points at the user's call and says where in
the definitions file the offending part was written. Pure Python.
"""

from __future__ import annotations

import difflib
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from uarm_ros.sequencing.errors import CommandError
from uarm_ros.sequencing.limits import MAX_CHARS, MAX_DEPTH, excerpt
from uarm_ros.sequencing.syntax import (
    Arg,
    Call,
    Definition,
    ListValue,
    Number,
    Program,
    Span,
    Value,
    Word,
    parse_definitions,
)


class DefinitionError(CommandError):
    """A definitions file that cannot be used: ``str(error)`` is ``"FILE, line L, column C:
    message"`` (``source`` is the file)."""

    def __init__(self, message: str, source: str, line: int, column: int) -> None:
        super().__init__(message, line, column)
        self.source = source
        self.args = (f"{source}, line {line}, column {column}: {message}",)


@dataclass(frozen=True)
class UserCommand:
    """One definition and the file it was read from."""

    definition: Definition
    source: str

    @property
    def name(self) -> str:
        return self.definition.name

    @property
    def params(self) -> tuple[str, ...]:
        return self.definition.params

    def where(self, span: Span) -> str:
        return f"{self.source}, line {span.line}, column {span.column}"


def _calls(value: Value | Arg) -> Iterable[Call]:
    """Every call in a value, outermost first."""
    if isinstance(value, Arg):
        yield from _calls(value.value)
    elif isinstance(value, Call):
        yield value
        for arg in value.args:
            yield from _calls(arg.value)
    elif isinstance(value, ListValue):
        for item in value.items:
            yield from _calls(item)


class Definitions:
    """A set of user commands (see the module docstring); immutable, so that a reload
    swaps the whole set at once."""

    def __init__(self, commands: Mapping[str, UserCommand] | None = None) -> None:
        self._commands: dict[str, UserCommand] = dict(commands or {})

    def __contains__(self, name: object) -> bool:
        return name in self._commands

    def __len__(self) -> int:
        return len(self._commands)

    def __getitem__(self, name: str) -> UserCommand:
        return self._commands[name]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._commands))

    # ------------------------------------------------------------ reading
    @classmethod
    def parse(cls, text: str, source: str, builtins: Collection[str] | None = None
              ) -> Definitions:
        """The definitions of one file's ``text`` (``source`` names it in errors), checked
        against the language's commands ``builtins`` (default: every command of
        :mod:`.validate`)."""
        return cls().merged([(text, source)], builtins)

    @classmethod
    def load(cls, paths: Sequence[str | Path], builtins: Collection[str] | None = None
             ) -> Definitions:
        """The definitions of the files ``paths``, checked together (one may call another's);
        :class:`DefinitionError` for the first problem, OSError for a file not read."""
        return cls().merged([(Path(p).read_text(encoding="utf-8"), str(p)) for p in paths],
                            builtins)

    def merged(self, files: Sequence[tuple[str, str]], builtins: Collection[str] | None = None
               ) -> Definitions:
        """These definitions and those of ``files`` (text, source) as one checked set."""
        if builtins is None:
            from uarm_ros.sequencing.validate import BUILDERS
            builtins = BUILDERS
        commands = dict(self._commands)
        for text, source in files:
            try:
                parsed = parse_definitions(text)
            except CommandError as exc:
                raise DefinitionError(exc.message, source, exc.line, exc.column) from None
            for d in parsed:
                self._check_head(d, source, builtins, commands)
                commands[d.name] = UserCommand(d, source)
        out = Definitions(commands)
        for cmd in commands.values():
            out._check_calls(cmd, builtins)
        out._check_recursion()
        return out

    @staticmethod
    def _check_head(d: Definition, source: str, builtins: Collection[str],
                    commands: Mapping[str, UserCommand]) -> None:
        span = d.name_span
        if d.name in builtins:
            raise DefinitionError(f"{d.name} is a command of the language; a definition needs "
                                  "a name of its own", source, span.line, span.column)
        seen = commands.get(d.name)
        if seen is not None:
            raise DefinitionError(f"{d.name} is defined twice: first at "
                                  f"{seen.where(seen.definition.name_span)}", source, span.line,
                                  span.column)
        for k, p in enumerate(d.params):
            if p in d.params[:k]:
                ps = d.param_spans[k]
                raise DefinitionError(f"{d.name}: parameter {p} is named twice", source,
                                      ps.line, ps.column)

    def _check_calls(self, cmd: UserCommand, builtins: Collection[str]) -> None:
        d = cmd.definition
        for call in _calls(d.body):
            s = call.name_span
            if call.name in d.params:
                raise DefinitionError(f"{d.name}: parameter {call.name} is a value, not a "
                                      f"command; write {call.name} alone to pass a command",
                                      cmd.source, s.line, s.column)
            if call.name in builtins:
                continue
            other = self._commands.get(call.name)
            if other is None:
                known = [*builtins, *self._commands]
                near = difflib.get_close_matches(call.name, known, n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                raise DefinitionError(f"{d.name}: unknown command {excerpt(call.name)!r}{hint}",
                                      cmd.source, s.line, s.column)
            try:
                _bind(call, other)
            except CommandError as exc:
                raise DefinitionError(f"{d.name}: {exc.message}", cmd.source, exc.line,
                                      exc.column) from None

    def _check_recursion(self) -> None:
        """Refuse a cycle of calls between definitions, at the call that closes it."""
        done: set[str] = set()

        def visit(name: str, path: list[tuple[str, Call]]) -> None:
            if name in done:
                return
            cmd = self._commands[name]
            for call in _calls(cmd.definition.body):
                if call.name not in self._commands:
                    continue
                chain = [*path, (name, call)]
                names = [n for n, _ in chain]
                if call.name in names:
                    loop = chain[names.index(call.name):]
                    steps = ", ".join(f"{n} calls {c.name} ({self._commands[n].where(c.name_span)})"
                                      for n, c in loop)
                    s = call.name_span
                    raise DefinitionError(f"recursive definition: {steps}; a definition cannot "
                                          "call itself, directly or through others",
                                          cmd.source, s.line, s.column)
                visit(call.name, chain)
            done.add(name)

        for name in sorted(self._commands):
            visit(name, [])

    # ------------------------------------------------------------ expansion
    def expand(self, program: Program) -> Program:
        """``program`` with every call of a definition replaced by its body (parameters
        substituted), recursively; :class:`CommandError` at the user's call when the
        arguments do not fit or the expansion exceeds a command limit."""
        if not self._commands or not any(c.name in self._commands
                                         for top in program.calls for c in _calls(top)):
            return program
        ex = _Expander(self._commands)
        calls = []
        for call in program.calls:
            ex.top = call.span
            out = ex.value(call, 1, call.span)
            assert isinstance(out, Call)
            calls.append(out)
        written = sum(len(c.text) for c in calls) + 2 * (len(calls) - 1)
        if written > MAX_CHARS:
            raise CommandError(f"the command expanded from its definitions has {written} "
                               f"characters; the limit of a command is {MAX_CHARS} (a definition "
                               "cannot make a command longer than one could be written)",
                               program.span.line, program.span.column)
        return Program(program.span, program.text, tuple(calls))


def _bind(call: Call, cmd: UserCommand) -> dict[str, Value]:
    """The arguments of a call of ``cmd`` by parameter name; CommandError at the argument."""
    d = cmd.definition
    usage = f"{d.name}({', '.join(d.params)})"
    out: dict[str, Value] = {}
    keyword = False
    for k, arg in enumerate(call.args):
        if arg.name is None:
            if keyword:
                raise CommandError(f"{d.name}: a positional argument cannot follow a keyword "
                                   f"argument; usage: {usage}", arg.span.line, arg.span.column)
            if k >= len(d.params):
                raise CommandError(f"{d.name}: too many arguments ({len(d.params)}); usage: "
                                   f"{usage}", arg.span.line, arg.span.column)
            out[d.params[k]] = arg.value
            continue
        keyword = True
        if arg.name not in d.params:
            raise CommandError(f"{d.name}: unknown keyword {excerpt(arg.name)!r}; its "
                               f"parameters: {', '.join(d.params) or 'none'}", arg.span.line,
                               arg.span.column)
        if arg.name in out:
            raise CommandError(f"{d.name}: {arg.name} given twice", arg.span.line,
                               arg.span.column)
        out[arg.name] = arg.value
    missing = [p for p in d.params if p not in out]
    if missing:
        end = call.span
        raise CommandError(f"{d.name}: missing {', '.join(missing)}; usage: {usage}",
                           end.end_line, max(end.end_column - 1, 1))
    return out


class _Expander:
    """One expansion: a node budget (every node of the result is at least one character of
    its written form, so more than MAX_CHARS nodes cannot be a command) and the depth."""

    def __init__(self, commands: Mapping[str, UserCommand]) -> None:
        self.commands = commands
        self.nodes = 0
        self.top = Span(1, 1, 1, 1)         # the user's top-level call being expanded

    def count(self) -> None:
        at = self.top
        self.nodes += 1
        if self.nodes > MAX_CHARS:
            raise CommandError(f"the command expanded from its definitions has more than "
                               f"{MAX_CHARS} values; the limit of a command is {MAX_CHARS} "
                               "characters (a definition cannot make a command longer than "
                               "one could be written)", at.line, at.column)

    def value(self, v: Value, depth: int, site: Span) -> Value:
        """``v`` expanded, at nesting ``depth`` (calls and lists count), inside the user's
        call at ``site``. The load refused cycles, and the depth limit would stop one."""
        self.count()
        if isinstance(v, Number | Word):
            return v
        if depth > MAX_DEPTH:
            at = v.span
            raise CommandError(f"calls and lists are nested deeper than {MAX_DEPTH} levels, the "
                               "limit, once the definitions are expanded"
                               + (f" (at {at.origin})" if at.origin else ""), at.line, at.column)
        if isinstance(v, ListValue):
            items = tuple(self.value(i, depth + 1, site) for i in v.items)
            return ListValue(v.span, "[" + ", ".join(i.text for i in items) + "]", items)
        cmd = self.commands.get(v.name)
        if cmd is None:
            args = tuple(self._arg(a, depth + 1, site) for a in v.args)
            text = f"{v.name}(" + ", ".join(a.text for a in args) + ")"
            if len(text) > MAX_CHARS:
                self.nodes = MAX_CHARS      # the same refusal as for too many values
                self.count()
            return Call(v.span, text, v.name, v.name_span, args)
        values = _bind(v, cmd)
        here = v.span if not v.span.origin else site
        outer = f", called from {v.span.origin}" if v.span.origin else ""
        body = _substitute(cmd.definition.body, values, cmd, here, outer)
        return self.value(body, depth, here)

    def _arg(self, a: Arg, depth: int, site: Span) -> Arg:
        value = self.value(a.value, depth, site)
        text = value.text if a.name is None else f"{a.name}={value.text}"
        return Arg(a.span if a.name is not None else value.span, text, a.name, value)


def _substitute(body: Value, values: Mapping[str, Value], cmd: UserCommand, site: Span,
                outer: str) -> Value:
    """The body with its parameters replaced by the call's values; its own nodes placed at
    the user's call (``site``) with their place in the definitions file as ``origin``."""

    def at(span: Span) -> Span:
        return Span(site.line, site.column, site.end_line, site.end_column,
                    f"the definition of {cmd.name}, {cmd.where(span)}{outer}")

    def sub(v: Value) -> Value:
        if isinstance(v, Word):
            if v.name in values:
                return values[v.name]
            return Word(at(v.span), v.text, v.name)
        if isinstance(v, Number):
            return Number(at(v.span), v.text, v.value, v.unit)
        if isinstance(v, ListValue):
            return ListValue(at(v.span), v.text, tuple(sub(i) for i in v.items))
        args = tuple(Arg(at(a.span), a.text, a.name, sub(a.value)) for a in v.args)
        return Call(at(v.span), v.text, v.name, at(v.name_span), args)

    return sub(body)
