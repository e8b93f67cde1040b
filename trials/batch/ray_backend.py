"""The ``ray`` backend (``pip install 'loomlab[ray]'``): each trial a Ray task with one CPU.

It connects to an existing cluster (``address``, else the ``RAY_ADDRESS`` environment
variable) or starts a local Ray with ``workers`` CPUs. Tasks are not retried: a trial that
raises returns its failed row like a local one, and a worker that dies (SIGKILL, out of memory)
surfaces as a Ray error that becomes the trial's failed row. Rows come back as tasks finish;
the driver writes every file, so workers need no shared file system (only the same
``pip install`` and any world or plug-in files the configs name).
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator, Sequence
from typing import Any

from trials.batch.task import failed_row, run_trial_task
from trials.sim.config import TrialConfig


class BackendError(ValueError):
    """A backend that cannot start (Ray missing, cluster unreachable); names the cause."""


def _check_reachable(address: str) -> None:
    """A plain TCP connect to ``HOST:PORT`` (or ``ray://HOST:PORT``) with a 3 s timeout, so an
    unreachable cluster is one error line instead of Ray's retries."""
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise BackendError(f"--address {address!r}: expected HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=3.0):
            pass
    except OSError as exc:
        raise BackendError(f"--address {address}: cannot reach a Ray cluster there "
                           f"({exc.strerror or exc})") from None


class RayBackend:
    """Trials as Ray tasks (see the module docstring)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise BackendError("the ray backend needs Ray: pip install 'loomlab[ray]'") from None
        self.ray = ray
        self.workers = workers
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self._started = False

    def start(self) -> None:
        """Connect or start Ray (raises :class:`BackendError` before any trial)."""
        ray = self.ray
        if ray.is_initialized():
            return
        if self.address not in (None, "auto", "local"):
            _check_reachable(self.address)
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "configure_logging": False}
        if self.address in (None, "local"):
            kwargs["num_cpus"] = int(self.workers or os.cpu_count() or 1)
        else:
            kwargs["address"] = self.address
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise BackendError(f"ray: cannot connect to {self.address or 'a local Ray'}: "
                               f"{str(exc).splitlines()[0] if str(exc) else exc}") from None
        self._started = True

    def stop(self) -> None:
        """Shut Ray down if this backend started or connected it."""
        if self._started:
            self.ray.shutdown()
            self._started = False

    def run(self, tasks: Sequence[tuple[str, TrialConfig]]
            ) -> Iterator[tuple[str, dict[str, Any]]]:
        """Yield ``(id, row)`` for each task as it finishes (at most ``workers`` in flight
        when given, else as many as the cluster schedules)."""
        ray = self.ray
        self.start()
        remote = ray.remote(num_cpus=1, max_retries=0)(run_trial_task)
        limit = self.workers or len(tasks) or 1
        queue = list(reversed(tasks))
        pending: dict[Any, str] = {}
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    tid, config = queue.pop()
                    pending[remote.remote(config)] = tid
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    tid = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                        row = failed_row(f"ray worker died: {type(exc).__name__}: {first}")
                    yield tid, row
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
