"""Vision-mode populations: PyBullet rovers, each with its own camera, loom estimator and
supervisor, in one trial (``trials.sim``), each following the rover ahead of it from images.

A trial starts every rover at t = 0, so emergence at different times is mapped to distance: the
rovers form a queue behind the entry pose, the n-th starting ``behind_m[n]`` back, with gaps
drawn from the Poisson gaps of rate θ and scaled to fit the world's run-up before the entry line
(at rover speed a bat's 1 s gap would be 10 m, more than the corridor's 3 m run-up). The first
rover has no leader; each other one follows the rover ahead. Their paths become
:class:`~pathstats.tracks.Track` objects for :mod:`pathstats`.
"""

from __future__ import annotations

import numpy as np

from contract.checks import check_int, check_number
from pathstats.tracks import Track
from trials.sim.trial import Trial, TrialConfig, TrialResult, VehicleConfig
from worlds.loader import load_world

#: the closest two rovers start (m); their vision finds a leader from about this range
MIN_GAP_M = 0.7


def queue(n: int, rate: float, seed: int, run_up_m: float) -> list[float]:
    """Start distances behind the entry pose (m) of ``n`` rovers, first one 0."""
    check_int("vehicles", n, ge=1)
    check_number("rate (1/s)", rate, gt=0)
    gaps = np.random.default_rng([seed, 3]).exponential(1.0 / rate, n - 1)
    room = run_up_m - MIN_GAP_M * (n - 1)
    if room < 0:
        raise ValueError(f"{n} rovers do not fit the {run_up_m:.1f} m run-up "
                         f"({MIN_GAP_M} m apart at least)")
    extra = gaps / max(gaps.sum(), 1e-9) * room * 0.9 if n > 1 else gaps
    return [0.0, *np.cumsum(MIN_GAP_M + extra).tolist()]


def vision_population_config(n: int = 4, *, world: str = "bamberger-corridor", seed: int = 0,
                             rate: float = 0.961, **trial) -> TrialConfig:
    """The trial of a vision population of ``n`` rovers (see the module docstring)."""
    w = load_world(world)
    run_up = w.start.mean[0] - w.bounds.x_min - 0.4
    behind = queue(n, rate, seed, run_up)
    names = [f"r{i}" for i in range(n)]
    vehicles = [VehicleConfig(names[i], "vision", follows=names[i - 1] if i else None,
                              behind_m=behind[i]) for i in range(n)]
    return TrialConfig(world=world, seed=seed, vehicles=tuple(reversed(vehicles)), **trial)


def run_vision_population(n: int = 4, **kw) -> tuple[TrialResult, list[Track]]:
    """Run it; the result and one track per rover (time, x, y at the control ticks)."""
    result = Trial(vision_population_config(n, **kw)).run()
    tracks = []
    for name, log in sorted(result.logs.items()):
        pose = np.asarray(log.pose, float)
        tracks.append(Track(name, np.asarray(log.t, float), pose[:, :2]))
    return result, tracks
