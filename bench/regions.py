"""Region time-to-transit against the walls' truth, and tau balancing in the wall corridors.

    .venv/bin/python bench/regions.py [--seeds 10] [--no-blind]

1. ``region_tau_median_rel_err``: seed 0 of ``wall-corridor`` and of ``wall-corridor-L``,
   vision perception, tau balancing; at every control tick each valid band's ``τ`` against
   the truth of the same band: the trimmed mean (docs/math.md, "Region time-to-transit") of
   the exact ``τ`` of the wall (or box) points behind the band's member tracks, ray-cast in
   the world's geometry from the true pose with the true speed
   (``trials.analysis.band_tau.BandErrors``). Split into ``_straight`` and
   ``_turning`` ticks (true yaw rate below / above 0.15 rad/s).
2. ``tau_balancing_successes`` (``wall-corridor``) and ``tau_balancing_successes_L``: seeds
   0 … N-1 with the world's entry noise, vision perception, the world's plan (tau balancing);
   a success reaches the goal without touching a wall or the box. With ``blind_`` the same
   trials with the images withheld (no region τ: the ablation). ``centre_dist_mean_m``: per
   seed the mean distance from the corridor's centre line over the straight section
   (``trials.analysis.corridor.centre_offsets``), the worst seed of the straight corridor.

Prints one line per trial and, last, one JSON line of figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package: drop this folder from the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import math
import time

import numpy as np

from trials.analysis.band_tau import BandErrors
from trials.analysis.corridor import centre_offsets
from trials.sim.trial import Trial, TrialConfig
from worlds.geometry import WorldGeometry

WORLDS = ("wall-corridor", "wall-corridor-L")
TURNING_RAD_S = 0.15


def band_errors(world: str, seed: int = 0) -> tuple[list[float], list[float], str]:
    """Relative errors of the valid bands on straight and on turning ticks, and the outcome."""
    trial = Trial(TrialConfig(world=world, seed=seed, perception="vision", render_frames=False))
    run = trial.start()
    bands = BandErrors(trial.geometry)
    try:
        while not run.done:
            bands.measure(run)
            run.act()
    finally:
        run.close()
    straight = [e.rel_err for e in bands.errors if abs(e.yaw_rate) <= TURNING_RAD_S]
    turning = [e.rel_err for e in bands.errors if abs(e.yaw_rate) > TURNING_RAD_S]
    return straight, turning, run.result.outcome if run.result else "error"


def trials(world: str, perception: str, seeds: int) -> tuple[int, list[float]]:
    """Successes and per-seed mean centre-line distances (straight section) of ``seeds``."""
    wins, dists = 0, []
    for seed in range(seeds):
        r = Trial(TrialConfig(world=world, seed=seed, perception=perception,
                              render_frames=False)).run()
        geometry = WorldGeometry(Trial(TrialConfig(world=world)).world)
        xy = np.array([p[:2] for p in r.logs["follower"].pose])
        off, straight = centre_offsets(geometry, xy, geometry.world.start.heading)
        dist = float(np.mean(np.abs(off[straight]))) if straight.any() else math.nan
        success = r.outcome == "goal" and not r.metrics.get("collisions")
        wins += success
        dists.append(dist)
        print(f"{world} {perception} seed {seed}: {r.outcome} min_clearance "
              f"{r.metrics['min_clearance_m']:.2f} m, centre distance {dist:.3f} m, "
              f"{r.metrics['time_s']:.1f} s", flush=True)
    return wins, dists


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--no-blind", action="store_true", help="skip the ablation")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out: dict[str, object] = {}
    straight, turning = [], []
    for world in WORLDS:
        s, t, outcome = band_errors(world)
        print(f"{world} seed 0 band errors: {len(s)} straight, {len(t)} turning, {outcome}",
              flush=True)
        straight += s
        turning += t
    out["region_tau_median_rel_err"] = round(float(np.median(straight + turning)), 4)
    out["region_tau_median_rel_err_straight"] = round(float(np.median(straight)), 4)
    out["region_tau_median_rel_err_turning"] = (round(float(np.median(turning)), 4)
                                                if turning else None)
    out["region_tau_p90_rel_err"] = round(float(np.percentile(straight + turning, 90)), 4)
    for world, suffix in zip(WORLDS, ("", "_L"), strict=True):
        wins, dists = trials(world, "vision", args.seeds)
        out[f"tau_balancing_successes{suffix}"] = wins
        out[f"centre_dist_mean_m{suffix}"] = round(float(np.nanmax(dists)), 4)
        if not args.no_blind:
            out[f"blind_successes{suffix}"] = trials(world, "blind", args.seeds)[0]
    out["seeds"] = args.seeds
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out), flush=True)  # noqa: T201


if __name__ == "__main__":
    main()
