"""Vehicles that enter a running trial (``VehicleConfig.enter_s``): before its time a vehicle
is not in the world (no body, unseen by cameras, not logged), then it appears at its start pose
with its clock at the trial's time; the trial ends only once it has entered and finished.

The reference for "unseen" is the same trial without the late vehicle: the subject's images and
path are identical tick for tick until the late vehicle enters, in its field of view, and differ
from then on."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robots.odometry import OdometryNoiseModel
from trials.sim.perception import TruthPerceiver
from trials.sim.trial import Trial, TrialConfig, TrialConfigError, VehicleConfig

ENTER_S = 0.5


def _config(with_late: bool, render: bool = True, **kw) -> TrialConfig:
    subject = VehicleConfig("subject", "truth", behind_m=2.0)
    late = VehicleConfig("late", "truth", enter_s=ENTER_S)
    vehicles = (subject, late) if with_late else (subject,)
    return TrialConfig(vehicles=vehicles, seed=1, pixel_std=0.0, render_frames=render,
                       odometry_noise=OdometryNoiseModel.none(), **kw)


def _frames_and_bodies(config: TrialConfig, seconds: float):
    run = Trial(config).start()
    frames, bodies, ts = [], [], []
    try:
        while run.t < seconds:
            frames.append(run.frame.rgb.copy())
            bodies.append(len(run.sim.rovers))
            ts.append(run.t)
            run.act()
    finally:
        run.close()
    return np.asarray(ts), frames, bodies


def test_a_vehicle_is_not_in_the_world_before_its_entry_time() -> None:
    ts, alone, _ = _frames_and_bodies(_config(False, timeout_s=2.0), 1.0)
    ts2, with_late, bodies = _frames_and_bodies(_config(True, timeout_s=2.0), 1.0)
    assert np.array_equal(ts, ts2)
    before = ts < ENTER_S - 1e-9
    assert before.any() and (~before).any()
    # No body before the entry tick, one more from it on.
    assert {b for b, early in zip(bodies, before, strict=True) if early} == {1}
    assert {b for b, early in zip(bodies, before, strict=True) if not early} == {2}
    # The subject's camera sees nothing of it before it enters, and sees it (2 m ahead) after.
    for a, b, early in zip(alone, with_late, before, strict=True):
        assert np.array_equal(a, b) == bool(early)


class _Clocked(TruthPerceiver):
    """Exact percepts, recording the trial's time and the odometry's at every tick."""

    clocks: list[tuple[float, float]] = []

    def perceive(self, observation):
        self.clocks.append((observation.t, observation.odometry.t))
        return super().perceive(observation)


def test_a_late_vehicle_enters_at_its_start_pose_with_the_trials_clock() -> None:
    _Clocked.clocks = []
    config = _config(True, render=False)
    late_cfg = VehicleConfig("late", lambda ctx: _Clocked(ctx.remembered), enter_s=ENTER_S)
    result = Trial(replace(config, vehicles=(config.vehicles[0], late_cfg))).run()
    assert result.outcome == "goal"  # both entered and finished
    late, subject = result.logs["late"], result.logs["subject"]
    dt = 1.0 / result.config.camera_hz
    assert ENTER_S <= late.t[0] < ENTER_S + dt and subject.t[0] == 0.0
    assert len(late.t) < len(subject.t) and late.t[-1] == subject.t[-1]
    # It enters where a vehicle with behind_m = 0 starts: 2 m ahead of the subject's start,
    # along the entry model's mean heading (+x here), on the same line of y.
    start_subject, start_late = np.asarray(subject.pose[0]), np.asarray(late.pose[0])
    assert start_late[0] - start_subject[0] == pytest.approx(2.0, abs=1e-3)
    assert start_late[1] == pytest.approx(start_subject[1], abs=1e-3)
    # Its odometry clock starts at its entry time: odometry time = trial time, tick by tick.
    trial_t, odo_t = np.asarray(_Clocked.clocks).T
    assert np.array_equal(trial_t, late.t) and np.allclose(odo_t, trial_t, atol=1e-9)
    assert result.vehicle_metrics["late"]["time_s"] == result.t_end


def test_a_vehicle_that_never_enters_keeps_the_trial_from_reaching_the_goal() -> None:
    config = TrialConfig(vehicles=(VehicleConfig("subject", "truth"),
                                   VehicleConfig("never", "truth", enter_s=99.0)),
                         seed=1, timeout_s=20.0)
    result = Trial(config).run()
    assert result.outcome == "timeout" and len(result.logs["never"].t) == 0
    assert result.vehicle_metrics["never"]["path_length_m"] == 0.0


@pytest.mark.parametrize("bad", [-1.0, float("nan")])
def test_entry_time_is_checked(bad: float) -> None:
    with pytest.raises(TrialConfigError, match="enter_s"):
        VehicleConfig("v", "truth", enter_s=bad)


def test_the_subject_enters_at_zero() -> None:
    with pytest.raises(TrialConfigError, match="subject.*enters at 0"):
        TrialConfig(vehicles=(VehicleConfig("a", "truth", enter_s=1.0),
                              VehicleConfig("b", "truth")))
