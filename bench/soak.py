"""Soak: many short truth trials in one process; memory, open files and PyBullet clients.

    .venv/bin/python bench/soak.py [--trials 1000] [--warmup 50] [--timeout-s 1.0]

Runs ``--trials`` trials of the default corridor (truth perception, ``--timeout-s`` simulated
seconds each, seeds 0, 1, ...) one after the other in this process. Prints a progress line
every 100 trials and one final JSON line: ``rss_growth_frac`` (resident memory after the last
trial over that after trial ``--warmup``, minus 1), ``trials_per_min``, the open files and
connected PyBullet clients after the warm-up and at the end, and the outcomes.
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package: drop this folder from the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import collections
import gc
import json
import time

import psutil
import pybullet as pb

from trials.sim.trial import Trial, TrialConfig

#: PyBullet client ids probed for a connection (it hands out small ids and reuses them).
MAX_CLIENT_ID = 64


def connected_clients() -> int:
    """How many PyBullet clients this process has connected."""
    return sum(pb.getConnectionInfo(physicsClientId=i)["isConnected"]
               for i in range(MAX_CLIENT_ID))


def snapshot(proc: psutil.Process) -> dict[str, int]:
    gc.collect()
    return {"rss": proc.memory_info().rss, "open_files": len(proc.open_files()),
            "fds": proc.num_fds(), "clients": connected_clients()}


def soak(trials: int, warmup: int, timeout_s: float, log_every: int = 0) -> dict:
    """Run the trials; the figures of the module docstring as a dict."""
    proc = psutil.Process()
    outcomes: collections.Counter[str] = collections.Counter()
    base = None
    t0 = time.perf_counter()
    for i in range(trials):
        result = Trial(TrialConfig(seed=i, perception="truth", timeout_s=timeout_s)).run()
        outcomes[result.outcome] += 1
        if i + 1 == warmup:
            base = snapshot(proc)
        if log_every and (i + 1) % log_every == 0:
            print(f"trial {i + 1}: rss {proc.memory_info().rss / 1e6:.1f} MB", flush=True)
    wall = time.perf_counter() - t0
    end = snapshot(proc)
    base = base or end
    return {
        "trials": trials, "warmup": warmup, "timeout_s": timeout_s,
        "rss_growth_frac": round(end["rss"] / base["rss"] - 1.0, 5),
        "rss_mb": [round(base["rss"] / 1e6, 1), round(end["rss"] / 1e6, 1)],
        "open_files": [base["open_files"], end["open_files"]], "fds": [base["fds"], end["fds"]],
        "pybullet_clients": [base["clients"], end["clients"]],
        "trials_per_min": round(60.0 * trials / wall, 1), "outcomes": dict(outcomes),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--timeout-s", type=float, default=1.0)
    args = ap.parse_args()
    print(json.dumps(soak(args.trials, args.warmup, args.timeout_s, log_every=100)))


if __name__ == "__main__":
    main()
