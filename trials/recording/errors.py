"""The one-line error of recording and footage I/O: the message is one line, as the command
line prints it (runs of whitespace, newlines included, become one space)."""

from __future__ import annotations


class OneLineError(ValueError):
    """A ``ValueError`` whose message is one line (see the module docstring)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
