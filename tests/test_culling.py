"""View-frustum culling: what it hides, and that images do not change."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from robots.camera import Camera, CameraConfig
from robots.camera_model import CameraIntrinsics, CameraMount, RigidPose
from robots.culling import BoundingSphere, FrustumCuller
from trials.sim.simulation import Simulation
from worlds.loader import load_world


@pytest.fixture
def client():
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(physicsClientId=cid)


def _ball(cid: int, xyz: tuple[float, float, float], r: float) -> int:
    vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=r, physicsClientId=cid)
    return pb.createMultiBody(0, -1, vis, basePosition=list(xyz), physicsClientId=cid)


def test_visible_follows_the_image_border(client):
    """A camera at the origin looking along +x (OpenCV axes: X = -y, Y = -z, Z = +x), 90-degree
    horizontal field of view: the left border is the plane y = x. Spheres of radius 0.5 m just
    inside and just outside each limit; the signed distances are worked out by hand."""
    k = CameraIntrinsics.from_fov(320, 240, 90.0)
    r_wc = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    half = math.atan((k.width / 2) / k.fx)  # the border half-angle, to the outer pixel edge
    d = 10.0
    # Centres at bearing `half` (the border) pushed out across it by 0.45 m and 0.55 m.
    ux, uy = math.cos(half), math.sin(half)
    nx, ny = -math.sin(half), math.cos(half)  # outward normal of the left border plane
    spheres = [
        (d * ux + 0.45 * nx, d * uy + 0.45 * ny, 0.0),  # overlaps the border: visible
        (d * ux + 0.55 * nx, d * uy + 0.55 * ny, 0.0),  # wholly outside: hidden
        (-0.4, 0.0, 0.0),  # behind the camera but reaching the near plane: visible
        (-0.6, 0.0, 0.0),  # wholly behind: hidden
        (100.4, 0.0, 0.0),  # reaches back inside the far plane (100 m): visible
        (100.6, 0.0, 0.0),  # wholly beyond: hidden
    ]
    bodies = [_ball(client, c, 0.5) for c in spheres]
    culler = FrustumCuller(client, [BoundingSphere(b, -1, c, 0.5)
                                    for b, c in zip(bodies, spheres, strict=True)], margin_m=0.0)
    vis = culler.visible(np.zeros(3), r_wc, k, near=0.05, far=100.0)
    assert vis.tolist() == [True, False, True, False, True, False]


def test_boxes_hide_tall_shapes_whose_sphere_reaches_into_view(client):
    """The camera of the test above; a pole's box 0.2 x 0.2 x 10 m (its sphere is 5 m
    round) at 10 m ahead, pushed across the left border until its nearest corner is 0.05 m
    inside or outside it (worked out by hand): the sphere alone keeps both, the box hides
    the one outside; a sphere without a box stays decided by the sphere."""
    k = CameraIntrinsics.from_fov(320, 240, 90.0)
    r_wc = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    half = math.atan((k.width / 2) / k.fx)
    sn, cs = math.sin(half), math.cos(half)
    # Distance of a point (x, y) outside the left border plane y = x tan(half): y cs - x sn;
    # the corner nearest the view is (10.1, y0 - 0.1).
    ys = [(d + 10.1 * sn) / cs + 0.1 for d in (-0.05, 0.05)]
    h = (0.1, 0.1, 5.0)
    boxes = [BoundingSphere(_ball(client, (10.0, y, 0.0), 0.1), -1, (10.0, y, 0.0),
                            float(np.linalg.norm(h)), h) for y in ys]
    sphere_only = [BoundingSphere(b.body, -1, b.center, b.radius) for b in boxes]
    culler = FrustumCuller(client, boxes + sphere_only, margin_m=0.0)
    vis = culler.visible(np.zeros(3), r_wc, k, near=0.05, far=100.0)
    assert vis.tolist() == [True, False, True, True]


def test_hidden_shapes_are_not_drawn_and_come_back(client):
    k = CameraIntrinsics.from_fov(64, 48, 90.0)
    ball = _ball(client, (3.0, 0.0, 0.15), 0.5)
    cam = Camera(CameraConfig(intrinsics=k, mount=CameraMount.forward()))
    pose = RigidPose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    seen = cam.render(client, pose).rgb
    culler = FrustumCuller(client, [BoundingSphere(ball, -1, (3.0, 0.0, 0.15), 0.5)])
    behind = RigidPose(np.zeros(3), np.array([0.0, 0.0, 1.0, 0.0]))  # turned around
    assert culler.apply(*CameraMount.forward().camera_pose(behind), k, 0.02, 100.0) == 1
    assert np.all(cam.render(client, pose).rgb == 255)  # hidden: an empty (white) image
    culler.show_all()
    assert np.array_equal(cam.render(client, pose).rgb, seen)


@pytest.mark.parametrize("world_name", ["bamberger-corridor", "bamberger-corridor-both-sides",
                                        "wall-corridor-L"])
def test_culled_frames_equal_full_frames_along_the_corridor(world_name):
    """Frames rendered with culling equal frames of the whole scene pixel for pixel, on a sweep
    of poses along and across the corridor (headings all round), while culling hides a good
    part of the scene. (The culler is given no ground, so TinyRenderer draws the ground's
    tiles as well: culling alone is compared; tests/test_ground_render.py compares the ground
    drawn in numpy.)"""
    world = load_world(world_name)
    with Simulation(world, 240.0) as sim:
        k = CameraIntrinsics.from_fov(160, 120, 90.0)
        cfg = CameraConfig(intrinsics=k, mount=CameraMount.forward())
        culler = FrustumCuller(sim.client, sim.scene.spheres)
        plain, culled = Camera(cfg), Camera(cfg, culler=culler)
        hidden = []
        for i, x in enumerate(np.linspace(-1.0, 13.0, 8)):
            th = 2.0 * math.pi * i / 8
            pose = RigidPose(np.array([x, 1.0, 0.0]),
                             np.array([0.0, 0.0, math.sin(th / 2), math.cos(th / 2)]))
            culler.show_all()
            full = plain.render(sim.client, pose).rgb
            part = culled.render(sim.client, pose).rgb
            hidden.append(culler.hidden_last / len(culler))
            assert np.array_equal(full, part), (x, th)
        assert np.mean(hidden) > 0.3, hidden
