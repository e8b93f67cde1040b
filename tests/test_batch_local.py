"""The local batch backend (trials.batch.local): why a dead worker ended, the worker count,
that each row comes back with its own trial (in order, one trial at a time with one worker),
and that a consumer that stops leaves no worker behind."""

from __future__ import annotations

import multiprocessing as mp
import signal

import pytest

from trials.batch.local import LocalBackend, death_reason
from trials.sim.config import TrialConfig


def test_death_reasons_name_the_signal_or_the_exit_code() -> None:
    assert "SIGKILL" in death_reason(-signal.SIGKILL) and "memory" in death_reason(-9)
    assert "SIGTERM" in death_reason(-signal.SIGTERM)
    assert "memory" not in death_reason(-signal.SIGTERM)
    assert "code 0" in death_reason(0)
    assert "code 3" in death_reason(3)
    assert "None" in death_reason(None)


def test_the_worker_count_is_what_was_asked_or_the_cores() -> None:
    import os

    assert LocalBackend(1).workers == 1
    assert LocalBackend(3).workers == 3
    assert LocalBackend().workers == max(1, os.cpu_count() or 1)


@pytest.mark.slow  # a forkserver and three trial processes: about 5 s
def test_one_worker_runs_the_trials_one_by_one_in_order_each_row_its_own() -> None:
    """Three truth trials that time out at 0.2, 0.4 and 0.6 s: with one worker they come back
    in the order given, each row's trial time is its own trial's timeout, and no other trial
    process is alive when a row is handed over."""
    timeouts = (0.2, 0.4, 0.6)
    tasks = [(f"t{k}", TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=t,
                                    render_frames=False))
             for k, t in enumerate(timeouts)]
    seen = []
    for tid, row in LocalBackend(1).run(tasks):
        alive = [p for p in mp.active_children() if p.name.startswith("loomlab-trial-")]
        seen.append((tid, row["status"], row["time_s"], len(alive)))
    assert [s[0] for s in seen] == ["t0", "t1", "t2"]
    for (_, status, time_s, alive), t in zip(seen, timeouts, strict=True):
        assert status == "ok" and time_s == pytest.approx(t, abs=0.05) and alive == 0
    # two workers, the first trial the longest: rows still carry their own trial's time
    tasks = [(tid, tasks[k][1]) for k, tid in ((2, "t2"), (0, "t0"), (1, "t1"))]
    rows = dict(LocalBackend(2).run(tasks))
    assert {tid: row["time_s"] for tid, row in rows.items()} == pytest.approx(
        {f"t{k}": t for k, t in enumerate(timeouts)}, abs=0.05)


def _trial_processes() -> list:
    return [p for p in mp.active_children() if p.name.startswith("loomlab-trial-")]


@pytest.mark.slow  # a forkserver and two trial processes: about 4 s
def test_a_consumer_that_stops_early_leaves_no_worker_running() -> None:
    """After the first row the consumer stops (closes the generator) while a hung trial is
    still running: closing returns promptly and the hung worker is gone."""
    import threading

    from batch_helpers import FAULTS

    quick = TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=0.2,
                        render_frames=False)
    hung = TrialConfig(scale=0.3, perception="truth", seed=2, timeout_s=60.0,
                       controller=f"{FAULTS}:hangs", render_frames=False)
    rows = LocalBackend(2).run([("hung", hung), ("quick", quick)])
    assert next(rows)[0] == "quick"
    closer = threading.Thread(target=rows.close, daemon=True)
    closer.start()
    closer.join(timeout=10.0)
    left = _trial_processes()
    for p in left:  # never leave a hung worker behind, even when the check fails
        p.kill()
    assert not closer.is_alive(), "closing the run waited for the hung trial"
    assert left == []
