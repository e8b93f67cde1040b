"""Controllers that fail on purpose, for the batch fault tests (``FILE.py:FACTORY`` specs)."""

from __future__ import annotations

import os
import signal


def raises(ctx):
    """A controller that raises at its first percept."""

    def control(percept):
        raise RuntimeError("controller failed on purpose")

    return control


def sigkill(ctx):
    """A controller that SIGKILLs its own process 0.5 s into the trial (a dead worker)."""

    def control(percept):
        if percept.t >= 0.5:
            os.kill(os.getpid(), signal.SIGKILL)
        return 0.0

    return control


def hangs(ctx):
    """A controller that stops answering 0.1 s into the trial (a worker that never ends)."""
    import time

    def control(percept):
        if percept.t >= 0.1:
            time.sleep(3600)
        return 0.0

    return control
