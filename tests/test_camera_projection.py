"""Rendered images agree with the intrinsics: marker spheres land where `project` says."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from robots.camera import (
    Camera,
    CameraConfig,
    CameraIntrinsics,
    CameraMount,
    RigidPose,
    egl_plugin_path,
    enable_egl,
)
from robots.odometry import Pose2D
from robots.rover import Rover

# Marker positions in the camera's OpenCV frame (X right, Y down, Z along the axis), off-centre
# in all four quadrants' directions so a sign error in either axis shows.
MARKERS_CAM = [(0.45, 0.20, 3.0), (-0.60, -0.25, 2.5), (0.90, -0.40, 4.0)]
RADIUS = 0.03

INTRINSICS = {
    "centred": CameraIntrinsics.from_fov(320, 240, 60.0),
    "off-centre": CameraIntrinsics(320, 240, fx=250.0, fy=262.0, cx=141.3, cy=131.6),
}
MOUNTS = {
    "forward": CameraMount.forward(),
    "left": CameraMount.left(),
    "right": CameraMount.right(),
    "forward-pitched": CameraMount.forward(pitch_deg=12.0),
}


@pytest.fixture(scope="module")
def scene() -> Iterator[tuple[int, Rover]]:
    """A rover (whose own body must not hide the markers) floating without gravity or ground,
    so markers below the camera's horizon stay visible."""
    client = pb.connect(pb.DIRECT)
    rover = Rover(client, Pose2D(1.0, -2.0, 0.4))
    yield client, rover
    pb.disconnect(physicsClientId=client)


def _centroid_error(client: int, camera: Camera, body_pose: RigidPose) -> list[float]:
    errors = []
    p_wc, r_wc = camera.mount.camera_pose(body_pose)
    visual = pb.createVisualShape(pb.GEOM_SPHERE, radius=RADIUS, rgbaColor=[1, 0, 1, 1],
                                  physicsClientId=client)
    for pc in MARKERS_CAM:
        world = p_wc + r_wc @ np.asarray(pc)
        sphere = pb.createMultiBody(0.0, -1, visual, basePosition=world.tolist(),
                                    physicsClientId=client)
        try:
            frame = camera.render(client, body_pose)
            rows, cols = np.nonzero(frame.seg == sphere)
            assert len(rows) >= 5, f"marker {pc} not visible"
            predicted = camera.project_world(body_pose, world[None])[0]
            errors.append(math.hypot(cols.mean() - predicted[0], rows.mean() - predicted[1]))
        finally:
            pb.removeBody(sphere, physicsClientId=client)
    return errors


@pytest.mark.parametrize("mount_name", list(MOUNTS))
@pytest.mark.parametrize("intr_name", list(INTRINSICS))
def test_marker_lands_within_one_pixel(scene, mount_name: str, intr_name: str) -> None:
    client, rover = scene
    config = CameraConfig(intrinsics=INTRINSICS[intr_name], mount=MOUNTS[mount_name],
                          segmentation=True)
    errors = _centroid_error(client, Camera(config), rover.body_pose())
    assert max(errors) < 1.0, errors


def test_side_cameras_see_their_own_side(scene) -> None:
    """A marker 3 m to the rover's left and 0.5 m ahead: in the left camera, right of centre
    (u > cx, since the image right is the direction of travel); invisible to the right camera."""
    client, rover = scene
    pose = rover.body_pose()
    target = pose.transform_points([[0.5 + 0.05, 3.0, 0.15]])[0]
    visual = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.05, physicsClientId=client)
    sphere = pb.createMultiBody(0.0, -1, visual, basePosition=target.tolist(),
                                physicsClientId=client)
    try:
        left = Camera(CameraConfig(mount=CameraMount.left(), segmentation=True))
        right = Camera(CameraConfig(mount=CameraMount.right(), segmentation=True))
        rows, cols = np.nonzero(left.render(client, pose).seg == sphere)
        k = left.intrinsics
        # s = f a / c with a = 0.5, c = 3 - 0.12 (relative to the camera centre)
        assert cols.mean() - k.cx == pytest.approx(k.fx * 0.5 / 2.88, abs=1.0)
        assert not np.any(right.render(client, pose).seg == sphere)
    finally:
        pb.removeBody(sphere, physicsClientId=client)


def test_forward_sign_convention_matches_vision() -> None:
    """u = cx - fx c / a for a point (a ahead, c left) of a forward camera; s = cx - u > 0 left."""
    k = CameraIntrinsics.from_fov(320, 240, 60.0)
    mount = CameraMount.forward()
    pose = RigidPose.from_planar(0.0, 0.0, 0.0)
    a, c, z = 4.0, 0.8, 0.3
    cam_centre = np.asarray(mount.offset_m)
    px = k.project(mount.world_to_camera(pose, [cam_centre + [a, c, z]]))[0]
    assert px[0] == pytest.approx(k.cx - k.fx * c / a)
    assert px[1] == pytest.approx(k.cy - k.fy * z / a)
    assert k.cx - px[0] > 0  # a feature on the left is left of the principal point


@pytest.mark.skipif(egl_plugin_path() is None, reason="eglRenderer plugin not installed")
def test_egl_projection_within_one_pixel() -> None:
    client = pb.connect(pb.DIRECT)
    try:
        if not enable_egl(client):
            pytest.skip("EGL plugin did not load on this machine")
        pose = RigidPose.from_planar(0.0, 0.0, 0.2)
        for mount in (CameraMount.forward(), CameraMount.left()):
            camera = Camera(CameraConfig(intrinsics=INTRINSICS["off-centre"], mount=mount,
                                         renderer="egl", segmentation=True))
            errors = _centroid_error(client, camera, pose)
            assert camera.backend(client) == "egl"
            assert max(errors) < 1.0, errors
    finally:
        pb.disconnect(physicsClientId=client)
