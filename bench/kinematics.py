"""Throughput of the vectorised exact-arc unicycle: N = 10^4 vehicles stepped together.

Run: .venv/bin/python bench/kinematics.py   (prints one JSON line)
"""

from __future__ import annotations

import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from robots.kinematics import Unicycle  # noqa: E402


def main() -> None:
    n, steps, repeats = 10_000, 500, 5
    rng = np.random.default_rng(0)
    best = float("inf")
    for _ in range(repeats):
        fleet = Unicycle(rng.normal(size=(n, 2)), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(5.0, 15.0, n))
        u = rng.uniform(-0.5, 0.5, n)
        t0 = time.perf_counter()
        for _ in range(steps):
            fleet.step(u, 1.0 / 131.5)
        best = min(best, time.perf_counter() - t0)
    unit_err = float(np.max(np.abs(np.linalg.norm(fleet.heading, axis=1) - 1.0)))
    print(json.dumps({
        "vehicles": n,
        "steps": steps,
        "agent_steps_per_s": round(n * steps / best),
        "step_ms_n1e4": round(1e3 * best / steps, 4),
        "heading_unit_err": unit_err,
    }))


if __name__ == "__main__":
    main()
