"""Loom estimator accuracy and speed on the rover's cameras in the straight test corridor.

    .venv/bin/python bench/loom_accuracy.py [--quick]

Scenarios (320x240 cameras at 30 Hz, 1 m/s, world ``test-corridor``: trunks of radius 0.2 m every
3 m at y = +-2.5 m), odometry = the exact path:

- straight: y = 0 for 11 m; the rover's three cameras (forward, left, right). Per landmark and
  frame in view with 0.3 s < τ < 5 s: ``tau_median_rel_err`` (pooled over the cameras; per camera
  too) and ``valid_fraction``. A 60-degree forward camera sees a trunk 2.5 m to the side only at
  τ > 4.7 s, the side cameras cover τ < 1.5 s.
- turning: arcs at u = 0.3 1/m (heading -0.45 -> +0.45 rad), the same frames through an estimator
  with and without derotation: ``tau_median_rel_err_turning`` and
  ``tau_median_rel_err_turning_no_derotation``.
- leader: the shipped orange leader rover driving straight ahead at r_x from 2 to 6 m: parallel
  (0.3 m to the side, pulling away from 2 to 6 m) and, at equal speed, heading 8 degrees off
  either way and 4 degrees off, equally many frames each: ``leader_alpha_median_err_deg``,
  ``leader_rx_median_rel_err`` (pooled; ``_parallel`` and ``_angled`` separately).
- drift: the straight run's frames and the turning runs again, the estimators told odometry
  whose heading drifts at 0.03 rad/s (``trials.analysis.evaluate.drifted``; the pose filter has to
  correct it): ``tau_median_rel_err_drift`` (straight, pooled over the cameras) and
  ``tau_median_rel_err_turning_drift``, with their valid fractions.
- ``tau_median_rel_err_forward_90deg``: the straight run (first half) with a 90-degree forward
  camera, the trial main job's camera (it sees the trunks from τ = 2.8 s on).
- speed: the forward camera's frames of the straight run, replayed through a fresh estimator
  (20 landmarks remembered, leader detection on) with ``cv2.setNumThreads(1)``, best of three
  passes: ``vision_ms_median``, ``vision_ms_p95`` (wall clock), ``vision_cpu_ms_*`` (this
  thread's CPU time, unaffected by other processes) and the load average.
- feature-poor frames: a uniform grey wall and a black image for 15 frames each:
  ``feature_poor_all_invalid`` (no valid percept, nothing non-finite, no exception).

Prints one JSON line.
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

import cv2
import numpy as np

from robots.odometry import Odometry
from robots.urdf import RoverSpec
from trials.analysis.evaluate import (
    CorridorRig,
    arc_path,
    drifted,
    landmark_run,
    leader_figures,
    leader_run,
    tau_figures,
)
from vision.estimator import EstimatorConfig, LoomEstimator
from vision.leader import LeaderAppearance
from vision.loom import LoomConfig

log = logging.getLogger("bench.loom_accuracy")


def _estimator(rig: CorridorRig, kind: str, derotate: bool = True,
               leader: bool = False) -> LoomEstimator:
    cam = rig.cameras[kind]
    app = LeaderAppearance.from_rover_spec(RoverSpec.leader()) if leader else None
    cfg = EstimatorConfig(loom=LoomConfig(derotate=derotate))
    return LoomEstimator(cam.intrinsics, cam.mount, rig.landmarks, leader=app, config=cfg)


DRIFT_RAD_S = 0.03


def straight(rig: CorridorRig, n: int) -> tuple[dict[str, float], dict[str, list[np.ndarray]]]:
    path = arc_path(n, 1.0, 0.0)
    ests = {k: _estimator(rig, k) for k in rig.cameras}
    frames: dict[str, list[np.ndarray]] = {k: [] for k in rig.cameras}
    res = landmark_run(rig, path, ests, frames=frames)
    out = tau_figures(res.samples)
    for k in rig.cameras:
        fig = tau_figures(s for s in res.samples if s.camera == k)
        out[f"tau_median_rel_err_{k}"] = fig["tau_median_rel_err"]
        out[f"valid_fraction_{k}"] = fig["valid_fraction"]
        out[f"n_in_view_{k}"] = fig["n_in_view"]
    lat = [abs(s.lateral - s.lateral_true) / abs(s.lateral_true) for s in res.samples
           if s.valid and s.in_view and s.lateral is not None and 0.3 < s.tau_true < 5.0]
    out["lateral_median_rel_err_side"] = float(np.median(lat)) if lat else float("nan")
    return out, frames


def drift(rig: CorridorRig, frames: dict[str, list[np.ndarray]], n_arc: int,
          starts: list[float]) -> dict[str, float]:
    """The straight run (its frames) and the turning runs with drifting odometry."""
    path = arc_path(len(frames["forward"]), 1.0, 0.0)
    res = landmark_run(rig, path, {k: _estimator(rig, k) for k in rig.cameras}, frames=frames,
                       odometry=drifted(path, DRIFT_RAD_S))
    a = tau_figures(res.samples)
    turning_samples = []
    for x0 in starts:
        arc = arc_path(n_arc, 1.0, 0.3, x0=x0, y0=-0.35, theta0=-0.45)
        turning_samples += landmark_run(rig, arc, {k: _estimator(rig, k) for k in rig.cameras},
                                        odometry=drifted(arc, DRIFT_RAD_S)).samples
    b = tau_figures(turning_samples)
    return {"drift_rad_s": DRIFT_RAD_S,
            "tau_median_rel_err_drift": a["tau_median_rel_err"],
            "valid_fraction_drift": a["valid_fraction"],
            "tau_median_rel_err_turning_drift": b["tau_median_rel_err"],
            "valid_fraction_turning_drift": b["valid_fraction"]}


def forward_90deg(n: int) -> dict[str, float]:
    """The straight run with a 90-degree forward camera (the trial's main-job camera)."""
    with CorridorRig(kinds=("forward",), hfov_deg=90.0) as rig:
        res = landmark_run(rig, arc_path(n, 1.0, 0.0), {"forward": _estimator(rig, "forward")})
    fig = tau_figures(res.samples)
    return {"tau_median_rel_err_forward_90deg": fig["tau_median_rel_err"],
            "valid_fraction_forward_90deg": fig["valid_fraction"],
            "n_in_view_forward_90deg": fig["n_in_view"]}


def turning(rig: CorridorRig, n_arc: int, starts: list[float]) -> dict[str, float]:
    with_rot, without = [], []
    for x0 in starts:
        path = arc_path(n_arc, 1.0, 0.3, x0=x0, y0=-0.35, theta0=-0.45)
        ests = {}
        for k in rig.cameras:
            ests[f"{k}:derot"] = _estimator(rig, k, True)
            ests[f"{k}:raw"] = _estimator(rig, k, False)
        res = landmark_run(rig, path, ests)
        with_rot += [s for s in res.samples if s.camera.endswith(":derot")]
        without += [s for s in res.samples if s.camera.endswith(":raw")]
    a, b = tau_figures(with_rot), tau_figures(without)
    return {"tau_median_rel_err_turning": a["tau_median_rel_err"],
            "valid_fraction_turning": a["valid_fraction"],
            "tau_median_rel_err_turning_no_derotation": b["tau_median_rel_err"],
            "valid_fraction_turning_no_derotation": b["valid_fraction"]}


def leader(rig: CorridorRig, n: int) -> dict[str, float]:
    rig.add_leader()
    runs: dict[str, list] = {"parallel": [], "angled": []}
    # (start r_x, lateral, heading, speed, frames): parallel 0.3 m to the left pulling away from
    # 2 to 6 m; then, at equal speed, headings 8 degrees off either way and 4 degrees off.
    for gap, y0, th, vl in ((2.0, 0.3, 0.0, 1.8), (3.0, 0.35, -math.radians(8), 1.0),
                            (3.0, -0.35, math.radians(8), 1.0), (4.0, 0.3, -math.radians(4), 1.0)):
        est = _estimator(rig, "forward", leader=True)
        follower = arc_path(n, 1.0, 0.0)
        lead = [(gap + vl * math.cos(th) * o.t, y0 + vl * math.sin(th) * o.t, th, vl)
                for o in follower]
        runs["parallel" if th == 0.0 else "angled"] += leader_run(rig, est, follower, lead)
    out = leader_figures(runs["parallel"] + runs["angled"])
    for name, pairs in runs.items():
        fig = leader_figures(pairs)
        out[f"leader_alpha_median_err_deg_{name}"] = fig["leader_alpha_median_err_deg"]
        out[f"leader_rx_median_rel_err_{name}"] = fig["leader_rx_median_rel_err"]
    return out


def speed(rig: CorridorRig, frames: list[np.ndarray], passes: int = 3) -> dict[str, float]:
    """Best of ``passes`` replays (other processes on the machine only ever slow a pass down);
    wall-clock and this thread's CPU time per frame."""
    path = arc_path(len(frames), 1.0, 0.0)
    best: tuple[list[float], list[float]] | None = None
    for _ in range(passes):
        est = _estimator(rig, "forward", leader=True)
        wall, cpu = [], []
        for img, odo in zip(frames, path, strict=True):
            t0, c0 = time.perf_counter(), time.thread_time()
            est.update(img, odo)
            cpu.append(1e3 * (time.thread_time() - c0))
            wall.append(1e3 * (time.perf_counter() - t0))
        if best is None or np.median(wall) < np.median(best[0]):
            best = (wall, cpu)
    wall, cpu = best  # type: ignore[misc]
    return {"vision_ms_median": float(np.median(wall)),
            "vision_ms_p95": float(np.percentile(wall, 95)),
            "vision_cpu_ms_median": float(np.median(cpu)),
            "vision_cpu_ms_p95": float(np.percentile(cpu, 95)),
            "vision_frames_timed": float(len(wall)),
            "load_avg_1min": float(os.getloadavg()[0])}


def feature_poor(rig: CorridorRig) -> dict[str, float | bool]:
    ok = True
    for value in (128, 0):
        est = _estimator(rig, "forward", leader=True)
        for k in range(15):
            img = np.full((240, 320, 3), value, np.uint8)
            try:
                p = est.update(img, Odometry(k / 30, 1.0, 0.0, k / 30, 0.0, 0.0))
            except Exception:  # noqa: BLE001 - the figure records that it must not happen
                log.exception("feature-poor frame raised")
                return {"feature_poor_all_invalid": False}
            vals = [x for lm in p.landmarks.values()
                    for x in (lm.bearing, lm.time_to_transit, lm.loom)]
            ok &= all(math.isfinite(x) for x in vals)
            ok &= not any(lm.valid for lm in p.landmarks.values()) and p.leader is None
    return {"feature_poor_all_invalid": bool(ok)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cv2.setNumThreads(1)
    n_straight, n_arc, starts, n_lead = (330, 90, [0.0, 3.5, 7.0], 150)
    if args.quick:
        n_straight, n_arc, starts, n_lead = (120, 60, [1.0], 60)
    t0 = time.perf_counter()
    out: dict[str, float | bool | str] = {"world": "test-corridor", "image": "320x240",
                                          "rate_hz": 30.0, "speed_m_s": 1.0}
    with CorridorRig(kinds=("forward", "left", "right")) as rig:
        log.info("straight run ...")
        fig, frames = straight(rig, n_straight)
        out.update(fig)
        log.info("turning runs ...")
        out.update(turning(rig, n_arc, starts))
        log.info("drifting odometry ...")
        out.update(drift(rig, frames, n_arc, starts))
        log.info("speed ...")
        out.update(speed(rig, frames["forward"]))
        out.update(feature_poor(rig))
        log.info("leader runs ...")
        out.update(leader(rig, n_lead))
    log.info("90-degree forward camera ...")
    out.update(forward_90deg(n_straight // 2))
    out["bench_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
