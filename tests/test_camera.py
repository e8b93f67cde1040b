"""Camera intrinsics, mounts, clock, rendering outputs, noise, determinism and EGL fallback."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pybullet as pb
import pytest

import robots.camera as camera_mod
from robots.camera import (
    Camera,
    CameraClock,
    CameraConfig,
    CameraConfigError,
    CameraIntrinsics,
    CameraMount,
    RigidPose,
)
from robots.camera_noise import CameraNoise, CameraNoiseError, LatencyBuffer
from robots.odometry import OdometryNoise, Pose2D
from robots.rover import Rover, add_flat_ground

WALL_X = 4.0  # the textured wall's front face, m ahead of the origin


def _checker_wall(client: int, folder: Path) -> int:
    """A 10 m wide textured wall facing -x with its front face at x = WALL_X."""
    rng = np.random.default_rng(4)
    tiles = rng.integers(40, 255, size=(128, 128, 3), dtype=np.uint8)
    texture = np.kron(tiles, np.ones((2, 2, 1), dtype=np.uint8))
    path = folder / "wall.png"
    iio.imwrite(path, texture)
    half = [0.1, 5.0, 2.0]
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    body = pb.createMultiBody(0.0, shape, vis, basePosition=[WALL_X + 0.1, 0.0, 2.0],
                              physicsClientId=client)
    tex = pb.loadTexture(str(path), physicsClientId=client)
    pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=client)
    return body


@pytest.fixture()
def client(tmp_path: Path) -> Iterator[int]:
    c = pb.connect(pb.DIRECT)
    add_flat_ground(c)
    _checker_wall(c, tmp_path)
    yield c
    pb.disconnect(physicsClientId=c)


POSE = RigidPose.from_planar(0.0, 0.0, 0.0)


# ------------------------------------------------------------------------- intrinsics


def test_from_fov_roundtrip_and_matrix() -> None:
    k = CameraIntrinsics.from_fov(320, 240, 60.0)
    assert k.fx == k.fy == pytest.approx(160.0 / math.tan(math.radians(30.0)))
    assert (k.cx, k.cy) == (159.5, 119.5)
    assert k.hfov_deg == pytest.approx(60.0)
    assert k.matrix[0, 2] == 159.5 and k.matrix[2, 2] == 1.0


def _clip_to_pixels(k: CameraIntrinsics, renderer: str, pts: np.ndarray) -> np.ndarray:
    """Pixels of camera-frame points through the renderer's projection matrix and OpenGL's
    window transform, pixel ``(i, j)`` covering ``[i, i+1) x [j, j+1)`` in window space."""
    proj = k.projection_matrix(0.05, 50.0, renderer)
    eye = pts * [1.0, -1.0, -1.0]  # OpenCV camera -> OpenGL eye
    clip = (proj @ np.c_[eye, np.ones(len(eye))].T).T
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) * k.width / 2, k.height - (ndc[:, 1] + 1) * k.height / 2]


def test_projection_matrix_depth_range() -> None:
    k = CameraIntrinsics(640, 480, fx=500.0, fy=520.0, cx=300.2, cy=250.7)
    for renderer in ("tiny", "egl"):
        proj = k.projection_matrix(0.05, 50.0, renderer)
        z = (proj @ np.array([[0, 0, -0.05, 1], [0, 0, -50.0, 1]]).T).T
        np.testing.assert_allclose(z[:, 2] / z[:, 3], [-1.0, 1.0], atol=1e-12)
        assert len(k.gl_projection(0.05, 50.0, renderer)) == 16


def test_egl_projection_samples_pixel_centres() -> None:
    """EGL is OpenGL: pixel (i, j) is sampled at its centre (i + 0.5, j + 0.5) in window
    coordinates, so `project`'s pixel of a point is its window coordinate minus one half."""
    k = CameraIntrinsics(640, 480, fx=500.0, fy=520.0, cx=300.2, cy=250.7)
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-2, 2, 40), rng.uniform(-1.5, 1.5, 40), rng.uniform(1, 20, 40)]
    np.testing.assert_allclose(_clip_to_pixels(k, "egl", pts) - 0.5, k.project(pts), atol=1e-9)


