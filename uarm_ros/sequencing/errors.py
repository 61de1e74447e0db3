"""Errors of the command language and of the robot behind the executor."""

from __future__ import annotations


class CommandError(ValueError):
    """A command text that cannot be parsed or validated.

    ``line`` and ``column`` (1-based) point at the offending character; ``message`` says what
    is wrong and what is allowed; ``str(error)`` is ``"line L, column C: message"``.
    """

    def __init__(self, message: str, line: int, column: int) -> None:
        super().__init__(f"line {line}, column {column}: {message}")
        self.message = message
        self.line = line
        self.column = column

    def pointer(self, text: str) -> str:
        """The offending source line with a caret under the column, for terminals."""
        lines = text.split("\n")            # the parser counts lines at line feeds
        src = lines[self.line - 1].rstrip("\r") if 0 < self.line <= len(lines) else ""
        return f"{src}\n{' ' * max(self.column - 1, 0)}^"


class RobotError(RuntimeError):
    """The robot refused or could not do what a task asked; the task fails with this message."""
