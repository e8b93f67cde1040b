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


def test_entry_times_at_a_rate_far_above_the_queue_s_enter_one_headway_apart():
    """Closed form: when every rover arrives within a tiny fraction of a headway (θ = 10⁶ 1/s),
    the queue lets them in at exactly 0, h, 2h, ... (h = MIN_HEADWAY_S), each a headway after
    the previous *entry*, not after the previous arrival."""
    assert entry_times(6, 1e6, 0) == [i * MIN_HEADWAY_S for i in range(6)]


def test_entry_gaps_are_not_a_draw_of_the_trials_own_random_streams():
    """The entry gaps come from a stream of their own: at a rate so slow that the queue never
    binds, the gaps differ from the same exponential draw on the entry pose's stream
    (``default_rng(seed)``) and on each rover's odometry and camera streams (the trial's
    ``_streams``), which would otherwise correlate entry times with a rover's noise."""
    from trials.sim.trial import _streams

    n, rate, seed = 6, 0.001, 5
    gaps = np.diff(entry_times(n, rate, seed))
    assert np.all(gaps > MIN_HEADWAY_S)  # the queue did not bind: gaps are the draws
    streams = [seed] + [s for k in range(n) for s in _streams(seed, k)]
    for stream in streams:
        same = np.random.default_rng(stream).exponential(1.0 / rate, n - 1)
        assert not np.allclose(gaps, same), stream


def test_entry_times_refuse_no_vehicles_and_a_zero_rate_by_name():
    """``entry_times`` checks its own inputs: zero rovers and a rate of 0 are refused with the
    input's name, not a numpy error or a division by zero."""
    with pytest.raises(ValueError, match="vehicles"):
        entry_times(0, 1.0, 0)
    with pytest.raises(ValueError, match=r"rate \(1/s\)"):
        entry_times(2, 0.0, 0)


def test_vision_population_config_takes_up_to_the_documented_number_of_rovers():
    """``MAX_VISION_VEHICLES`` rovers are accepted (at a fast rate, so the trial fits), one
    more is refused."""
    from trials.population.vision import MAX_VISION_VEHICLES

    config = vision_population_config(MAX_VISION_VEHICLES, rate=100.0)
    assert len(config.vehicles) == MAX_VISION_VEHICLES
    with pytest.raises(ValueError, match="vehicles"):
        vision_population_config(MAX_VISION_VEHICLES + 1, rate=100.0)


def test_vision_population_config_passes_seed_and_world_and_times_out_after_the_last_entry():
    """The trial gets the population's seed and the trial's default world, and by default
    lasts ``AFTER_LAST_ENTRY_S`` past the last rover's entry (the seed of 9 over a slow rate,
    so the last entry is well past that span itself)."""
    from trials.population.vision import AFTER_LAST_ENTRY_S
    from trials.sim.trial import TrialConfig

    config = vision_population_config(3, seed=9, rate=0.02)
    times = entry_times(3, 0.02, 9)
    assert times[-1] > AFTER_LAST_ENTRY_S
    assert config.seed == 9 and config.world == TrialConfig().world
    assert config.timeout_s == pytest.approx(times[-1] + AFTER_LAST_ENTRY_S)


def test_a_population_whose_last_entry_leaves_too_little_of_the_longest_trial_is_refused():
    """A last entry before ``MAX_TIMEOUT_S`` but less than ``AFTER_LAST_ENTRY_S`` before it is
    refused (the default timeout would pass the limit); a caller's own ``timeout_s`` is kept
    as given and skips that check."""
    from trials.population.vision import AFTER_LAST_ENTRY_S
    from trials.sim.config import MAX_TIMEOUT_S

    lo, hi = MAX_TIMEOUT_S - AFTER_LAST_ENTRY_S, MAX_TIMEOUT_S
    rates = [r for r in np.geomspace(1e-5, 1e-2, 400)
             if lo + 1.0 < entry_times(2, float(r), 0)[-1] < hi - 1.0]
    assert rates  # the last entry falls in the window for some rate
    rate = float(rates[0])
    with pytest.raises(ValueError, match="a trial lasts at most"):
        vision_population_config(2, rate=rate)
    config = vision_population_config(2, rate=rate, timeout_s=10.0)
    assert config.timeout_s == 10.0
    assert vision_population_config(2, rate=1e-6, timeout_s=5.0).timeout_s == 5.0


def test_run_vision_population_makes_one_track_per_rover_that_moved(monkeypatch, caplog):
    """The tracks are the logs' own times and (x, y) (not the heading); a rover with fewer than
    two samples (it entered as the trial ended) is left out with a warning (a stand-in trial
    returns hand-made logs)."""
    import logging
    from types import SimpleNamespace

    from trials.population import vision
    from trials.sim.vehicle import VehicleLog

    logs = {"r0": VehicleLog(t=[0.0, 0.1, 0.2], pose=[(1.0, 2.0, 0.5), (1.1, 2.2, 0.6),
                                                      (1.3, 2.3, 0.7)]),
            "r1": VehicleLog(t=[0.5, 0.6], pose=[(4.0, -1.0, 3.0), (4.5, -1.5, 3.1)]),
            "r2": VehicleLog(t=[0.6], pose=[(9.0, 9.0, 0.0)])}
    seen = {}

    class StandIn:
        def __init__(self, config):
            seen["config"] = config

        def run(self):
            return SimpleNamespace(logs=logs)

    monkeypatch.setattr(vision, "Trial", StandIn)
    with caplog.at_level(logging.WARNING, logger=vision.__name__):
        result, tracks = run_vision_population(3, seed=2)
    assert result.logs is logs and len(seen["config"].vehicles) == 3
    assert [t.id for t in tracks] == ["r0", "r1"]
    np.testing.assert_array_equal(tracks[0].t, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(tracks[0].xy, [[1.0, 2.0], [1.1, 2.2], [1.3, 2.3]])
    np.testing.assert_array_equal(tracks[1].t, [0.5, 0.6])
    np.testing.assert_array_equal(tracks[1].xy, [[4.0, -1.0], [4.5, -1.5]])
    assert any("r2" in r.getMessage() and "left out" in r.getMessage() for r in caplog.records)