def test_tiny_renderer_draws_points_where_project_puts_them() -> None:
    """Measured, not assumed: small spheres rendered by TinyRenderer have their mask centroids
    where `project` puts their centres (within 0.15 px), across the image."""
    k = CameraIntrinsics(640, 480, fx=480.0, fy=480.0, cx=319.5, cy=239.5)
    cam = Camera(CameraConfig(intrinsics=k, segmentation=True))
    mount = cam.mount
    c = pb.connect(pb.DIRECT)
    try:
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.04, physicsClientId=c)
        centres = []
        for dy, dz in [(0.0, 0.0), (0.613, 0.287), (-0.705, -0.213), (0.322, -0.451),
                       (-0.517, 0.503)]:
            centre = mount.offset_m + np.array([3.0, dy, dz])
            body = pb.createMultiBody(0.0, -1, vis, basePosition=centre.tolist(),
                                      physicsClientId=c)
            frame = cam.render(c, POSE)
            pb.removeBody(body, physicsClientId=c)
            v, u = np.nonzero(frame.seg == body)
            assert len(u) >= 100
            centres.append((centre, u.mean(), v.mean()))
        want = k.project(mount.world_to_camera(POSE, np.array([ct for ct, _, _ in centres])))
        got = np.array([(u, v) for _, u, v in centres])
        np.testing.assert_allclose(got, want, atol=0.15)
    finally:
        pb.disconnect(physicsClientId=c)


def test_project_marks_points_behind() -> None:
    k = CameraIntrinsics.from_fov()
    out = k.project([[0.0, 0.0, 2.0], [0.0, 0.0, -1.0]])
    assert out[0].tolist() == [k.cx, k.cy]
    assert np.all(np.isnan(out[1]))
    assert k.in_front([[0, 0, 2.0], [0, 0, -1.0]]).tolist() == [True, False]
    assert k.in_image([[0, 0], [320, 10]]).tolist() == [True, False]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"width": 0}, "width"),
        ({"height": 2.5}, "height"),
        ({"fx": -1.0}, "fx"),
        ({"cy": float("nan")}, "cy"),
    ],
)
def test_bad_intrinsics_raise(kwargs: dict, field: str) -> None:
    base = {"width": 320, "height": 240, "fx": 200.0, "fy": 200.0, "cx": 160.0, "cy": 120.0}
    base.update(kwargs)
    with pytest.raises(CameraConfigError, match=field):
        CameraIntrinsics(**base)


def test_bad_config_raises() -> None:
    with pytest.raises(CameraConfigError, match="hfov_deg"):
        CameraIntrinsics.from_fov(320, 240, 180.0)
    with pytest.raises(CameraConfigError, match="far"):
        CameraConfig(near=1.0, far=0.5)
    with pytest.raises(CameraConfigError, match="renderer"):
        CameraConfig(renderer="opengl")  # type: ignore[arg-type]
    with pytest.raises(CameraConfigError, match="kind"):
        CameraMount("up")  # type: ignore[arg-type]
    with pytest.raises(CameraConfigError, match="pitch_deg"):
        CameraMount("forward", pitch_deg=95.0)
    with pytest.raises(CameraNoiseError, match="pixel_std"):
        CameraNoise(pixel_std=-1.0)
    with pytest.raises(CameraNoiseError, match="latency_frames"):
        CameraNoise(latency_frames=1.5)  # type: ignore[arg-type]


# ------------------------------------------------------------------------- mounts


@pytest.mark.parametrize("mount", [CameraMount.forward(), CameraMount.left(),
                                   CameraMount.right(10.0), CameraMount.forward(-5.0)])
def test_mount_rotation_is_proper(mount: CameraMount) -> None:
    r = mount.rotation
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    axis = r[:, 2]
    expected = {"forward": 0.0, "left": 90.0, "right": -90.0}[mount.kind]
    assert math.degrees(math.atan2(axis[1], axis[0])) == pytest.approx(expected)
    assert math.degrees(-math.asin(axis[2])) == pytest.approx(mount.pitch_deg)  # down positive
    assert r[2, 1] < 0  # image "down" points down in the world


