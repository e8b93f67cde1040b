"""The ``local`` backend: one worker process per trial, at most ``workers`` at a time.

A pool of long-lived workers (``concurrent.futures.ProcessPoolExecutor``) cannot say which
trial a dead worker was running (SIGKILL or the out-of-memory killer breaks the whole pool), so
each trial gets its own process from a ``forkserver`` that has imported the trial code once:
starting a trial costs a fork, not an interpreter start, and a worker that dies is exactly one
failed trial. Results come back over a pipe as each trial finishes.

Workers ignore SIGINT (and hold it while they start): on Ctrl-C the driver kills the running
workers itself (a worker whose result is still arriving included) and keeps what finished; a
worker whose driver has gone drops its result without a traceback.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any

from trials.batch.task import failed_row, run_trial_task
from trials.sim.config import TrialConfig


@functools.cache
def _context() -> Any:
    """The forkserver context, its server told once to preload the trial code and to ignore
    SIGINT (``trials.forkserver_preload``; ``multiprocessing`` keeps one forkserver per
    process whatever is cached here)."""
    context = mp.get_context("forkserver")
    context.set_forkserver_preload(["trials.forkserver_preload"])
    return context


def _worker(conn: Connection, config: TrialConfig) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    row = run_trial_task(config)
    try:
        conn.send(row)
    except BrokenPipeError:  # the driver is gone (Ctrl-C): nobody is left to tell
        pass
    conn.close()


def driver_gone_hook(exc_type: type[BaseException], exc: BaseException, tb: Any) -> None:
    """``sys.excepthook`` of the forkserver and the workers it forks: a worker forked just as
    the driver stopped (Ctrl-C) finds the pipe its trial comes through closed, and
    ``multiprocessing`` prints that ``EOFError`` (or ``BrokenPipeError``) as a traceback under
    the driver's one-line message; the worker now ends quietly. Any other error is printed as
    Python prints it."""
    if issubclass(exc_type, EOFError | BrokenPipeError):
        return
    sys.__excepthook__(exc_type, exc, tb)


def death_reason(exitcode: int | None) -> str:
    """Why a worker that sent no result ended, from its exit code."""
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name
        hint = " (killed, e.g. out of memory)" if name == "SIGKILL" else ""
        return f"worker process died: {name}{hint}"
    return f"worker process exited with code {exitcode} before returning a result"


class LocalBackend:
    """Trials in local processes (see the module docstring); ``workers``: default the
    machine's cores."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, int(workers or os.cpu_count() or 1))

    def run(self, tasks: Sequence[tuple[str, TrialConfig]]
            ) -> Iterator[tuple[str, dict[str, Any]]]:
        """Yield ``(id, row)`` for each task as it finishes."""
        ctx = _context()
        queue = list(reversed(tasks))
        running: dict[Any, tuple[str, Any, Connection]] = {}  # sentinel -> (id, process, conn)
        try:
            while queue or running:
                while queue and len(running) < self.workers:
                    tid, config = queue.pop()
                    # SIGINT held while a worker starts: a Ctrl-C then lands once the worker
                    # is in ``running`` (and killed below), never half-way through its start,
                    # which left an unkilled child printing EOFError for its missing start-up
                    # data.
                    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                    try:
                        recv, send = ctx.Pipe(duplex=False)
                        proc = ctx.Process(target=_worker, args=(send, config), daemon=True,
                                           name=f"loomlab-trial-{tid}")
                        proc.start()
                        send.close()
                        running[proc.sentinel] = (tid, proc, recv)
                    finally:
                        signal.pthread_sigmask(signal.SIG_SETMASK, held)
                conns = {c: s for s, (_, _, c) in running.items()}
                ready = wait(list(conns) + list(running))
                done = {conns[r] if r in conns else r for r in ready}
                for sentinel in done:
                    # kept in ``running`` until joined: a Ctrl-C while its result is still
                    # arriving kills it (below) rather than leaving it writing to a closed pipe
                    tid, proc, conn = running[sentinel]
                    row = None
                    try:
                        if conn.poll():
                            row = conn.recv()
                    except (EOFError, OSError):
                        row = None
                    proc.join()
                    del running[sentinel]
                    conn.close()
                    yield tid, row if row is not None else failed_row(death_reason(proc.exitcode))
        finally:  # Ctrl-C or the consumer stopped: no worker outlives the batch
            for _, proc, conn in running.values():
                proc.kill()
                proc.join()
                conn.close()
