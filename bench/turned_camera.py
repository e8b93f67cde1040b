"""A camera turned off its mount's axis and rolled: the estimator told its mount, and told the
camera is square (the ablation).

    .venv/bin/python bench/turned_camera.py [--seeds 4] [--yaw 8] [--only rig|trials|walls]

Three parts. The first two with the mount known and the same images told the mount is square
(the turn and roll left out):

- the straight test corridor (``trials.analysis.evaluate.CorridorRig``, 60° forward camera,
  330 frames at 1 m/s, exact odometry) with the camera turned 10° left, 10° right, rolled 5°,
  and turned 10° left and rolled 5°: ``tau_median_rel_err`` and ``valid_fraction`` against the
  exact time-to-transit, per case (``rig_<case>_known``, ``rig_<case>_square``);
- vision trials on the default corridor (seeds 2 …, default odometry and pixel noise) with the
  camera turned ``--yaw`` degrees left and right: goals, the trials' median τ errors and their
  nearest pass to an obstacle (``trial_<case>_known``, ``trial_<case>_square``; told square is
  ``TrialConfig.mount_yaw_error_deg``'s calibration error), and told square with the visual
  compass switched off (``trial_<case>_square_no_compass``: its measurements' standard
  deviation floor at 1e6 rad/s), which shows what still steers a rover whose landmarks the
  pose filter rejects.

The third with the mount known, its region bands cut in the columns of the camera mounted
square (the default, ``vision.regions.RegionConfig.square_bands``) and in the image's own
columns (the ablation): tau balancing in ``wall-corridor`` and ``wall-corridor-L``, seeds
0 … ``--seeds`` - 1 with the worlds' entry noise, the camera turned ``--wall-yaw`` degrees
left and right and rolled 10°, and square for reference (``walls_<world>_<case>_<bands>``):
goals (without touching a wall), the nearest pass, and in ``wall-corridor`` the mean offset
from the centre line over the straight section (m, positive left;
``trials.analysis.corridor.centre_offsets``).

Prints a line per trial and ends with one JSON line.
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package: drop this folder from the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from robots.camera_model import CameraMount  # noqa: E402
from trials.analysis.corridor import centre_offsets  # noqa: E402
from trials.analysis.evaluate import CorridorRig, arc_path, landmark_run, tau_figures  # noqa: E402
from trials.sim.perception import VisionPerceiver  # noqa: E402
from trials.sim.trial import Trial, TrialConfig  # noqa: E402
from vision.estimator import EstimatorConfig, LoomEstimator  # noqa: E402
from vision.localization import PoseFilterConfig  # noqa: E402
from vision.regions import RegionConfig  # noqa: E402
from worlds.geometry import WorldGeometry  # noqa: E402

log = logging.getLogger("bench.turned_camera")

#: the straight corridor's cases: name -> (yaw offset, roll), degrees
RIG_CASES = {"left10": (10.0, 0.0), "right10": (-10.0, 0.0), "roll5": (0.0, 5.0),
             "left10_roll5": (10.0, 5.0)}


def figure(x: float, digits: int = 4) -> float | None:
    """``x`` rounded, None for NaN (nothing measured; JSON has no NaN)."""
    return None if math.isnan(x) else round(x, digits)


def square(mount: CameraMount) -> CameraMount:
    """``mount`` without its turn and roll."""
    return CameraMount(mount.kind, mount.offset_m, mount.pitch_deg)


def rig_case(yaw: float, roll: float, frames: int) -> dict[str, dict[str, float]]:
    mount = CameraMount("forward", (0.20, 0.0, 0.15), 0.0, yaw, roll)
    with CorridorRig(kinds=("forward",), mounts={"forward": mount}) as rig:
        intr = rig.cameras["forward"].intrinsics
        ests = {"forward": LoomEstimator(intr, mount, rig.landmarks),
                "forward:square": LoomEstimator(intr, square(mount), rig.landmarks)}
        res = landmark_run(rig, arc_path(frames, 1.0, 0.0), ests)
    out = {}
    for name, key in (("forward", "known"), ("forward:square", "square")):
        fig = tau_figures(s for s in res.samples if s.camera == name)
        out[key] = {k: figure(fig[k]) for k in ("tau_median_rel_err", "valid_fraction",
                                                 "n_in_view")}
    return out


def trial_case(yaw: float, seeds: list[int]) -> dict[str, dict[str, Any]]:
    """Trials with the camera turned ``yaw`` degrees: known (``camera_mount`` turned), told
    square (the calibration error ``mount_yaw_error_deg``), and told square without the
    visual compass."""
    known = {"camera_mount": CameraMount("forward", (0.20, 0.0, 0.15), 0.0, yaw)}
    square = {"mount_yaw_error_deg": yaw}

    def no_compass(ctx: Any) -> VisionPerceiver:
        return VisionPerceiver.build(*ctx.calibration, dict(ctx.landmarks), ctx.leader_spec,
                                     EstimatorConfig(pose=PoseFilterConfig(compass_std_floor=1e6)))

    out = {}
    for key, settings in (("known", known), ("square", square),
                          ("square_no_compass", {**square, "perception": no_compass})):
        goals, errs, clear = 0, [], []
        for seed in seeds:
            r = Trial(TrialConfig(seed=seed, **settings)).run()
            goals += r.outcome == "goal"
            errs.append(figure(r.metrics.get("tau_median_rel_err", math.nan), 3))
            clear.append(round(r.metrics["min_clearance_m"], 3))
            print(f"yaw {yaw:+g} {key} seed {seed}: {r.outcome}, tau error {errs[-1]}, "
                  f"nearest {clear[-1]} m", flush=True)
        out[key] = {"goals": goals, "seeds": len(seeds), "tau_median_rel_err": errs,
                    "min_clearance_m": clear}
    return out


def walls_case(world: str, yaw: float, roll: float, seeds: list[int]
               ) -> dict[str, dict[str, Any]]:
    """Tau balancing in ``world`` with the camera known to be turned ``yaw`` and rolled
    ``roll`` degrees, its bands in the square camera's columns and in the image's own."""
    mount = CameraMount("forward", (0.20, 0.0, 0.15), 0.0, yaw, roll)
    out = {}
    variants = (("square_bands", True), ("image_columns", False))
    for key, square_bands in variants[:1] if yaw == roll == 0.0 else variants:
        config = EstimatorConfig(region_tau=RegionConfig(square_bands=square_bands))

        def perceiver(ctx: Any, config: EstimatorConfig = config) -> VisionPerceiver:
            return VisionPerceiver.build(*ctx.calibration, dict(ctx.landmarks),
                                         ctx.leader_spec, config)

        goals, clear, offsets = 0, [], []
        for seed in seeds:
            trial = Trial(TrialConfig(world=world, seed=seed, camera_mount=mount,
                                      perception=perceiver))
            r = trial.run()
            goals += r.outcome == "goal" and not r.metrics.get("collisions")
            clear.append(round(r.metrics["min_clearance_m"], 3))
            line = f"{world} yaw {yaw:+g} roll {roll:g} {key} seed {seed}: {r.outcome}, " \
                   f"nearest {clear[-1]} m"
            if world == "wall-corridor":
                geometry = WorldGeometry(trial.world)
                xy = np.array([p[:2] for p in r.logs["follower"].pose])
                off, straight = centre_offsets(geometry, xy, geometry.world.start.heading)
                offsets.append(round(float(np.mean(off[straight])), 3))
                line += f", centre-line offset {offsets[-1]:+.3f} m"
            print(line, flush=True)
        out[key] = {"goals": goals, "seeds": len(seeds), "min_clearance_m": clear}
        if offsets:
            out[key]["centre_offset_mean_m"] = offsets
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--yaw", type=float, default=8.0, help="the trials' turn, degrees")
    ap.add_argument("--frames", type=int, default=330, help="frames of the corridor run")
    ap.add_argument("--wall-yaw", type=float, default=12.0,
                    help="the wall corridors' turn, degrees")
    ap.add_argument("--only", choices=("rig", "trials", "walls"), help="run one part")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    out: dict[str, Any] = {}
    if args.only in (None, "rig"):
        for name, (yaw, roll) in RIG_CASES.items():
            for key, fig in rig_case(yaw, roll, args.frames).items():
                out[f"rig_{name}_{key}"] = fig
    if args.only in (None, "trials"):
        seeds = list(range(2, 2 + args.seeds))
        for name, yaw in (("left", args.yaw), ("right", -args.yaw)):
            for key, fig in trial_case(yaw, seeds).items():
                out[f"trial_{name}{args.yaw:g}_{key}"] = fig
    if args.only in (None, "walls"):
        cases = {"square": (0.0, 0.0), f"left{args.wall_yaw:g}": (args.wall_yaw, 0.0),
                 f"right{args.wall_yaw:g}": (-args.wall_yaw, 0.0), "roll10": (0.0, 10.0)}
        for world in ("wall-corridor", "wall-corridor-L"):
            for name, (yaw, roll) in cases.items():
                for key, fig in walls_case(world, yaw, roll, list(range(args.seeds))).items():
                    out[f"walls_{world}_{name}_{key}"] = fig
    out["bench_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out))  # noqa: T201


if __name__ == "__main__":
    main()
