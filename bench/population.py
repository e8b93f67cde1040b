"""Populations: throughput of the vectorised switching strategy, and the paper's whole default
emergence with statistics and figures.

- ``strategy_agent_steps_per_s``: one control tick of the full strategy (truth percepts of every
  plan landmark, the leader search, the three rules, the laws, the exact-arc step) for 1,000
  vehicles in flight at once, in 100 independent corridors of 10 (as a population's lanes are
  batched), best of 5 runs of 200 ticks; one core.
- ``strategy_agent_steps_per_s_one_corridor``: the same 1,000 vehicles all in one corridor (every
  vehicle a leader candidate of every other: the leader search goes through a k-d tree).
- ``paper_population_s``: wall time of ``run_truth_population`` (θ = 0.961 over [0, 200] s, seed
  0) plus its statistics and the five figures (``write_population``), best of 3.

Run: .venv/bin/python bench/population.py   (prints one JSON line)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the trials package: drop this directory from the path
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import json  # noqa: E402
import os  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from robots.kinematics import heading_from_angle, step_arc  # noqa: E402
from trials.population.pipeline import write_population  # noqa: E402
from trials.population.strategy import VectorStrategy  # noqa: E402
from trials.population.truth import (  # noqa: E402
    PopulationConfig,
    entry_states,
    percept_landmarks,
    run_truth_population,
)
from trials.sim.config import default_supervisor_config  # noqa: E402
from worlds.loader import load_world  # noqa: E402


def strategy_rate(world, n: int, group_size: int | None, ticks: int = 200, repeats: int = 5
                  ) -> float:
    best = float("inf")
    for r in range(repeats):
        rng = np.random.default_rng(r)
        pos, theta, speed = entry_states(world, n, rng, 0.5, body_radius=0.15)
        pos[:, 0] = rng.uniform(0.0, 8.0, n)
        head = heading_from_angle(theta)
        vec = VectorStrategy(percept_landmarks(world), world.plan, world.leader_plan,
                             default_supervisor_config(world))
        stage, last_u = vec.initial_stage(n), np.zeros(n)
        group = None if group_size is None else np.arange(n) // group_size
        t0 = time.perf_counter()
        for _ in range(ticks):
            res = vec.step(pos, head, speed, stage, last_u, group)
            pos, head = step_arc(pos, head, speed, res.u, 1 / 131.5)
        best = min(best, time.perf_counter() - t0)
    return n * ticks / best


def main() -> None:
    world = load_world("bamberger-corridor")
    lanes = strategy_rate(world, 1000, 10)
    one = strategy_rate(world, 1000, None, ticks=20, repeats=3)
    best, summary = float("inf"), None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            t0 = time.perf_counter()
            result = run_truth_population(world, PopulationConfig(seed=0))
            summary = write_population(tmp, result)
            best = min(best, time.perf_counter() - t0)
    assert summary is not None
    print(json.dumps({
        "strategy_agent_steps_per_s": round(lanes),
        "strategy_agent_steps_per_s_one_corridor": round(one),
        "paper_population_s": round(best, 2),
        "paper_population_vehicles": summary["population"]["vehicles"],
        "paper_population_agent_steps": summary["population"]["agent_steps"],
    }))


if __name__ == "__main__":
    main()
