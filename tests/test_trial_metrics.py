"""Short truth trials: metrics recomputed from the logged path (the minimum clearance from the
world's geometry, the path length from the positions), the real-time factor from its
definition (simulated s per wall s), the field of view under a focal error, the timeout step
and a late vehicle's entry tick."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.urdf import RoverSpec
from trials.sim.config import TrialConfig
from trials.sim.task import CorridorTask
from trials.sim.trial import Trial
from trials.sim.vehicle import VehicleConfig
from worlds.geometry import WorldGeometry


@pytest.fixture(scope="module")
def timed_out():
    """2 simulated seconds in the corridor at scale 0.3 (it ends as a timeout, not done)."""
    return Trial(TrialConfig(perception="truth", scale=0.3, speed=2.0, seed=7, timeout_s=2.0,
                             render_frames=False)).run()


def test_a_timeout_is_no_success_and_no_collision(timed_out) -> None:
    m = timed_out.metrics
    assert timed_out.outcome == m["outcome"] == "timeout"
    assert (m["success"], m["collisions"]) == (False, 0)
    assert m["time_s"] == pytest.approx(2.0)


def test_min_clearance_and_path_length_follow_from_the_path(timed_out) -> None:
    path = timed_out.path()
    assert len(path) > 10
    clear = (WorldGeometry(timed_out.world).clearance(path)
             - RoverSpec().footprint_radius)
    assert clear.max() - clear.min() > 0.05  # the clearance changes along the path
    assert timed_out.metrics["min_clearance_m"] == pytest.approx(float(clear.min()), abs=1e-9)
    steps = np.hypot(*np.diff(path, axis=0).T)
    assert timed_out.metrics["path_length_m"] == pytest.approx(float(steps.sum()))


def test_the_real_time_factor_is_simulated_over_wall_seconds(timed_out) -> None:
    m = timed_out.metrics
    assert m["wall_s"] > 0
    assert m["rtf"] == pytest.approx(m["time_s"] / m["wall_s"])


def test_the_metrics_use_the_field_of_view_the_focal_error_gives(monkeypatch) -> None:
    """With focal lengths 1.5 times the calibration's, the 90 degree camera sees
    2 atan(tan(45 deg) / 1.5) = 67.38 degrees: the metrics' field of view (in_view)."""
    seen = []
    original = CorridorTask.metrics

    def spy(self, outcome, t_end, vehicle, perception, hfov_deg, switches):
        seen.append(hfov_deg)
        return original(self, outcome, t_end, vehicle, perception, hfov_deg, switches)

    monkeypatch.setattr(CorridorTask, "metrics", spy)
    Trial(TrialConfig(perception="blind", scale=0.3, speed=2.0, seed=7, timeout_s=0.5,
                      hfov_deg=90.0, focal_error_frac=0.5)).run()
    assert seen == [pytest.approx(math.degrees(2.0 * math.atan(1.0 / 1.5)))]


def test_the_timeout_is_the_nearest_physics_step() -> None:
    """0.29 s at 100 Hz is 29 steps, though 0.29 * 100 is 28.999999999999996 in floats."""
    r = Trial(TrialConfig(perception="truth", scale=0.3, speed=2.0, seed=7, timeout_s=0.29,
                          physics_hz=100.0, camera_hz=20.0)).run()
    assert r.outcome == "timeout"
    assert r.t_end == pytest.approx(0.29, abs=1e-12)


def test_a_vehicle_enters_at_the_tick_its_entry_time_names_despite_float_error() -> None:
    """enter_s = 0.1 + 0.2 (0.30000000000000004 in floats) enters at the 0.3 s tick (step 72
    of 240 Hz, a 30 Hz tick), not one tick later."""
    vehicles = (VehicleConfig("a", "truth"), VehicleConfig("b", "truth", enter_s=0.1 + 0.2))
    r = Trial(TrialConfig(perception="truth", scale=0.3, speed=2.0, seed=7, timeout_s=0.5,
                          vehicles=vehicles)).run()
    assert r.logs["b"].t[0] == pytest.approx(0.3, abs=1e-12)
    assert r.logs["a"].t[0] == 0.0