def test_urdf_camera_links_match_mounts() -> None:
    c = pb.connect(pb.DIRECT)
    try:
        rover = Rover(c, Pose2D(0.5, 0.2, 0.7))
        pose = rover.body_pose()
        names = {pb.getJointInfo(rover.body, j, physicsClientId=c)[12].decode(): j
                 for j in range(pb.getNumJoints(rover.body, physicsClientId=c))}
        for mount in rover.spec.cameras:
            state = pb.getLinkState(rover.body, names[f"camera_{mount.kind}"],
                                    computeForwardKinematics=True, physicsClientId=c)
            p_wc, r_wc = mount.camera_pose(pose)
            np.testing.assert_allclose(state[4], p_wc, atol=1e-6)
            link_x = camera_mod.quat_to_matrix(state[5])[:, 0]  # link x = optical axis
            np.testing.assert_allclose(link_x, r_wc[:, 2], atol=1e-5)  # float32 inside
    finally:
        pb.disconnect(physicsClientId=c)


# ------------------------------------------------------------------------- clock


def test_camera_clock_default_rates() -> None:
    clock = CameraClock(30.0, 240.0)
    due = [n for n in range(241) if clock.due(n)]
    assert due == list(range(0, 241, 8))


def test_camera_clock_non_integer_ratio_does_not_drift() -> None:
    clock = CameraClock(7.0, 240.0)
    due = [n for n in range(240 * 10) if clock.due(n)]
    assert len(due) == 70
    assert due[:3] == [0, 35, 69]  # ceil(k * 240 / 7)
    gaps = np.diff(due)
    assert set(gaps.tolist()) <= {34, 35}
    assert CameraClock(500.0, 240.0).due(5)  # faster than physics: every step


# ------------------------------------------------------------------------- rendering


def test_render_outputs_and_depth(client: int) -> None:
    k = CameraIntrinsics.from_fov(160, 120, 60.0)
    cam = Camera(CameraConfig(intrinsics=k, depth=True, segmentation=True))
    frame = cam.render(client, POSE, t=1.25)
    assert frame.rgb.shape == (120, 160, 3) and frame.rgb.dtype == np.uint8
    assert frame.t == 1.25 and frame.index == 0
    assert frame.depth is not None and frame.depth.dtype == np.float32
    assert frame.seg is not None and frame.seg.shape == (120, 160)
    # the wall's face is 4 m - 0.2 m (camera offset) ahead along the optical axis
    centre = frame.depth[60, 80]
    assert centre == pytest.approx(WALL_X - CameraMount.forward().offset_m[0], abs=0.02)
    plain = Camera(CameraConfig(intrinsics=k)).render(client, POSE)
    assert plain.depth is None and plain.seg is None
    assert np.array_equal(plain.rgb, frame.rgb)


def test_noise_off_by_default_is_repeatable(client: int) -> None:
    cam = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(160, 120)))
    assert not cam.config.noise.enabled
    state = cam.rng.bit_generator.state
    a, b = cam.render(client, POSE, 0.0), cam.render(client, POSE, 0.1)
    assert np.array_equal(a.rgb, b.rgb)
    assert cam.rng.bit_generator.state == state


def test_pixel_noise_and_brightness_jitter(client: int) -> None:
    k = CameraIntrinsics.from_fov(160, 120)
    sharp = Camera(CameraConfig(intrinsics=k)).render(client, POSE).rgb.astype(float)
    noisy = Camera(CameraConfig(intrinsics=k, noise=CameraNoise(pixel_std=6.0, seed=1)))
    diff = noisy.render(client, POSE).rgb.astype(float) - sharp
    mid = (sharp > 30) & (sharp < 225)  # away from clipping
    assert np.std(diff[mid]) == pytest.approx(6.0, rel=0.1)
    assert abs(np.mean(diff[mid])) < 0.3
    jitter = Camera(CameraConfig(intrinsics=k, noise=CameraNoise(brightness_jitter=0.2, seed=2)))
    gains = []
    for _ in range(12):
        img = jitter.render(client, POSE).rgb.astype(float)
        gains.append(np.median(img[mid] / np.maximum(sharp[mid], 1)))
    assert 0.05 < np.std(gains) < 0.4


