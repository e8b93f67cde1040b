"""The loom estimator on the rover's own cameras (PyBullet TinyRenderer) in the straight test
corridor (``worlds/data/test-corridor.toml``), against exact geometry
(``trials.analysis.evaluate``).

The acceptance figures themselves are printed by ``bench/loom_accuracy.py``; these tests assert
the issue's (looser) bounds: τ median relative error <= 0.10, valid fraction >= 0.9, leader
``α`` median error <= 3 degrees and ``r_x`` median relative error <= 0.10.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from trials.analysis.evaluate import (
    CorridorRig,
    LandmarkSample,
    arc_path,
    landmark_run,
    leader_figures,
    leader_run,
    tau_figures,
)
from vision.estimator import EstimatorConfig, LoomEstimator
from vision.loom import LoomConfig


def _estimators(rig: CorridorRig, derotate: bool = True, suffix: str = "") -> dict:
    cfg = EstimatorConfig(loom=LoomConfig(derotate=derotate))
    return {k + suffix: LoomEstimator(c.intrinsics, c.mount, rig.landmarks, config=cfg)
            for k, c in rig.cameras.items()}


def _sample(tau_true, tau, in_view=True, valid=True):
    return LandmarkSample("forward", 0, "a", tau_true, in_view, valid, tau, 5, 1.0, 1.0)


def test_tau_figures_of_hand_made_samples() -> None:
    """In view with 0.3 < τ < 5 s: errors 0.1, 0.2, 0.1 and one invalid sample. Out of the
    count: τ = 0.2 s and τ = 5 s (the window is open) and one out of view."""
    samples = [_sample(1.0, 1.1), _sample(2.0, 1.6), _sample(3.0, 0.0, valid=False),
               _sample(4.0, 4.4), _sample(0.2, 5.0), _sample(5.0, 9.0),
               _sample(1.0, 9.0, in_view=False)]
    fig = tau_figures(samples)
    assert fig["n_in_view"] == 4 and fig["valid_fraction"] == pytest.approx(0.75)
    assert fig["tau_median_rel_err"] == pytest.approx(0.1)
    # numpy's linear percentile of [0.1, 0.1, 0.2] at 90 %: 0.1 + 0.8 * 0.1
    assert fig["tau_p90_rel_err"] == pytest.approx(0.18)


def test_leader_figures_of_hand_made_percepts() -> None:
    """α errors wrap: π - 0.01 against -π + 0.01 is 0.02 rad; r_x errors are relative to the
    truth, |2.2 - 2| / 2 = 0.1; 2 valid percepts of 4 frames."""
    lp = SimpleNamespace
    pairs = [(lp(valid=True, alpha=math.pi - 0.01, r_x=2.2), lp(alpha=-math.pi + 0.01, r_x=2.0)),
             (lp(valid=True, alpha=0.1, r_x=4.4), lp(alpha=0.1 + math.radians(3.0), r_x=4.0)),
             (lp(valid=False, alpha=3.0, r_x=9.0), lp(alpha=0.0, r_x=1.0)),
             (None, lp(alpha=0.0, r_x=1.0))]
    fig = leader_figures(pairs)
    assert fig["leader_valid_fraction"] == 0.5
    assert fig["leader_rx_median_rel_err"] == pytest.approx(0.1)
    assert fig["leader_alpha_median_err_deg"] == pytest.approx(
        (math.degrees(0.02) + 3.0) / 2)


def test_left_camera_passing_trees_tau_and_lateral() -> None:
    with CorridorRig(kinds=("left",)) as rig:
        res = landmark_run(rig, arc_path(70, 1.0, 0.0, x0=1.0), _estimators(rig))
    fig = tau_figures(res.samples)
    assert fig["n_in_view"] >= 25
    assert fig["tau_median_rel_err"] <= 0.10
    assert fig["valid_fraction"] >= 0.9
    lat = [abs(s.lateral - s.lateral_true) / abs(s.lateral_true) for s in res.samples
           if s.valid and s.in_view and s.lateral is not None]
    assert lat and np.median(lat) <= 0.05  # c = f v / |s'| (docs/math.md), trunk centre at 2.5 m


@pytest.mark.slow
def test_straight_driving_all_three_cameras() -> None:
    with CorridorRig(kinds=("forward", "left", "right")) as rig:
        res = landmark_run(rig, arc_path(200, 1.0, 0.0), _estimators(rig))
    fig = tau_figures(res.samples)
    assert fig["n_in_view"] >= 120
    assert fig["tau_median_rel_err"] <= 0.10
    assert fig["valid_fraction"] >= 0.9
    fwd = tau_figures(s for s in res.samples if s.camera == "forward")
    assert fwd["n_in_view"] >= 20 and fwd["tau_median_rel_err"] <= 0.10


@pytest.mark.slow
def test_turning_with_and_without_derotation() -> None:
    with CorridorRig(kinds=("forward", "left", "right")) as rig:
        ests = {**_estimators(rig, True, ":derot"), **_estimators(rig, False, ":raw")}
        res = landmark_run(rig, arc_path(90, 1.0, 0.3, x0=0.0, y0=-0.35, theta0=-0.45), ests)
    good = tau_figures(s for s in res.samples if s.camera.endswith(":derot"))
    raw = tau_figures(s for s in res.samples if s.camera.endswith(":raw"))
    assert good["n_in_view"] >= 40
    assert good["tau_median_rel_err"] <= 0.10
    assert math.isfinite(raw["tau_median_rel_err"])  # some raw tracks pass, and they are off
    assert raw["tau_median_rel_err"] > 3 * good["tau_median_rel_err"]


@pytest.mark.slow
def test_leader_straight_ahead_two_to_six_metres() -> None:
    from robots.urdf import RoverSpec
    from vision.leader import LeaderAppearance

    pairs = []
    with CorridorRig(kinds=("forward",)) as rig:
        rig.add_leader()
        app = LeaderAppearance.from_rover_spec(RoverSpec.leader())
        for gap, y0, th, vl, n in ((2.0, 0.0, 0.0, 1.5, 150), (3.0, 0.3, -math.radians(8), 1.0,
                                                               75)):
            cam = rig.cameras["forward"]
            est = LoomEstimator(cam.intrinsics, cam.mount, leader=app)
            follower = arc_path(n, 1.0, 0.0)
            leader = [(gap + vl * math.cos(th) * o.t, y0 + vl * math.sin(th) * o.t, th, vl)
                      for o in follower]
            pairs += leader_run(rig, est, follower, leader)
    fig = leader_figures(pairs)
    assert all(2.0 <= t.r_x <= 6.0 for _, t in pairs)
    assert fig["leader_valid_fraction"] >= 0.9
    assert fig["leader_alpha_median_err_deg"] <= 3.0
    assert fig["leader_rx_median_rel_err"] <= 0.10


def test_drifting_odometry_is_corrected_by_the_images() -> None:
    """The forward camera driving straight, told odometry whose heading drifts at 0.05 rad/s:
    the pose filter keeps the heading within a degree and the τ of the trunks accurate; the
    same frames with the filter off (memory follows the odometry) lose both."""
    from dataclasses import replace

    from trials.analysis.evaluate import drifted

    path = arc_path(150, 1.0, 0.0)
    odometry = drifted(path, 0.05)
    with CorridorRig(kinds=("forward",)) as rig:
        cam = rig.cameras["forward"]
        ests = {f"forward:{name}": LoomEstimator(
            cam.intrinsics, cam.mount, rig.landmarks,
            config=replace(EstimatorConfig(), correct_pose=on)) for name, on in
            (("filter", True), ("odometry", False))}
        res = landmark_run(rig, path, ests, odometry=odometry)
    truth = path[-1].theta
    heading_err = {k: abs(math.degrees(e.pose_estimate.theta - truth)) for k, e in ests.items()}
    assert abs(math.degrees(odometry[-1].theta - truth)) > 14.0
    assert heading_err["forward:filter"] < 1.0
    assert heading_err["forward:odometry"] > 14.0
    assert abs(ests["forward:filter"].pose_estimate.bias - 0.05) < 0.005
    fig = {k: tau_figures(s for s in res.samples if s.camera == k) for k in ests}
    assert fig["forward:filter"]["tau_median_rel_err"] <= 0.10
    assert fig["forward:filter"]["valid_fraction"] >= 0.6
    # Without the filter the drifting yaw rate is derotated as if it were real: τ off by ~30 %.
    assert fig["forward:odometry"]["tau_median_rel_err"] > 3 * fig["forward:filter"][
        "tau_median_rel_err"]
