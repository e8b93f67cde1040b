"""Cameras turned off their mount's axis and rolled about it (robots.camera_model, vision.view).

The rotation is checked against scipy's Euler angles of the camera link (URDF roll, pitch,
yaw) and ROS's fixed optical rotation, the geometry of a turned camera against points placed
by hand, and the estimator against the straight test corridor's exact time-to-transit: a turned
camera measures the trunks when the estimator knows its mount, and the same frames told the
mount is square (what loomlab assumed before it modelled the turn) do not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from robots.camera_model import (
    MAX_MOUNT_DEVIATION_DEG,
    CameraConfigError,
    CameraIntrinsics,
    CameraMount,
    body_from_camera,
)
from trials.recording.footage import FootageError, read_camera_yaml
from trials.recording.messages import camera_info_dict, camera_info_from_dict
from trials.recording.replay import camera_objects
from vision.errors import VisionConfigError
from vision.view import CameraView

#: ROS's camera_link (x ahead, y left, z up) -> optical frame (x right, y down, z ahead)
LINK_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
ANGLE = st.floats(-44.9, 44.9)


@settings(max_examples=60, deadline=None)
@given(kind_yaw=st.sampled_from([0.0, 90.0, -90.0]), yaw=ANGLE, pitch=st.floats(-80.0, 80.0),
       roll=ANGLE)
def test_rotation_is_the_camera_links_euler_angles(kind_yaw: float, yaw: float, pitch: float,
                                                   roll: float) -> None:
    ref = Rotation.from_euler("xyz", [roll, pitch, kind_yaw + yaw], degrees=True).as_matrix()
    np.testing.assert_allclose(body_from_camera(kind_yaw + yaw, pitch, roll),
                               ref @ LINK_FROM_OPTICAL, atol=1e-12)


def test_a_mount_turns_and_rolls_its_camera() -> None:
    m = CameraMount("left", (0.05, 0.12, 0.15), 3.0, yaw_offset_deg=-12.0, roll_deg=7.0)
    assert m.yaw_deg == 78.0
    assert m.rpy() == pytest.approx(tuple(math.radians(v) for v in (7.0, 3.0, 78.0)))
    r = m.rotation
    axis, right = r[:, 2], r[:, 0]
    assert math.degrees(math.atan2(axis[1], axis[0])) == pytest.approx(78.0)
    assert math.degrees(-math.asin(axis[2])) == pytest.approx(3.0)
    # a positive roll lifts the camera's left side: the image's right axis dips by the roll
    level_right = np.cross(axis, (0.0, 0.0, 1.0))
    level_right /= np.linalg.norm(level_right)
    assert math.degrees(math.acos(np.dot(level_right, right))) == pytest.approx(7.0)
    assert right[2] < 0.0
    # the square mount is unchanged bit for bit by the new fields' defaults
    assert np.array_equal(CameraMount("forward", pitch_deg=4.0).rotation,
                          body_from_camera(0.0, 4.0))
    for bad in ({"yaw_offset_deg": 45.0}, {"roll_deg": -50.0}, {"roll_deg": math.nan}):
        with pytest.raises(CameraConfigError, match=next(iter(bad))):
            CameraMount("forward", **bad)


def test_a_turned_views_rays_and_pixels() -> None:
    intr = CameraIntrinsics.from_fov(320, 240, 90.0)
    m = CameraMount("forward", (0.2, 0.05, 0.3), 5.0, yaw_offset_deg=10.0, roll_deg=-6.0)
    view = CameraView.from_camera(intr, m)
    assert view.yaw_offset_rad == pytest.approx(math.radians(10.0))
    np.testing.assert_allclose(view.rotation, m.rotation, atol=1e-15)
    # a point on the optical axis lands on the principal point whatever the roll
    axis_point = np.asarray(m.offset_m) + 4.0 * m.rotation[:, 2]
    np.testing.assert_allclose(view.project_body(axis_point), (intr.cx, intr.cy), atol=1e-9)
    # rays of pixels point back at the body points that project there
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(2, 8, 50), rng.uniform(-2, 3, 50), rng.uniform(0, 1, 50)])
    px = view.project_body(pts)
    rays = view.rays(px)
    rel = pts - np.asarray(m.offset_m)
    cos = np.sum(rays * rel, axis=1) / np.linalg.norm(rays, axis=1) / np.linalg.norm(rel, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    # the bearing limits follow the turn: 45 deg either side of the axis, 10 deg to the left
    lo, hi = view.bearing_limits()
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((-35.0, 55.0), abs=1.5)
    with pytest.raises(VisionConfigError, match="roll_rad"):
        CameraView(160.0, 160.0, 160.0, 120.0, 320, 240, "forward", roll_rad=1.0)


def test_the_turn_and_roll_travel_through_files(tmp_path) -> None:
    path = tmp_path / "cam.yaml"
    base = ("image_width: 320\nimage_height: 240\n"
            "camera_matrix: {rows: 3, cols: 3, data: [160, 0, 160, 0, 160, 120, 0, 0, 1]}\n"
            "mount: right\n")
    path.write_text(base + "yaw_offset_deg: 5.5\nroll_deg: -3\n")
    info = read_camera_yaml(path).info
    assert (info.yaw_deg, info.roll_deg) == (-84.5, -3.0)
    # a recording's camera keeps them, and replay builds the same mount from it
    again = camera_info_from_dict(camera_info_dict(info))
    assert again == info
    _, mount = camera_objects(again)
    assert (mount.kind, mount.yaw_offset_deg, mount.roll_deg) == ("right", 5.5, -3.0)
    square = tmp_path / "square.yaml"
    square.write_text(base)
    assert "roll_deg" not in camera_info_dict(read_camera_yaml(square).info)
    for key, value in (("yaw_offset_deg", "60"), ("roll_deg", "sideways")):
        path.write_text(base + f"{key}: {value}\n")
        with pytest.raises(FootageError, match=f"cam.yaml: {key} must be a number in "
                                               f"\\(-{MAX_MOUNT_DEVIATION_DEG:g}, "):
            read_camera_yaml(path)


def test_a_turned_camera_measures_the_trunks_when_its_mount_is_known() -> None:
    from trials.analysis.evaluate import CorridorRig, arc_path, landmark_run, tau_figures
    from vision.estimator import LoomEstimator

    turned = CameraMount("forward", (0.20, 0.0, 0.15), 0.0, yaw_offset_deg=-10.0)
    square = CameraMount("forward", turned.offset_m)
    with CorridorRig(kinds=("forward",), mounts={"forward": turned}) as rig:
        intr = rig.cameras["forward"].intrinsics
        ests = {"forward": LoomEstimator(intr, turned, rig.landmarks),
                "forward:square": LoomEstimator(intr, square, rig.landmarks)}
        res = landmark_run(rig, arc_path(240, 1.0, 0.0), ests)
    known = tau_figures(s for s in res.samples if s.camera == "forward")
    told_square = tau_figures(s for s in res.samples if s.camera == "forward:square")
    assert known["n_in_view"] > 50
    assert known["tau_median_rel_err"] < 0.05 and known["valid_fraction"] > 0.9, known
    # the same frames with the turn left out: the trunks are not where memory puts them
    assert told_square["valid_fraction"] < 0.2, told_square


@pytest.mark.parametrize(("yaw_deg", "roll_deg", "u"), [(10.0, 0.0, 0.0), (-10.0, 0.0, 0.0),
                                                        (0.0, 6.0, 0.0), (12.0, -5.0, 0.3),
                                                        (-12.0, 5.0, 0.3)])
def test_per_track_tau_of_a_turned_camera_is_exact(yaw_deg: float, roll_deg: float,
                                                   u: float) -> None:
    """World points projected through a turned, rolled camera along an exact arc: the
    per-track τ is the points' exact time-to-transit, as for a square camera (the tolerance of
    tests/test_vision_synthetic.py's square case: a window-mean yaw rate is exact only when
    driving straight)."""
    from trials.analysis.evaluate import arc_path
    from vision.geometry import truth_landmark_percept
    from vision.loom import LoomConfig, TrackStatus, track_loom

    view = CameraView(277.0, 277.0, 159.5, 119.5, 320, 240, "forward", (0.2, 0.05, 0.3),
                      math.radians(4.0), math.radians(yaw_deg), math.radians(roll_deg))
    path = arc_path(9, 1.0, u)
    pts = [(3.0, 0.8, 1.0), (4.0, -0.6, 0.1), (2.5, 0.4, 0.6), (6.0, 1.2, 1.5)]
    hist = np.empty((len(pts), len(path), 2), np.float32)
    for j, o in enumerate(path):
        ct, st = math.cos(o.theta), math.sin(o.theta)
        body = np.array([[ct * (x - o.x) + st * (y - o.y), -st * (x - o.x) + ct * (y - o.y), h]
                         for x, y, h in pts])
        hist[:, j] = view.project_body(body)
    inside = ((hist[..., 0] >= 0) & (hist[..., 0] <= 319) & (hist[..., 1] >= 0)
              & (hist[..., 1] <= 239))
    assert inside.all()  # every point is in the image all along
    tl = track_loom(view, np.arange(len(pts)), hist, np.array([o.t for o in path]),
                    np.ones(len(path)), np.full(len(path), u), LoomConfig())
    o = path[-1]
    tol = 0.003 if u == 0.0 else 0.02
    for k, (x, y, _) in enumerate(pts):
        truth = truth_landmark_percept("p", (o.x, o.y), (math.cos(o.theta), math.sin(o.theta)),
                                       1.0, (x, y))
        assert tl.status[k] == TrackStatus.VALID
        assert abs(tl.tau[k] - truth.time_to_transit) / truth.time_to_transit < tol
        # the track's bearing is the point's, from the camera centre
        d_x, d_y, _ = view.offset_m
        ct, st = math.cos(o.theta), math.sin(o.theta)
        a = ct * (x - o.x) + st * (y - o.y) - d_x
        c = -st * (x - o.x) + ct * (y - o.y) - d_y
        assert tl.bearing[k] == pytest.approx(math.atan2(c, a), abs=1e-5)


def test_the_leader_is_placed_through_the_mounts_rotation() -> None:
    """The leader rover ahead, seen by a camera turned 20 deg and pitched 8 deg down: its
    distance ahead and heading as accurate as a square camera's (the range reads the depth
    along the optical axis; taken as the distance ahead it would be short by 1 - cos 20 deg,
    6 %)."""
    from robots.urdf import RoverSpec
    from trials.analysis.evaluate import CorridorRig, arc_path, leader_figures, leader_run
    from vision.estimator import LoomEstimator
    from vision.leader import LeaderAppearance

    figures = {}
    for name, mount in (("square", CameraMount.forward()),
                        ("turned", CameraMount("forward", (0.2, 0.0, 0.15), 8.0, 20.0, 3.0))):
        with CorridorRig(kinds=("forward",), hfov_deg=90.0, mounts={"forward": mount}) as rig:
            rig.add_leader()
            est = LoomEstimator(rig.cameras["forward"].intrinsics, mount, rig.landmarks,
                                leader=LeaderAppearance.from_rover_spec(RoverSpec.leader()))
            follower = arc_path(90, 1.0, 0.0)
            lead = [(3.0 + 1.0 * math.cos(-0.14) * o.t, 0.35 + math.sin(-0.14) * o.t, -0.14, 1.0)
                    for o in follower]
            figures[name] = leader_figures(leader_run(rig, est, follower, lead))
    for fig in figures.values():
        assert fig["leader_valid_fraction"] > 0.9, figures
        assert fig["leader_rx_median_rel_err"] < 0.04, figures
        assert fig["leader_alpha_median_err_deg"] < 2.0, figures


def _scipy_pixel(point: np.ndarray, yaw: float, pitch: float, roll: float,
                 intr: CameraIntrinsics, offset: tuple[float, float, float]) -> np.ndarray:
    """The pixel of a body-frame point in a forward camera, through scipy's Euler angles."""
    link = Rotation.from_euler("xyz", [roll, pitch, yaw], degrees=True).as_matrix()
    cam = (link @ LINK_FROM_OPTICAL).T @ (point - np.asarray(offset))
    return np.array([intr.cx + intr.fx * cam[0] / cam[2], intr.cy + intr.fy * cam[1] / cam[2]])


