"""A vision population: four PyBullet rovers, each with its own camera and loom estimator,
enter the default corridor at the times of a Poisson process and cross it without a collision,
and every follower finds the rover ahead of it in its images and follows it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from pathstats.report import analyse
from trials.population.vision import (
    MIN_HEADWAY_S,
    entry_times,
    run_vision_population,
    vision_population_config,
)


def test_entry_times_are_poisson_arrivals_through_a_one_at_a_time_entry():
    times = entry_times(4, 0.961, 0)
    assert times[0] == 0.0 and np.all(np.diff(times) >= MIN_HEADWAY_S - 1e-12)
    # With no headway binding (a slow rate), the gaps are the Poisson process's: exponential of
    # mean 1/rate (KS test over many gaps) and different per seed.
    gaps = np.diff(entry_times(2000, 0.05, 1))
    assert np.all(gaps >= MIN_HEADWAY_S)
    free = gaps[gaps > MIN_HEADWAY_S]
    assert stats.kstest(free - MIN_HEADWAY_S, "expon", args=(0, 1 / 0.05)).pvalue > 0.01
    assert entry_times(4, 0.961, 1) != times
    config = vision_population_config(4, seed=0)
    assert [v.enter_s for v in config.vehicles] == times
    assert [v.follows for v in config.vehicles] == [None, "r0", "r1", "r2"]
    assert config.timeout_s > times[-1]


@pytest.mark.slow
def test_four_vision_rovers_cross_the_corridor_each_following_the_one_ahead():
    result, tracks = run_vision_population(4, seed=0)
    assert {n: m["outcome"] for n, m in result.vehicle_metrics.items()} == dict.fromkeys(
        ("r0", "r1", "r2", "r3"), "goal"), result.collided_with
    dt = 1.0 / result.config.camera_hz
    for v in result.config.vehicles:  # each entered at its time, not before
        assert v.enter_s <= result.logs[v.name].t[0] < v.enter_s + dt, v.name
    for name, ahead in (("r1", "r0"), ("r2", "r1"), ("r3", "r2")):
        me, front = (np.asarray(result.logs[n].pose) for n in (name, ahead))
        # the rover ahead entered earlier: its pose at the follower's i-th tick
        lag = int(round((result.logs[name].t[0] - result.logs[ahead].t[0]) / dt))
        assert lag >= 1 and np.isclose(result.logs[ahead].t[lag], result.logs[name].t[0])
        ticks = [(i, p.leader) for i, p in enumerate(result.vehicle_percepts[name])
                 if p.leader is not None and p.leader.valid]
        assert len(ticks) >= 0.5 * len(me), name  # the leader found in the images

        def true_rx(i: int, me=me, front=front, lag=lag) -> float:
            d = front[i + lag, :2] - me[i, :2]
            return float(d @ (math.cos(me[i, 2]), math.sin(me[i, 2])))
        err = np.median([abs(lp.r_x - true_rx(i)) for i, lp in ticks])
        assert err < 0.15, (name, err)  # ... and it is the rover ahead
        modes = result.logs[name].mode
        assert sum(m == "u_f[leader]" for m in modes) >= 0.25 * len(modes), name
    an = analyse(tracks)
    assert an.mean.message.startswith("ellipses skipped")  # 4 paths: fewer than 20
    assert len(an.pairs) >= 3
