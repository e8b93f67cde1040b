"""The loom estimator on the rover's own cameras (PyBullet TinyRenderer) in the straight test
corridor (``worlds/data/test-corridor.toml``), against exact geometry
(``trials.analysis.evaluate``).

The acceptance figures themselves are printed by ``bench/loom_accuracy.py``; these tests assert
the issue's (looser) bounds: τ median relative error <= 0.10, valid fraction >= 0.9, leader
``α`` median error <= 3 degrees and ``r_x`` median relative error <= 0.10.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trials.analysis.evaluate import (
    CorridorRig,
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