@settings(max_examples=80, deadline=None)
@given(yaw=st.floats(-30.0, 30.0), pitch=st.floats(-15.0, 15.0), roll=st.floats(-30.0, 30.0),
       bearing=st.floats(-20.0, 20.0), elevation=st.floats(-10.0, 10.0),
       dist=st.floats(0.5, 20.0))
def test_square_columns_are_where_the_square_camera_sees_a_point(
        yaw: float, pitch: float, roll: float, bearing: float, elevation: float,
        dist: float) -> None:
    """A body-frame point seen by a turned, rolled camera: square_columns gives the column
    the same camera mounted square (same pitch, no turn or roll) sees it at, both pixels
    from scipy's rotations; a square camera's columns are its own."""
    intr = CameraIntrinsics.from_fov(320, 240, 90.0)
    offset = (0.2, 0.0, 0.15)
    b, e = math.radians(bearing), math.radians(elevation)
    point = np.asarray(offset) + dist * np.array([math.cos(e) * math.cos(b),
                                                  math.cos(e) * math.sin(b), math.sin(e)])
    turned = CameraView.from_camera(intr, CameraMount("forward", offset, pitch, yaw, roll))
    seen = _scipy_pixel(point, yaw, pitch, roll, intr, offset)
    expected = _scipy_pixel(point, 0.0, pitch, 0.0, intr, offset)[0]
    assert turned.square_columns(seen) == pytest.approx(expected, abs=1e-6)
    square = CameraView.from_camera(intr, CameraMount("forward", offset, pitch))
    pixels = np.array([[12.25, 7.5], [300.125, 200.0]], np.float32)
    assert np.array_equal(square.square_columns(pixels), pixels[:, 0].astype(np.float64))


