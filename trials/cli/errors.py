"""How the command line reports a failure: one line on stderr, exit status 1.

Every input boundary of loomlab (world files, camera YAML, odometry CSV, recordings, ``--set``
values, output paths) raises an error of its own that is a :class:`ValueError` naming the file,
the field or row and the reason; file-system failures are :class:`OSError`. Both are *input
errors*: :func:`report` prints them as ``loomlab COMMAND: error: MESSAGE`` on one line.

Anything else is a bug in loomlab: it is reported in one line too, saying so and pointing to
``--debug``, which re-raises it with its traceback.
"""

from __future__ import annotations

import logging
import re
import sys
from typing import TextIO

log = logging.getLogger("loomlab")

#: the longest message printed (longer ones are cut, with an ellipsis)
MAX_MESSAGE_CHARS = 600


def one_line(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` with every run of whitespace (newlines included) collapsed to one space, cut to
    ``limit`` characters."""
    flat = re.sub(r"\s+", " ", str(text)).strip()
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def is_input_error(exc: BaseException) -> bool:
    """True for the errors of a bad input (see the module docstring)."""
    return isinstance(exc, ValueError | OSError)


def describe(command: str, exc: BaseException) -> str:
    """The one line :func:`report` prints for ``exc``."""
    if is_input_error(exc):
        msg = str(exc)
        if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
            msg = f"{exc.filename}: {exc.strerror}"
        return f"loomlab {command}: error: {one_line(msg)}"
    what = one_line(f"{type(exc).__name__}: {exc}", 300)
    return (f"loomlab {command}: internal error (a bug in loomlab): {what}; "
            f"run again with --debug for the traceback")


def report(command: str, exc: BaseException, stream: TextIO | None = None) -> int:
    """Print the one line of ``exc`` to ``stream`` (stderr) and return the exit status, 1."""
    log.debug("error", exc_info=exc)
    stream = sys.stderr if stream is None else stream
    stream.write(describe(command, exc) + "\n")
    return 1
