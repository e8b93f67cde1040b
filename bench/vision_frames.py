"""The vision stage alone on one trial's camera frames, timed by CPU time (robust to load).

Seed 0's default vision trial runs once with a perceiver that keeps every camera frame and
odometry reading it is given; then the frames are replayed through a fresh
``trials.sim.perception.VisionPerceiver`` (built as the trial built its own) and each frame is
timed with this thread's CPU time (``time.thread_time``), which other users of a shared
machine do not inflate the way they do the wall clock; best of ``--repeats`` passes per frame,
one core, OpenCV single-threaded. The replay must give the trial's percepts exactly
(``replay_percepts_identical``). Also the debug overlay of each frame
(``vision.overlay.draw_overlay``, what the main job draws beside the loop), timed the same way.

Run: .venv/bin/python bench/vision_frames.py [--repeats N]   (prints one JSON line)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import copy  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from contract.protocols import Observation  # noqa: E402
from trials.sim.perception import VisionPerceiver  # noqa: E402
from trials.sim.trial import Trial, TrialConfig  # noqa: E402


class _Recording:
    """The trial's vision perceiver, keeping what it was given and what it returned."""

    uses_camera = True

    def __init__(self, ctx: Any) -> None:
        self.args = (ctx.camera.intrinsics, ctx.camera.mount, dict(ctx.landmarks),
                     ctx.leader_spec)
        self.inner = VisionPerceiver.build(*self.args)
        self.frames: list[tuple[float, Any, np.ndarray]] = []
        self.percepts: list[Any] = []

    def perceive(self, observation: Observation) -> Any:
        self.frames.append((observation.t, copy.copy(observation.odometry),
                            np.array(observation.frame.rgb, copy=True)))
        self.percepts.append(self.inner.perceive(observation))
        return self.percepts[-1]


def stats(seconds: np.ndarray) -> dict[str, float]:
    ms = 1e3 * seconds
    return {"median": round(float(np.median(ms)), 3), "p95": round(float(np.percentile(ms, 95)), 3),
            "mean": round(float(ms.mean()), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="replay passes (best per frame)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    made: list[_Recording] = []

    def factory(ctx: Any) -> _Recording:
        made.append(_Recording(ctx))
        return made[-1]

    Trial(TrialConfig(seed=0, perception=factory)).run()
    rec = made[0]
    vision, overlay = [], []
    identical = True
    for k in range(max(1, args.repeats)):
        p = VisionPerceiver.build(*rec.args)
        tv, to = [], []
        for i, (t, odo, rgb) in enumerate(rec.frames):
            c0 = time.thread_time()
            percept = p.perceive(Observation(t, odo, rgb, None, None))
            c1 = time.thread_time()
            p.overlay(rgb)
            c2 = time.thread_time()
            tv.append(c1 - c0)
            to.append(c2 - c1)
            if k == 0:
                identical &= percept == rec.percepts[i]
        vision.append(tv)
        overlay.append(to)
    v, o = np.min(vision, axis=0), np.min(overlay, axis=0)
    print(json.dumps({  # noqa: T201
        "frames": len(rec.frames),
        "repeats": max(1, args.repeats),
        "replay_percepts_identical": bool(identical),
        **{f"vision_cpu_ms_{k}": x for k, x in stats(v).items()},
        **{f"overlay_cpu_ms_{k}": x for k, x in stats(o).items()},
        "load_average_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
