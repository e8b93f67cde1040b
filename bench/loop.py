"""Real-time factor of the full vision-in-the-loop trial, and where its time goes.

Default corridor, 320x240 camera at 30 Hz, 240 Hz physics, vision perception, no sinks, on one
core (CPU affinity 1 core, OpenCV and BLAS single-threaded): seeds 0 and 1, the faster one
reported. Per stage, the milliseconds per control tick in that trial (median and p95;
``render`` includes the camera's pixel noise); ``rtf_cpu_runs`` is the simulated time per CPU
second of each run, which other users of a loaded machine do not depress. Also:

- ``rtf_640x480``: the same trial (seed 0, the first 6 s) with a VGA camera, one core;
- ``rtf_main_job``: what ``make run`` does (seed 0, overlay and H.264 video on, the video
  encoder beside the loop), on every core the process may use; measured first, before the
  process pins itself to one core;
- ``render_cpu_ms`` / ``render_cpu_ms_p95``: the render stage of the reported run in this
  thread's CPU time (``Camera.render``, pixel noise included), which other users of the
  machine inflate less than the wall-clock ``render_ms``;
- ``overhead_over_render``: what the loop spends beside its two measured stages, over the
  render stage, in the reported run: ``(wall - render - vision) / render``, so physics,
  control, sinks and the loop's own work (the issue's per-frame budget: render 10 ms, vision
  3 ms, this overhead 0.25 of the render stage; docs/benchmarks.md);
- ``nonrender_over_render``: ``(wall - render) / render`` of the same run, vision counted in
  (the figure printed as ``overhead_over_render`` until 2026-12-25);
- ``overhead_over_render_truth``: ``overhead_over_render`` of the same loop without the vision
  (seed 0, exact percepts, the camera's frames still rendered, one core): a check on the
  figure above from a loop with no vision stage to subtract.

Run: .venv/bin/python bench/loop.py [--ticks N]   (prints one JSON line; ``--ticks``: the
stage figures over the first N ticks, to compare with older trials that ended sooner)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from typing import Any  # noqa: E402

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from robots.camera import Camera  # noqa: E402
from trials.analysis.profile import overhead_ms, stage_stats  # noqa: E402
from trials.recording.video import VideoSink  # noqa: E402
from trials.sim.background import BackgroundSink  # noqa: E402
from trials.sim.trial import Trial, TrialConfig  # noqa: E402


def main_job_rtf() -> tuple[float, int]:
    """Real-time factor of the main job's trial, and how often the loop waited for the
    encoder."""
    with tempfile.TemporaryDirectory() as tmp:
        bg = BackgroundSink([VideoSink(Path(tmp) / "camera.mp4", "follower")])
        config = TrialConfig(seed=0, perception="vision", render_frames=True, overlay=True)
        r = Trial(config, sinks=[bg]).run()
    return r.metrics["rtf"], bg.waits


def first_ticks(result: Any, n: int | None) -> Any:
    """The result with its per-tick stage times cut to the first ``n`` ticks (all if None)."""
    if n is None:
        return result
    ticks = {k: v[:n] for k, v in result.tick_timing.items()}
    # The wall time those ticks took: the whole run's, in proportion to their stage times.
    part = sum(map(sum, ticks.values())) / sum(map(sum, result.tick_timing.values()))
    wall = result.wall_s * part
    return replace(result, tick_timing=ticks, wall_s=wall)


def cpu_timed_renders() -> list[float]:
    """Make every ``Camera.render`` append its thread CPU seconds to the returned list."""
    spent: list[float] = []
    render = Camera.render

    def timed(self: Camera, *args: Any, **kwargs: Any) -> Any:
        t0 = time.thread_time()
        frame = render(self, *args, **kwargs)
        spent.append(time.thread_time() - t0)
        return frame

    Camera.render = timed  # type: ignore[method-assign]
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=None,
                        help="stage figures over the first N control ticks only (to compare "
                             "with a trial that ended earlier)")
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    rtf_main, waits = main_job_rtf()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    runs, cpu, render_cpu = [], [], []
    spent = cpu_timed_renders()
    for seed in (0, 1):
        c0 = time.process_time()
        spent.clear()
        runs.append(Trial(TrialConfig(seed=seed, perception="vision")).run())
        cpu.append(time.process_time() - c0)
        render_cpu.append(1e3 * np.asarray(spent[:args.ticks]))
    best = max(runs, key=lambda r: r.metrics["rtf"])
    best_render_cpu = render_cpu[runs.index(best)]
    wall = best.wall_s
    part = first_ticks(best, args.ticks)
    stats = stage_stats(part)
    render = sum(part.tick_timing["render"])
    vga = Trial(TrialConfig(seed=0, perception="vision", width=640, height=480,
                            timeout_s=6.0)).run()
    truth = first_ticks(Trial(TrialConfig(seed=0, perception="truth", render_frames=True)).run(),
                        args.ticks)
    print(json.dumps({
        "resolution": "320x240",
        "camera_hz": 30,
        "physics_hz": 240,
        "cores": 1,
        "stage_ticks": len(first_ticks(best, args.ticks).tick_timing["render"]),
        "sim_s": round(best.t_end, 2),
        "wall_s": round(wall, 2),
        "rtf": round(best.metrics["rtf"], 3),
        "rtf_runs": [round(r.metrics["rtf"], 3) for r in runs],
        # Simulated time per CPU second of the process: what other users of a shared machine
        # do not depress (the wall-clock figures above and below they do).
        "rtf_cpu_runs": [round(r.t_end / c, 3) for r, c in zip(runs, cpu, strict=True)],
        "cpu_ms_per_tick": round(1e3 * cpu[runs.index(best)] / len(best.percepts), 2),
        **{f"share_{k}": round(v["share"], 3) for k, v in stats.items()},
        **{f"{k}_ms": round(v["median_ms"], 2) for k, v in stats.items() if k != "other"},
        **{f"{k}_ms_p95": round(v["p95_ms"], 2) for k, v in stats.items() if k != "other"},
        "render_cpu_ms": round(float(np.median(best_render_cpu)), 2),
        "render_cpu_ms_p95": round(float(np.percentile(best_render_cpu, 95)), 2),
        "overhead_over_render": round(overhead_ms(part)[1], 3),
        "nonrender_over_render": round((part.wall_s - render) / render, 3),
        "overhead_over_render_truth": round(overhead_ms(truth)[1], 3),
        "rtf_640x480": round(vga.metrics["rtf"], 3),
        "rtf_main_job": round(rtf_main, 3),
        "main_job_cores": cores,
        "main_job_encoder_waits": waits,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