def test_latency_delays_by_n_frames(client: int) -> None:
    cam = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(80, 60),
                              noise=CameraNoise(latency_frames=2)))
    frames = [cam.render(client, RigidPose.from_planar(0.0, 0.1 * i, 0.0), t=i / 30)
              for i in range(5)]
    assert [f.index for f in frames] == [0, 0, 0, 1, 2]
    assert [f.t for f in frames] == [0.0, 0.0, 0.0, 1 / 30, 2 / 30]
    buf: LatencyBuffer[int] = LatencyBuffer(0)
    assert [buf.push(i) for i in range(3)] == [0, 1, 2]


def test_motion_blur_smears_a_moving_view(client: int) -> None:
    k = CameraIntrinsics.from_fov(160, 120, 60.0)
    blur = Camera(CameraConfig(intrinsics=k, noise=CameraNoise(blur_exposure_s=0.03,
                                                                blur_samples=6)))
    sharp = Camera(CameraConfig(intrinsics=k))

    def pose(t: float) -> RigidPose:
        return RigidPose.from_planar(0.0, 0.0, 3.0 * t)  # turning at 3 rad/s: ~12 px of smear

    first = blur.render(client, pose(0.0), 0.0)
    assert np.array_equal(first.rgb, sharp.render(client, pose(0.0), 0.0).rgb)  # no history
    b = blur.render(client, pose(1 / 30), 1 / 30).rgb.astype(float)
    s = sharp.render(client, pose(1 / 30), 1 / 30).rgb.astype(float)
    wall = slice(0, 60)  # rows that see the textured wall
    assert b[wall].std() < 0.8 * s[wall].std()  # averaging over ~12 px of motion lowers contrast
    assert abs(b[wall].mean() - s[wall].mean()) < 3.0  # but keeps the brightness
    # standing still, the same exposure gives the sharp image
    still = blur.render(client, pose(1 / 30), 2 / 30).rgb.astype(float)
    assert np.abs(still - s).max() <= 1.0


def test_same_seed_same_poses_and_images_in_fresh_clients(tmp_path: Path) -> None:
    def run(seed: int) -> tuple[np.ndarray, list[bytes]]:
        c = pb.connect(pb.DIRECT)
        try:
            pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
            add_flat_ground(c)
            _checker_wall(c, tmp_path)
            rover = Rover(c, Pose2D(0.0, 0.0, 0.0),
                          odometry_noise=OdometryNoise(v_std=0.01, seed=seed))
            noise = CameraNoise(pixel_std=4.0, brightness_jitter=0.1, blur_exposure_s=0.01,
                                blur_samples=3, latency_frames=1, seed=seed)
            cam = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(96, 72), noise=noise))
            clock = cam.clock(1.0 / rover.dt)
            poses, images = [], []
            rover.command(0.6, 0.4)
            for n in range(120):
                if clock.due(n):
                    images.append(rover.render(cam).rgb.tobytes())
                rover.step()
                t, o = rover.true_pose(), rover.odometry
                poses.append((t.x, t.y, t.theta, o.x, o.y, o.theta))
            return np.array(poses), images
        finally:
            pb.disconnect(physicsClientId=c)

    poses_a, images_a = run(11)
    poses_b, images_b = run(11)
    poses_c, images_c = run(12)
    assert len(images_a) == 15
    assert np.array_equal(poses_a, poses_b)
    assert images_a == images_b
    assert images_a != images_c
    assert not np.array_equal(poses_a[:, 3:], poses_c[:, 3:])  # odometry noise differs
    assert np.array_equal(poses_a[:, :3], poses_c[:, :3])  # the truth does not


def test_egl_fallback_warns_once(client: int, monkeypatch, caplog) -> None:
    monkeypatch.setattr(camera_mod, "egl_plugin_path", lambda: None)
    cam = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(64, 48), renderer="egl"))
    with caplog.at_level(logging.WARNING, logger="robots.camera"):
        frames = [cam.render(client, POSE) for _ in range(3)]
        second = pb.connect(pb.DIRECT)
        try:
            cam.render(second, POSE)
        finally:
            pb.disconnect(physicsClientId=second)
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "not installed" in warnings[0].getMessage()
    assert cam.backend(client) == "tiny"
    tiny = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(64, 48)))
    assert np.array_equal(frames[0].rgb, tiny.render(client, POSE).rgb)


