"""Vision-mode populations: PyBullet rovers, each with its own camera, loom estimator and
supervisor, in one trial (``trials.sim``), each following the rover ahead of it from images.

The rovers emerge as a Poisson process in time: they arrive at the entry pose at the times of a
Poisson process of rate θ (the first at t = 0), and each enters the running trial at its time
(``VehicleConfig.enter_s``: until then it is not in the world, and no camera sees it). The entry
is a queue: a rover that arrives less than :data:`MIN_HEADWAY_S` after the one before it waits
until then, so that the one ahead has driven clear of the entry pose (ASSUMPTION: one rover
through the entry at a time). At θ = 0.961 1/s, 1 − e^−θ ≈ 62 % of the Poisson gaps are shorter
than 1 s, so most rovers enter at the queue's pace; a lower ``rate`` leaves more of the
Poisson gaps intact.
The rate is in the trial's time at rover speed, so a rover's gap of 1 s is 1 m where a bat's is
10 m: a handful of rovers share the corridor at once. The first rover has no leader; each
other one follows the rover ahead. Their paths become :class:`~pathstats.tracks.Track` objects
for :mod:`pathstats`, with the trial's times (emergence included).
"""

from __future__ import annotations

import logging

import numpy as np

from contract.checks import check_int, check_number
from pathstats.tracks import Track
from trials.sim.config import MAX_TIMEOUT_S
from trials.sim.trial import Trial, TrialConfig, TrialResult, VehicleConfig

logger = logging.getLogger(__name__)

#: the shortest time between two rovers' entries (s): at 1 m/s, from rest, the one ahead has
#: driven 0.83 m by then, clear of the entry pose (a rover is 0.32 m long)
MIN_HEADWAY_S = 1.0
#: the trial runs at most this long after the last rover's entry (s): a rover crosses the
#: default corridor to its plan's finish in about 17 s at 1 m/s
AFTER_LAST_ENTRY_S = 40.0
#: the most rovers of a vision population (each renders its camera every frame)
MAX_VISION_VEHICLES = 32


def entry_times(n: int, rate: float, seed: int) -> list[float]:
    """Entry times (s) of ``n`` rovers: arrivals of a Poisson process of rate ``rate`` (1/s),
    the first at 0 (independent exponential gaps, from ``default_rng([seed, 3])``), through a
    queue at the entry that lets one rover in every :data:`MIN_HEADWAY_S` at most."""
    check_int("vehicles", n, ge=1)
    check_number("rate (1/s)", rate, gt=0)
    arrivals = np.concatenate([[0.0], np.cumsum(
        np.random.default_rng([seed, 3]).exponential(1.0 / rate, n - 1))])
    times = [0.0]
    for a in arrivals[1:]:
        times.append(max(float(a), times[-1] + MIN_HEADWAY_S))
    return times


def vision_population_config(n: int = 4, *, world: str = "bamberger-corridor", seed: int = 0,
                             rate: float = 0.961, **trial) -> TrialConfig:
    """The trial of a vision population of ``n`` rovers (see the module docstring); the
    subject is the first rover, ``r0``."""
    check_int("vehicles", n, ge=1, le=MAX_VISION_VEHICLES)
    times = entry_times(n, rate, seed)
    if "timeout_s" not in trial and times[-1] + AFTER_LAST_ENTRY_S > MAX_TIMEOUT_S:
        raise ValueError(f"the last of {n} rovers enters at {times[-1]:.0f} s at rate "
                         f"{rate:g} 1/s, and a trial lasts at most {MAX_TIMEOUT_S:g} s "
                         f"({AFTER_LAST_ENTRY_S:g} s after the last entry): raise the rate or "
                         "take fewer vehicles")
    names = [f"r{i}" for i in range(n)]
    vehicles = tuple(VehicleConfig(names[i], "vision", follows=names[i - 1] if i else None,
                                   enter_s=times[i]) for i in range(n))
    trial.setdefault("timeout_s", times[-1] + AFTER_LAST_ENTRY_S)
    return TrialConfig(world=world, seed=seed, vehicles=vehicles, **trial)


def run_vision_population(n: int = 4, **kw) -> tuple[TrialResult, list[Track]]:
    """Run it; the result and one track per rover (time, x, y at the control ticks from its
    entry on)."""
    result = Trial(vision_population_config(n, **kw)).run()
    tracks = []
    for name, log in sorted(result.logs.items()):
        if len(log.t) < 2:  # entered too late to move (the trial ended first)
            logger.warning("population: rover %s has %d samples; left out of the tracks",
                           name, len(log.t))
            continue
        pose = np.asarray(log.pose, float)
        tracks.append(Track(name, np.asarray(log.t, float), pose[:, :2]))
    return result, tracks
