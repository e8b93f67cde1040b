"""Real-time factor of the full vision-in-the-loop trial, and where its time goes.

Default corridor, 320x240 camera at 30 Hz, 240 Hz physics, vision perception, on one core
(CPU affinity 1 core, OpenCV and BLAS single-threaded), no sinks.

Run: .venv/bin/python bench/loop.py   (prints one JSON line)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

import cv2  # noqa: E402

from trials.sim.trial import Trial, TrialConfig  # noqa: E402


def main() -> None:
    cv2.setNumThreads(1)
    runs = []
    for seed in (0, 1):
        r = Trial(TrialConfig(seed=seed, perception="vision")).run()
        runs.append(r)
    best = max(runs, key=lambda r: r.metrics["rtf"])
    wall = best.wall_s
    shares = {f"share_{k}": round(v / wall, 3) for k, v in best.timing.items()}
    frames = len(best.percepts)
    render = best.timing["render"]
    print(json.dumps({
        "resolution": "320x240",
        "camera_hz": 30,
        "physics_hz": 240,
        "cores": 1,
        "sim_s": round(best.t_end, 2),
        "wall_s": round(wall, 2),
        "rtf": round(best.metrics["rtf"], 3),
        "rtf_runs": [round(r.metrics["rtf"], 3) for r in runs],
        **shares,
        "share_other": round(1.0 - sum(best.timing.values()) / wall, 3),
        "render_ms_per_frame": round(1e3 * render / frames, 2),
        "vision_ms_per_frame": round(1e3 * best.timing["vision"] / frames, 2),
        "overhead_over_render": round((wall - render) / render, 3),
    }))


if __name__ == "__main__":
    main()