@pytest.mark.skipif(camera_mod.egl_plugin_path() is None, reason="eglRenderer not installed")
def test_egl_requested_after_scene_built_falls_back(client: int, caplog) -> None:
    cam = Camera(CameraConfig(intrinsics=CameraIntrinsics.from_fov(64, 48), renderer="egl"))
    with caplog.at_level(logging.WARNING, logger="robots.camera"):
        frame = cam.render(client, POSE)
    assert cam.backend(client) == "tiny"
    assert any("enable_egl" in r.getMessage() for r in caplog.records)
    assert frame.rgb.std() > 5  # the scene is still visible (the plugin was not loaded late)


def _leader_band(rgb: np.ndarray) -> np.ndarray:
    """Pixels with the leader's hue (saturated orange, 8-28 degrees) and saturation > 0.75."""
    img = rgb.astype(float)
    mx, mn = img.max(axis=2), img.min(axis=2)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    hue = np.degrees(np.arctan2(math.sqrt(3) * (g - b), 2 * r - g - b)) % 360
    return (sat > 0.75) & (mx > 60) & (hue > 8) & (hue < 28)


def test_leader_colour_is_segmentable_and_absent_from_worlds() -> None:
    from robots.urdf import RoverSpec

    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        from worlds.loader import load_world
        from worlds.scene import build_scene

        world = load_world("bamberger-corridor")
        build_scene(world, c)
        x, y, heading = world.start.pose()
        scene = world.name
        start = Pose2D(x, y, heading)
        follower = Rover(c, start)
        cam = Camera(CameraConfig(segmentation=True))
        empty = follower.render(cam)
        assert _leader_band(empty.rgb).mean() < 1e-3, scene
        ahead = Pose2D(x + 1.5 * math.cos(heading), y + 1.5 * math.sin(heading), heading)
        leader = Rover(c, ahead, spec=RoverSpec.leader())
        frame = follower.render(cam)
        mask = frame.seg == leader.body
        assert mask.sum() > 500
        band = _leader_band(frame.rgb)
        assert band[mask].mean() > 0.8  # the leader's pixels (wheels included) are in the band...
        assert band[~mask].mean() < 1e-3  # ...and almost nothing else is
    finally:
        pb.disconnect(physicsClientId=c)


def test_in_image_is_the_half_open_pixel_area() -> None:
    """Pixel ``j`` covers ``[j - 1/2, j + 1/2)``: a 320x240 image spans ``[-0.5, 319.5)`` by
    ``[-0.5, 239.5)``, the left/top edges in, the right/bottom edges out (hand-placed points)."""
    k = CameraIntrinsics.from_fov(320, 240)
    pts = [[-0.5, -0.5], [319.499, 239.499], [319.5, 100.0], [100.0, 239.5],
           [-0.501, 100.0], [100.0, -0.501], [np.nan, 10.0]]
    assert k.in_image(pts).tolist() == [True, True, False, False, False, False, False]
    # the same as "rounds to a pixel index in range" (floor(u + 1/2) in 0..W-1)
    rng = np.random.default_rng(5)
    q = rng.uniform(-2.0, 322.0, size=(2000, 2)) * [1.0, 240.0 / 320.0]
    q[:50] = np.round(q[:50]) - 0.5  # exactly on pixel edges
    idx = np.floor(q + 0.5)
    want = (idx[:, 0] >= 0) & (idx[:, 0] <= 319) & (idx[:, 1] >= 0) & (idx[:, 1] <= 239)
    assert np.array_equal(k.in_image(q), want)


