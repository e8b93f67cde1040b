"""Steps per second of the Gymnasium environments, single and vectorised.

Each figure is the best of three repeats (the range is printed too) of a fixed number of
``step`` calls after a ``reset`` (resets are not timed), driven by the supervisor's suggested
action from ``info`` so that the rover stays in the corridor:

- ``env_steps_per_s_percept_truth``: ``loomlab/CorridorPercept-v0``, truth percepts, the
  PyBullet rover (target >= 500); ``..._kinematic``: ``dynamics="kinematic"``, the exact-arc
  unicycle without PyBullet (target >= 5000);
- ``env_steps_per_s_image``: ``loomlab/Corridor-v0`` at 320×240 (camera frames through the
  vision perceiver, whose percepts give the supervisor's suggestion); ``..._image_truth`` the
  same frames with truth percepts (rendering without the vision);
- ``env_steps_per_cpu_s_*``: the percept figures per CPU second of the process (a shared
  machine's other users depress the wall-clock figures, not these);
- ``vector_speedup_2``: env steps per second of ``make_vec(..., num_envs=2,
  vectorization_mode="async")`` over one environment's (target >= 1.7 on 2 free cores);
  ``vector_scaling_2``: the same over an async vector of one (both pay the worker pipe).

Run: .venv/bin/python bench/env.py   (prints one JSON line)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import trials.gym  # noqa: E402, F401  (registers the environments)

REPEATS = 3


def single_rate(env_id: str, steps: int, cpu: bool = False, **kwargs) -> float:
    """Steps per wall-clock second (``cpu``: per CPU second of this process, which other
    users of a shared machine do not depress)."""
    clock = time.process_time if cpu else time.perf_counter
    env = gymnasium.make(env_id, disable_env_checker=True, **kwargs)
    _, info = env.reset(seed=0)
    t0 = clock()
    for _ in range(steps):
        _, _, term, trunc, info = env.step(info["supervisor_action"])
        if term or trunc:
            raise RuntimeError(f"{env_id} episode ended within {steps} steps")
    rate = steps / (clock() - t0)
    env.close()
    return rate


def vector_rate(env_id: str, steps: int, num_envs: int, **kwargs) -> float:
    envs = gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="async", **kwargs)
    _, info = envs.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, info = envs.step(info["supervisor_action"])
        if np.any(term | trunc):
            raise RuntimeError(f"{env_id} episode ended within {steps} steps")
    rate = num_envs * steps / (time.perf_counter() - t0)
    envs.close()
    return rate


def best_and_range(fn, *args, **kwargs) -> tuple[float, list[float]]:
    rates = [fn(*args, **kwargs) for _ in range(REPEATS)]
    return max(rates), [round(min(rates), 1), round(max(rates), 1)]


def main() -> None:
    cv2.setNumThreads(1)
    percept = "loomlab/CorridorPercept-v0"
    truth, truth_range = best_and_range(single_rate, percept, 300)
    kin, kin_range = best_and_range(single_rate, percept, 300, dynamics="kinematic")
    truth_cpu = max(single_rate(percept, 300, cpu=True) for _ in range(REPEATS))
    kin_cpu = max(single_rate(percept, 300, cpu=True, dynamics="kinematic")
                  for _ in range(REPEATS))
    image, image_range = best_and_range(single_rate, "loomlab/Corridor-v0", 60)
    image_truth, image_truth_range = best_and_range(single_rate, "loomlab/Corridor-v0", 60,
                                                    perception="truth")
    pairs = []  # one env and the vector of two, measured back to back (a ratio per repeat)
    scaling = []  # the async vector of two against the async vector of one
    for _ in range(REPEATS):
        one = single_rate(percept, 300)
        two = vector_rate(percept, 300, 2)
        pairs.append((one, two, two / one))
        scaling.append(two / vector_rate(percept, 300, 1))
    best = max(pairs, key=lambda p: p[2])
    print(json.dumps({
        "env_steps_per_s_percept_truth": round(truth, 1),
        "env_steps_per_s_percept_truth_range": truth_range,
        "env_steps_per_s_percept_kinematic": round(kin, 1),
        "env_steps_per_s_percept_kinematic_range": kin_range,
        "env_steps_per_cpu_s_percept_truth": round(truth_cpu, 1),
        "env_steps_per_cpu_s_percept_kinematic": round(kin_cpu, 1),
        "env_steps_per_s_image": round(image, 1),
        "env_steps_per_s_image_range": image_range,
        "env_steps_per_s_image_truth": round(image_truth, 1),
        "env_steps_per_s_image_truth_range": image_truth_range,
        "vector_speedup_2": round(best[2], 3),
        "vector_speedup_2_range": [round(min(p[2] for p in pairs), 3),
                                   round(max(p[2] for p in pairs), 3)],
        "vector_env_steps_per_s_2": round(best[1], 1),
        "vector_scaling_2": round(max(scaling), 3),
        "vector_scaling_2_range": [round(min(scaling), 3), round(max(scaling), 3)],
        "image_resolution": "320x240",
        "cpu_count": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
