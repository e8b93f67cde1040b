"""Batch backends: speed-up with 2 workers against 1, and the cost per trial of dispatching
and collecting a trial against calling it directly.

Eight truth trials in the default corridor (seeds 0-7, about 12 simulated seconds each) run
four ways: directly in this process, one after the other (``run_trial_task``, what a worker
calls); through the ``local`` backend with 1 and 2 workers; through the ``ray`` backend (a
local Ray with 2 CPUs, warmed up by one task per worker first) with 1 and 2 tasks in flight.

- ``speedup_local_2``, ``speedup_ray_2``: wall time with 1 worker over wall time with 2
  (targets 1.8 and 1.6 on 2 free cores);
- ``overhead_ms_per_trial``: per backend, (1-worker wall time - direct wall time) / trials:
  process start or task dispatch, pickling, result collection and the atomic file writes;
- ``ray_start_s``: starting the local Ray and warming its workers.

The machine is shared: other work on its 2 cores lowers every speed-up. ``--repeats N`` runs
everything N times and reports the figures of the last run and each figure's range.

    .venv/bin/python bench/batch.py [--repeats N] [--no-ray]
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the trials package: drop this folder from the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import logging
import tempfile
import time
from dataclasses import replace

from trials.batch.runner import run_batch
from trials.batch.task import run_trial_task
from trials.sim.config import TrialConfig

N_TRIALS = 8


def configs() -> list[TrialConfig]:
    base = TrialConfig(perception="truth", render_frames=False)
    return [replace(base, seed=s) for s in range(N_TRIALS)]


def timed_batch(backend, workers: int, root: Path) -> float:
    out = Path(tempfile.mkdtemp(dir=root))
    t0 = time.perf_counter()
    result = run_batch(configs(), backend, workers=workers, out=out, plots=False)
    wall = time.perf_counter() - t0
    assert result.ran == N_TRIALS and all(r["status"] == "ok" for r in result.rows)
    return wall


def one_run(root: Path, ray_backend) -> dict[str, float]:
    t0 = time.perf_counter()
    for c in configs():
        run_trial_task(c)
    direct = time.perf_counter() - t0
    local1 = timed_batch("local", 1, root)
    local2 = timed_batch("local", 2, root)
    fig = {"direct_s": direct, "local_1_s": local1, "local_2_s": local2,
           "speedup_local_2": local1 / local2,
           "overhead_ms_local": 1000.0 * (local1 - direct) / N_TRIALS}
    if ray_backend is not None:
        ray_backend.workers = 1
        ray1 = timed_batch(ray_backend, 1, root)
        ray_backend.workers = 2
        ray2 = timed_batch(ray_backend, 2, root)
        fig.update(ray_1_s=ray1, ray_2_s=ray2, speedup_ray_2=ray1 / ray2,
                   overhead_ms_ray=1000.0 * (ray1 - direct) / N_TRIALS)
    return fig


class _KeptRay:
    """The ray backend kept running across batches (``stop`` is a no-op until ``close``)."""

    def __init__(self) -> None:
        from trials.batch.ray_backend import RayBackend

        self.inner = RayBackend(workers=2)
        t0 = time.perf_counter()
        self.inner.start()
        ray = self.inner.ray
        warm = ray.remote(num_cpus=1)(run_trial_task)  # imports the trial code in each worker
        ray.get([warm.remote(replace(configs()[0], timeout_s=0.1)) for _ in range(2)])
        self.start_s = time.perf_counter() - t0
        self.workers = 2

    def run(self, tasks):
        self.inner.workers = self.workers
        return self.inner.run(tasks)

    def close(self) -> None:
        self.inner.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--no-ray", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    ray_backend = None
    if not args.no_ray:
        try:
            ray_backend = _KeptRay()
        except ImportError:
            ray_backend = None
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            runs.append(one_run(Path(tmp), ray_backend))
    if ray_backend is not None:
        ray_backend.close()
    last = runs[-1]
    out = {"trials": N_TRIALS, "speedup_local_2": round(last["speedup_local_2"], 3),
           "speedup_ray_2": round(last["speedup_ray_2"], 3) if "speedup_ray_2" in last
           else None,
           "overhead_ms_per_trial": {"local": round(last["overhead_ms_local"], 1),
                                     "ray": round(last["overhead_ms_ray"], 1)
                                     if "overhead_ms_ray" in last else None},
           "direct_s": round(last["direct_s"], 2), "local_1_s": round(last["local_1_s"], 2),
           "local_2_s": round(last["local_2_s"], 2)}
    if ray_backend is not None:
        out.update(ray_1_s=round(last["ray_1_s"], 2), ray_2_s=round(last["ray_2_s"], 2),
                   ray_start_s=round(ray_backend.start_s, 2))
    if len(runs) > 1:
        for key in ("speedup_local_2", "speedup_ray_2", "overhead_ms_local", "overhead_ms_ray"):
            vals = [r[key] for r in runs if key in r]
            if vals:
                out[f"{key}_range"] = [round(min(vals), 3), round(max(vals), 3)]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
