"""How closely ROS bags of a simulated run replay to the trial's own percepts.

Runs one vision trial (``--seconds``, default corridor) per camera rate (40 Hz: a period of a
whole number of nanoseconds; 30 Hz, the default: stamps rounded to 1 ns), writes its frames and
odometry with ``rosbags`` (the test helpers in ``tests/rosbag_helpers.py``) as a ROS 1 bag and
ROS 2 bags in sqlite3 and MCAP storage, with raw ``rgb8``, PNG and JPEG (quality 90) frames,
replays each with ``trials.recording.rosbag_replay.replay_bag`` and prints, per rate, bag kind and
encoding, over the landmarks the images measured in both: the median relative and the largest
absolute time-to-transit difference (s), and how many the trial and the replay measured; the
median relative difference again over the landmarks whose exact τ lies in the window in which
trials measure τ errors (``trials.sim.task.TAU_WINDOW_S``, 0.3-5 s: what the controller acts
on), and there the median relative error against the exact τ of the trial's own percepts and of
the replay's (``tau_err_trial``, ``tau_err_replay``: a replay as accurate as the trial). For
scale, ``*_mcap_rgb8_noise1``: raw frames with a seeded grey level of noise (-1, 0 or +1 per
pixel and channel) added, about what JPEG at quality 90 changes. The sensor formats a real
camera publishes, in MCAP bags: a Bayer mosaic (``bayer_rggb8``, ``bayer_gbrg8``) and packed
YUV 4:2:2 (``yuv422``); and PNG frames through a lens (``png_plumb_bob``, ``png_equidistant``:
``rosbag_helpers.distort``), with the lens in the ``CameraInfo`` and, as the ablation, without
it (``*_uncalibrated``). A camera that streams JPEG (quality 90, a trial of its own, whose
perception saw the decoded frames): its own bytes in each kind of bag (``camera_jpeg``), and,
as the ablation, its decoded frames compressed once more by the bag writer
(``camera_jpeg_reencoded``). Larger cameras (30 Hz): a VGA trial (640x480) whose PNG bag is
replayed as it is and with ``downscale=2`` (``vga_png``, ``vga_png_downscale2``), and an HD
trial (1280x720, raw ``rgb8`` frames) replayed as it is and downscaled by 2 and 4
(``hd_rgb8``, ``hd_rgb8_downscale2``, ``hd_rgb8_downscale4``): the median relative τ error
against the exact τ in the controller's window, of the trial and of the replay, the landmark
sightings measured, and the replay's wall-clock seconds per frame.

    .venv/bin/python bench/rosbag_replay.py [--seconds 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from rosbag_helpers import KINDS, Collector, bag_path, distort, write_run  # noqa: E402

from trials.recording.rosbag_replay import replay_bag  # noqa: E402
from trials.sim.task import TAU_WINDOW_S  # noqa: E402
from trials.sim.trial import Trial, TrialConfig  # noqa: E402

#: the lenses of tests/test_rosbag.py: a webcam's barrel (plumb_bob k1, k2, p1, p2, k3) and a
#: fisheye (equidistant k1..k4)
#: the quality of the trial's camera that streams JPEG (``camera_jpeg``)
CAMERA_JPEG_QUALITY = 90
LENSES = {"plumb_bob": (-0.25, 0.08, 0.001, -0.001, 0.0), "equidistant": (0.02, 0.005, 0.0, 0.0)}


def measured(p: object) -> dict[str, float]:
    return {k: lm.time_to_transit for k, lm in p.landmarks.items()  # type: ignore[attr-defined]
            if lm.valid and lm.support > 0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    out: dict[str, dict[str, float | int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for hz in (40.0, 30.0):
            trial, exact = simulated(args.seconds, hz)
            rng = np.random.default_rng(1)
            noisy = dataclasses.replace(trial, frames=[dataclasses.replace(
                f, rgb=np.clip(f.rgb.astype(int) + rng.integers(-1, 2, f.rgb.shape), 0, 255
                               ).astype(np.uint8)) for f in trial.frames])
            cases: list[tuple[str, str, str, object, list, dict]] = [
                (kind, images, images, trial, exact, {}) for kind in KINDS
                for images in ("rgb8", "png", "jpeg")]
            cases.append(("mcap", "rgb8", "rgb8_noise1", noisy, exact, {}))
            # a colour sensor's mosaic, packed YUV, and frames through a lens
            cases += [("mcap", enc, enc, trial, exact, {})
                      for enc in ("bayer_rggb8", "bayer_gbrg8", "yuv422")]
            cam = trial.meta.cameras["follower"]  # type: ignore[attr-defined]
            for model, lens in LENSES.items():
                through = functools.partial(distort, cam=cam, model=model, d=lens)
                cases += [("mcap", "png", f"png_{model}", trial, exact,
                           {"distortion": (model, lens), "frames_through": through}),
                          ("mcap", "png", f"png_{model}_uncalibrated", trial, exact,
                           {"distortion": ("plumb_bob", (0.0,) * 5),
                            "frames_through": through})]
            # a camera that streams JPEG: its own bytes, and (the ablation) its frames
            # compressed once more by the bag writer
            jtrial, jexact = simulated(args.seconds, hz, jpeg_quality=CAMERA_JPEG_QUALITY)
            cases += [(kind, "camera_jpeg", "camera_jpeg", jtrial, jexact, {})
                      for kind in KINDS]
            cases.append(("mcap", "jpeg", "camera_jpeg_reencoded", jtrial, jexact, {}))
            for kind, images, name, run, truth, extra in cases:
                d = Path(tmp) / f"{hz:g}_{kind}_{name}"
                d.mkdir()
                bag = write_run(kind, bag_path(kind, d, "run"), run, images, **extra)
                res = replay_bag(bag, d / "p.csv", world="bamberger-corridor")
                out[f"{hz:g}hz_{kind}_{name}"] = compared(run, res.percepts, truth)
        out.update(larger(Path(tmp), args.seconds, (640, 480), "png", "vga", (1, 2)))
        out.update(larger(Path(tmp), args.seconds, (1280, 720), "rgb8", "hd", (1, 2, 4)))
    print(json.dumps(out))


def simulated(seconds: float, hz: float, jpeg_quality: int = 0) -> tuple[object, list]:
    """A vision trial's stream (``rosbag_helpers.Run``) and, per frame, the exact τ of the
    landmarks in the controller's window."""
    collector = Collector()
    result = Trial(TrialConfig(timeout_s=seconds, render_frames=True, camera_hz=hz,
                               jpeg_quality=jpeg_quality), sinks=[collector]).run()
    exact = [{k: lm.time_to_transit for k, lm in q.landmarks.items()
              if TAU_WINDOW_S[0] < lm.time_to_transit < TAU_WINDOW_S[1]}
             for q in result.truth_percepts]
    assert len(exact) == len(collector.run.frames)
    return collector.run, exact