def test_tau_balancing_with_a_turned_camera_keeps_to_the_centre() -> None:
    """Tau balancing in the wall corridor with the camera known to be turned 12° left: bands
    cut in the square camera's columns look where a square camera's do, and the rover drives
    to the goal clear of the walls; cut in the turned image's own columns (the ablation) they
    look 12° left of the heading, and the balance holds the rover half a metre right of the
    centre line (docs/math.md, "Tau balancing"), into the wall."""
    from trials.sim.perception import VisionPerceiver
    from trials.sim.trial import Trial, TrialConfig
    from vision.estimator import EstimatorConfig
    from vision.regions import RegionConfig

    mount = CameraMount("forward", (0.2, 0.0, 0.15), 0.0, 12.0)
    outcome = {}
    for square_bands in (True, False):
        cfg = EstimatorConfig(region_tau=RegionConfig(square_bands=square_bands))

        def perceiver(ctx, cfg=cfg):
            return VisionPerceiver.build(*ctx.calibration, dict(ctx.landmarks),
                                         ctx.leader_spec, cfg)

        r = Trial(TrialConfig(world="wall-corridor", seed=0, camera_mount=mount,
                              perception=perceiver)).run()
        outcome[square_bands] = (r.outcome, r.metrics["min_clearance_m"])
    assert outcome[True][0] == "goal" and outcome[True][1] > 0.1, outcome
    assert outcome[False][0] == "collision", outcome