def test_vertical_fov_uses_fy_and_the_image_height() -> None:
    """With fx != fy, the vertical field of view is the angle between the rays through the top
    and bottom image edges: points at that half-angle above and below the axis project onto
    v = -0.5 and v = height - 0.5."""
    k = CameraIntrinsics(640, 480, fx=500.0, fy=250.0, cx=319.5, cy=239.5)
    half = math.radians(k.vfov_deg) / 2.0
    v = k.project([[0.0, -math.tan(half), 1.0], [0.0, math.tan(half), 1.0]])[:, 1]
    np.testing.assert_allclose(v, [-0.5, 479.5], atol=1e-9)
    assert k.vfov_deg == pytest.approx(87.66172, abs=1e-4)  # 2 atan(240 / 250), hand value
    h = math.radians(k.hfov_deg) / 2.0
    assert k.project([0.0 + math.tan(h), 0.0, 1.0])[0] == pytest.approx(639.5, abs=1e-9)


def test_pose_interpolation_takes_the_short_way_round() -> None:
    """Between headings 170 and -170 degrees the short way crosses 180 (20 degrees), not 0
    (340): the midpoint faces -x; a quaternion and its negative (the same rotation) interpolate
    to that rotation at every fraction."""
    a = RigidPose.from_planar(0.0, 0.0, math.radians(170.0))
    b = RigidPose.from_planar(2.0, 0.0, math.radians(-170.0))
    mid = a.interpolate(b, 0.5)
    np.testing.assert_allclose(mid.position, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(mid.rotation[:, 0], [-1.0, 0.0, 0.0], atol=1e-12)
    quarter = a.interpolate(b, 0.25)
    heading = math.degrees(math.atan2(quarter.rotation[1, 0], quarter.rotation[0, 0]))
    assert heading == pytest.approx(175.0, abs=1e-9)
    c = RigidPose.from_planar(0.0, 0.0, math.radians(60.0))
    neg = RigidPose(c.position, -c.quaternion)
    for s in (0.25, 0.5, 0.75):
        np.testing.assert_allclose(c.interpolate(neg, s).rotation, c.rotation, atol=1e-12)


@pytest.mark.parametrize(("rate", "physics"), [(70.0, 240.0), (7.0, 240.0), (30.0, 100.0),
                                                (24.0, 1000.0), (500.0, 240.0)])
def test_camera_clock_renders_each_frame_on_the_first_step_at_or_after_its_time(
        rate: float, physics: float) -> None:
    """Frame ``k`` (time ``k / rate``) is rendered on the first physics step ``n`` with
    ``n / physics >= k / rate`` (never early, never a step late), checked in exact fractions;
    ``due`` is true on exactly those steps and ``frames_up_to`` counts them."""
    from fractions import Fraction

    clock = CameraClock(rate, physics)
    rate_f, phys_f = Fraction(rate), Fraction(physics)
    steps = []
    for k in range(120):
        n = clock.step_of_frame(k)
        assert Fraction(n) / phys_f >= Fraction(k) / rate_f, (k, n)
        assert n == 0 or Fraction(n - 1) / phys_f < Fraction(k) / rate_f, (k, n)
        steps.append(n)
    last = steps[-1]
    assert [n for n in range(last + 1) if clock.due(n)] == sorted(set(steps))
    for n in range(last):  # (frames after k = 119 may share the last step)
        assert clock.frames_up_to(n) == sum(s <= n for s in steps), n


class _PoseCoded(Camera):
    """A camera whose renders are flat images of brightness 100 x the body's x position (no
    renderer): a blurred frame's brightness is the mean position of its sub-frames."""

    def _render_raw(self, client_id, body_pose, want_depth, want_seg):  # type: ignore[override]
        k = self.config.intrinsics
        level = np.uint8(round(100.0 * float(body_pose.position[0])))
        return np.full((k.height, k.width, 3), level, np.uint8), None, None


def test_motion_blur_averages_sub_frames_spread_over_the_whole_exposure() -> None:
    """Previous capture at t = 0, x = 0; this one at t = 1 s, x = 1 m; exposure 0.5 s in 3
    samples: sub-frames at t = 1, 0.75 and 0.5 s (x = 1, 0.75, 0.5), so the frame is the mean
    brightness 75 (hand values); an exposure longer than the gap stops at the previous pose."""
    k = CameraIntrinsics.from_fov(8, 6)
    cam = _PoseCoded(CameraConfig(intrinsics=k, noise=CameraNoise(blur_exposure_s=0.5,
                                                                  blur_samples=3)))
    first = cam.render(0, RigidPose.from_planar(0.0, 0.0, 0.0), t=0.0)
    assert np.all(first.rgb == 0)  # no blur on the first capture
    frame = cam.render(0, RigidPose.from_planar(1.0, 0.0, 0.0), t=1.0)
    assert np.all(frame.rgb == 75)
    long = _PoseCoded(CameraConfig(intrinsics=k, noise=CameraNoise(blur_exposure_s=1.0,
                                                                   blur_samples=5)))
    long.render(0, RigidPose.from_planar(0.0, 0.0, 0.0), t=0.0)
    # gap 0.5 s: sub-frames at 0.5, 0.25 s then clamped at 0 (x = 1, 0.5, 0, 0, 0) -> 30
    assert np.all(long.render(0, RigidPose.from_planar(1.0, 0.0, 0.0), t=0.5).rgb == 30)


def test_in_front_excludes_the_camera_plane() -> None:
    """``Z = 0`` (on the camera plane, including ``-0.0``) is not in front; the tiniest positive
    ``Z`` is. ``in_front`` marks exactly the points ``project`` gives a pixel."""
    k = CameraIntrinsics.from_fov()
    pts = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, -0.0], [0.0, 0.0, 5e-324], [0.2, -0.1, -1e-9],
                    [0.0, 0.0, 3.0]])
    assert k.in_front(pts).tolist() == [False, False, True, False, True]
    rng = np.random.default_rng(4)
    many = rng.normal(size=(500, 3))
    many[::7, 2] = 0.0
    with np.errstate(over="ignore"):
        pix = k.project(many)
    assert np.array_equal(k.in_front(many), ~np.isnan(pix[:, 0]))


