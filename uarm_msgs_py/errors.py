"""Errors of the interface package."""


class MessageError(ValueError):
    """A message or JSON payload does not follow the graph's interface; the message says
    which field is wrong and what is allowed."""