def test_region_truth_of_a_turned_camera_is_the_square_cameras() -> None:
    """The truth arm's bands (trials.sim.region_truth) are cut like the vision's: a camera
    turned 12° and rolled 5° reports the square camera's exact band τ; cut in its own
    columns, the bands look left of the heading, nearer the left wall: every band from the
    extreme left to the centre more than a tenth shorter."""
    from trials.sim.region_truth import RegionTruth
    from vision.regions import RegionConfig
    from worlds.geometry import WorldGeometry
    from worlds.loader import load_world

    geometry = WorldGeometry(load_world("wall-corridor"))
    intr = CameraIntrinsics.from_fov(320, 240, 90.0)
    square = CameraMount("forward", (0.2, 0.0, 0.15))
    turned = CameraMount("forward", (0.2, 0.0, 0.15), 0.0, 12.0, 5.0)
    start = geometry.world.start
    ahead = np.array([math.cos(start.heading), math.sin(start.heading)])
    pose = (np.asarray(start.mean) + 2.0 * ahead, ahead, 1.0)
    reference = RegionTruth(geometry, intr, square).regions(*pose)
    assert all(r.valid for r in reference.values())
    assert RegionTruth(geometry, intr, turned).regions(*pose) == reference
    own = RegionTruth(geometry, intr, turned, RegionConfig(square_bands=False)).regions(*pose)
    for name in ("extreme_left", "left", "centre"):  # 12° left: all shorter (1.22 -> 0.87 s)
        assert own[name].valid
        assert own[name].time_to_transit < 0.9 * reference[name].time_to_transit, name