def test_camera_noise_enabled_by_each_source_alone() -> None:
    """Every source on its own switches the noise on; blur needs an exposure and >= 2 samples."""
    assert not CameraNoise().enabled
    for kwargs in ({"pixel_std": 0.5}, {"brightness_jitter": 0.01}, {"latency_frames": 1},
                   {"blur_exposure_s": 0.01, "blur_samples": 2}):
        assert CameraNoise(**kwargs).enabled, kwargs
    assert not CameraNoise(blur_exposure_s=0.01, blur_samples=1).enabled
    assert not CameraNoise(blur_exposure_s=0.0, blur_samples=8, seed=3).enabled


def test_rigid_pose_maps_body_points_to_the_world_and_back() -> None:
    """A rover at (1, 2) facing +y: 1 m ahead is world (1, 3), 1 m to its left world (0, 2)
    (hand values); the inverse undoes the forward map for a tilted pose too."""
    pose = RigidPose.from_planar(1.0, 2.0, math.pi / 2)
    body = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5]])
    world = np.array([[1.0, 3.0, 0.0], [0.0, 2.0, 0.0], [1.0, 2.0, 0.5]])
    np.testing.assert_allclose(pose.transform_points(body), world, atol=1e-12)
    np.testing.assert_allclose(pose.inverse_transform_points(world), body, atol=1e-12)
    tilted = RigidPose([0.3, -0.2, 0.1], [0.1, -0.2, 0.3, 0.9])
    pts = np.random.default_rng(2).normal(size=(20, 3))
    np.testing.assert_allclose(tilted.inverse_transform_points(tilted.transform_points(pts)),
                               pts, atol=1e-12)


def test_camera_noise_upper_limits_are_inclusive_and_enforced() -> None:
    """The published limits (``MAX_BLUR_SAMPLES``, ``MAX_LATENCY_FRAMES``, a one-second
    exposure) are allowed and one step beyond each is refused naming the field."""
    from robots.camera_noise import MAX_BLUR_SAMPLES, MAX_LATENCY_FRAMES

    CameraNoise(blur_exposure_s=1.0, blur_samples=MAX_BLUR_SAMPLES,
                latency_frames=MAX_LATENCY_FRAMES)
    for kwargs in ({"blur_exposure_s": 1.001}, {"blur_samples": MAX_BLUR_SAMPLES + 1},
                   {"latency_frames": MAX_LATENCY_FRAMES + 1}, {"blur_samples": 0}):
        with pytest.raises(CameraNoiseError, match=next(iter(kwargs))):
            CameraNoise(**kwargs)
