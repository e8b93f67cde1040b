"""A vision population: four PyBullet rovers, each with its own camera and loom estimator,
cross the default corridor without a collision, and every follower finds the rover ahead of it
in its images and follows it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathstats.report import analyse
from trials.population.vision import queue, run_vision_population


def test_the_queue_fits_the_run_up_with_poisson_ordered_gaps():
    behind = queue(4, 0.961, 0, 2.6)
    gaps = np.diff(behind)
    assert behind[0] == 0.0 and behind[-1] <= 2.6 and np.all(gaps >= 0.7)
    with pytest.raises(ValueError, match="5 rovers do not fit the 2.6 m run-up"):
        queue(5, 0.961, 0, 2.6)


@pytest.mark.slow
def test_four_vision_rovers_cross_the_corridor_each_following_the_one_ahead():
    result, tracks = run_vision_population(4, seed=0)
    assert {n: m["outcome"] for n, m in result.vehicle_metrics.items()} == dict.fromkeys(
        ("r0", "r1", "r2", "r3"), "goal"), result.collided_with
    for name, ahead in (("r1", "r0"), ("r2", "r1"), ("r3", "r2")):
        me, front = (np.asarray(result.logs[n].pose) for n in (name, ahead))
        ticks = [(i, p.leader) for i, p in enumerate(result.vehicle_percepts[name])
                 if p.leader is not None and p.leader.valid]
        assert len(ticks) >= 0.5 * len(me), name  # the leader found in the images

        def true_rx(i: int, me=me, front=front) -> float:
            d = front[i, :2] - me[i, :2]
            return float(d @ (math.cos(me[i, 2]), math.sin(me[i, 2])))
        err = np.median([abs(lp.r_x - true_rx(i)) for i, lp in ticks])
        assert err < 0.15, (name, err)  # ... and it is the rover ahead
        modes = result.logs[name].mode
        assert sum(m == "u_f[leader]" for m in modes) >= 0.25 * len(modes), name
    an = analyse(tracks)
    assert an.mean.message.startswith("ellipses skipped")  # 4 paths: fewer than 20
    assert len(an.pairs) >= 3
