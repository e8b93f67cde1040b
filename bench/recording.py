"""Cost of recording a trial to MCAP: the recorder's share of the trial's wall time, file size.

Runs the real vision-in-the-loop trial (320x240 camera at 30 Hz, physics at 240 Hz, default
corridor) for ``--seconds`` simulated seconds with the recorder (PNG frames, the default, and
JPEG) and without it, ``--repeats`` times each. Figures:

- ``overhead_frac``: time the trial's loop spends inside the recorder's sink methods (JSON,
  zstd chunks, writes, and waiting for a frame's encoding, which runs on the recorder's
  worker thread: ``trials.recording.frame_queue``) over the trial's wall time, PNG frames
  (target <= 0.15);
- ``overhead_frac_cpu_ab``: the recorder's share of the process CPU time (all threads) from
  the trials with and without it, ``(with - without) / with``, each the least of the
  repeats: what the recording costs on one core (noisy: a few percent on a shared machine);
- ``overhead_frac_wall_ab``: the same from the trials' wall times, medians of the repeats
  (noisier still; what the trial takes longer with the recorder on this machine);
- ``mb_per_min``: recording size per simulated minute (MB = 1e6 bytes), PNG frames;
- the same for JPEG frames (``*_jpeg``);
- the same for the ROS 2 bag recorder (``trials.recording.ros2_writer.Ros2BagRecorder``, MCAP
  storage, CDR messages, PNG frames): ``ros2_overhead_frac`` (target <= 0.15),
  ``ros2_overhead_frac_cpu_ab``, ``ros2_overhead_frac_wall_ab`` and ``ros2_mb_per_min`` (the
  bag directory's size); ``ros2_sync_*``: the same recorder encoding every frame in its own
  call (``encode_thread=False``, as before the worker thread), in the same run;
- ``recorder_ms_per_sim_s_vehicles_240hz``: the recorder's time per simulated second for
  vehicle samples alone at 240 Hz (the trial reports them at the 30 Hz control rate).

    .venv/bin/python bench/recording.py [--seconds 10] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trials.recording.recorder import McapRecorder
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.sim.stream import CameraInfo, TrialMeta, TrialSummary, VehicleSample
from trials.sim.trial import Trial, TrialConfig


def run_trial(seconds: float, recorder: McapRecorder | Ros2BagRecorder | None
              ) -> tuple[float, float]:
    """(wall s, process CPU s) of one trial."""
    config = TrialConfig(timeout_s=seconds, perception="vision", entry_noise=False)
    t0, c0 = time.perf_counter(), time.process_time()
    result = Trial(config, sinks=[recorder] if recorder is not None else []).run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if result.t_end < 0.9 * seconds:
        print(f"note: trial ended early ({result.outcome} at {result.t_end:.1f} s)",
              file=sys.stderr)
    return wall, cpu


def vehicles_240hz(seconds: float, path: Path) -> float:
    """Recorder ms per simulated second for vehicle samples alone at 240 Hz (pose, transform,
    odometry, wheel command), the rate of a trial that reports every physics step."""
    cam = CameraInfo(320, 240, 160.0, 160.0, 159.5, 119.5)
    meta = TrialMeta("synthetic", "", 0, "vision", 240.0, 240.0, ["follower"],
                     {"follower": cam})
    rec = McapRecorder(path)
    rec.start(meta)
    for k in range(int(seconds * 240)):
        t = k / 240.0
        rec.vehicle(VehicleSample(t, "follower", t, 0.01 * t, 0.001 * k, 1.0, 0.0, t, 0.0, 0.0,
                                  1.0, 0.0, 1.0, 0.0, 9.0, 9.0, False, "u_d[b,c]"))
    rec.close(TrialSummary(seconds, "timeout", {}))
    return 1000.0 * rec.busy_s / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        without: list[tuple[float, float]] = []
        runs: dict[str, dict[str, list[float]]] = {
            fmt: {"share": [], "cpu": [], "wall": [], "size": []}
            for fmt in ("png", "jpeg", "ros2", "ros2_sync")}
        for i in range(args.repeats):  # interleaved, so that machine load hits all alike
            without.append(run_trial(args.seconds, None))
            for fmt, r in runs.items():
                if fmt.startswith("ros2"):
                    path = Path(tmp) / f"{fmt}_{i}"
                    rec: McapRecorder | Ros2BagRecorder = Ros2BagRecorder(
                        path, encode_thread=fmt == "ros2")
                else:
                    path = Path(tmp) / f"{fmt}{i}.mcap"
                    rec = McapRecorder(path, frame_format=fmt)
                wall, cpu = run_trial(args.seconds, rec)
                r["share"].append(rec.busy_s / wall)
                r["cpu"].append(cpu)
                r["wall"].append(wall)
                r["size"].append(sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
                                 if path.is_dir() else path.stat().st_size)
        cpu_without = min(c for _, c in without)
        wall_without = float(np.median([w for w, _ in without]))
        for fmt, r in runs.items():
            prefix, suffix = {"png": ("", ""), "jpeg": ("", "_jpeg"), "ros2": ("ros2_", ""),
                              "ros2_sync": ("ros2_sync_", "")}[fmt]
            out[f"{prefix}overhead_frac{suffix}"] = round(float(np.median(r["share"])), 4)
            out[f"{prefix}overhead_frac_cpu_ab{suffix}"] = round(
                (min(r["cpu"]) - cpu_without) / min(r["cpu"]), 4)
            wall = float(np.median(r["wall"]))
            out[f"{prefix}overhead_frac_wall_ab{suffix}"] = round((wall - wall_without) / wall, 4)
            out[f"{prefix}mb_per_min{suffix}"] = round(float(np.median(r["size"])) / 1e6
                                                       * 60.0 / args.seconds, 2)
        out["trial_wall_s_without_recorder"] = round(min(w for w, _ in without), 3)
        out["trial_sim_s"] = args.seconds
        out["recorder_ms_per_sim_s_vehicles_240hz"] = round(
            vehicles_240hz(args.seconds, Path(tmp) / "vehicles.mcap"), 2)
    out["resolution"] = "320x240"
    out["camera_hz"] = 30.0
    assert all(not isinstance(v, float) or math.isfinite(v) for v in out.values())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
