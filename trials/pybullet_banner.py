"""PyBullet without its banner: its C module writes "pybullet build time: ..." to the
process's stderr when it is imported. The command line (``trials.cli.main``) and the batch's
forkserver (``trials.forkserver_preload``) import it through
:func:`import_pybullet_quietly` first, so a command's error stays one line and a batch's
workers add no lines of their own. Library users who import PyBullet themselves see the
banner as usual.
"""

from __future__ import annotations

import os
import sys


def import_pybullet_quietly() -> None:
    """Import PyBullet with the process's stderr pointed at the null device: its C module
    writes its build time there on import ("pybullet build time: ..."), which would be a
    second line before a command's one-line error. Later imports find it loaded. Nothing is
    done when it is loaded already, when it is not installed (the import error comes where
    it is used), or when stderr is not a file descriptor that can be swapped."""
    if "pybullet" in sys.modules:
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
        finally:
            os.close(null)
        try:
            import pybullet  # noqa: F401
        except ImportError:
            pass
    finally:
        os.dup2(saved, 2)
        os.close(saved)