def compared(run: object, percepts: list, exact: list[dict[str, float]]
             ) -> dict[str, float | int]:
    """A replay's percepts against the trial's (``run``) and the exact τ (module docstring)."""
    rel, absd, n_trial, n_replay = [], [], 0, 0
    rel_w: list[float] = []
    err_w: tuple[list[float], list[float]] = ([], [])
    for f, p, q in zip(run.frames, percepts, exact, strict=True):  # type: ignore[attr-defined]
        a, b = measured(f.percept), measured(p)
        n_trial += len(a)
        n_replay += len(b)
        for k in a.keys() & b.keys():
            absd.append(abs(a[k] - b[k]))
            rel.append(absd[-1] / abs(a[k]))
            if k in q:
                rel_w.append(rel[-1])
                err_w[0].append(abs(a[k] - q[k]) / q[k])
                err_w[1].append(abs(b[k] - q[k]) / q[k])
    return {"median_rel_tau_diff": float(f"{np.median(rel):.3g}"),
            "max_abs_tau_diff_s": float(f"{max(absd):.3g}"),
            "measured_trial": n_trial, "measured_replay": n_replay, "measured_both": len(rel),
            "median_rel_tau_diff_in_window": float(f"{np.median(rel_w):.3g}"),
            "tau_err_trial": float(f"{np.median(err_w[0]):.3g}"),
            "tau_err_replay": float(f"{np.median(err_w[1]):.3g}"),
            "measured_both_in_window": len(rel_w)}


def tau_error(percepts: list, exact: list[dict[str, float]]) -> tuple[float, int]:
    """Median relative τ error of the measured landmarks against ``exact``, and their count."""
    errs = [abs(tau - q[k]) / q[k] for p, q in zip(percepts, exact, strict=True)
            for k, tau in measured(p).items() if k in q]
    return (float(f"{np.median(errs):.3g}") if errs else float("nan")), len(errs)


def larger(tmp: Path, seconds: float, size: tuple[int, int], images: str, name: str,
           factors: tuple[int, ...]) -> dict[str, dict[str, float | int]]:
    """A trial at ``size``; its bag of ``images`` replayed downscaled by each of ``factors``."""
    collector = Collector()
    result = Trial(TrialConfig(timeout_s=seconds, width=size[0], height=size[1],
                               render_frames=True), sinks=[collector]).run()
    run = collector.run
    exact = [{k: lm.time_to_transit for k, lm in q.landmarks.items()
              if TAU_WINDOW_S[0] < lm.time_to_transit < TAU_WINDOW_S[1]}
             for q in result.truth_percepts]
    trial_err, trial_n = tau_error([f.percept for f in run.frames], exact)
    bag = write_run("mcap", tmp / name, run, images)
    out = {}
    for n in factors:
        t0 = time.perf_counter()
        res = replay_bag(bag, tmp / f"{name}_{n}.csv", world="bamberger-corridor", downscale=n)
        wall = time.perf_counter() - t0
        err, count = tau_error(res.percepts, exact)
        key = f"{name}_{images}" + (f"_downscale{n}" if n > 1 else "")
        out[key] = {"tau_err_trial": trial_err, "measured_trial": trial_n,
                    "tau_err_replay": err, "measured_replay": count,
                    "replay_s_per_frame": float(f"{wall / max(res.frames, 1):.3g}")}
    return out


if __name__ == "__main__":
    main()
