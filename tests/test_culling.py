"""View-frustum culling: what it hides, and that images do not change."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as pb
import pytest

from robots.camera import Camera, CameraConfig
from robots.camera_model import CameraIntrinsics, CameraMount, RigidPose
from robots.culling import BoundingSphere, FrustumCuller
from trials.sim.simulation import Simulation
from worlds import scene
from worlds.assets import PART_LEVELS, obj_bounds, obj_part_boxes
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


TURNED = CameraMount("forward", (0.2, 0.0, 0.15), 5.0, 12.0, 8.0)  # pitched, turned, rolled


@pytest.mark.parametrize(("world_name", "mount"), [
    ("bamberger-corridor", CameraMount.forward()),
    ("bamberger-corridor-both-sides", CameraMount.forward()),
    ("wall-corridor-L", CameraMount.forward()),
    ("bamberger-corridor", TURNED),
    ("wall-corridor-L", CameraMount("forward", (0.2, 0.0, 0.15), -3.0, -20.0, -10.0)),
])
def test_culled_frames_equal_full_frames_along_the_corridor(world_name, mount):
    """Frames rendered with culling equal frames of the whole scene pixel for pixel, on a sweep
    of poses along and across the corridor (headings all round), while culling hides a good
    part of the scene; for a square camera and for cameras pitched, turned and rolled. (The
    culler is given no ground, so TinyRenderer draws the ground's tiles as well: culling
    alone is compared; tests/test_ground_render.py compares the ground drawn in numpy.)"""
    world = load_world(world_name)
    with Simulation(world, 240.0) as sim:
        k = CameraIntrinsics.from_fov(160, 120, 90.0)
        cfg = CameraConfig(intrinsics=k, mount=mount)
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


def test_parts_hide_a_shape_whose_box_reaches_into_view_but_none_of_its_parts(client):
    """The camera of the tests above (90 degrees, looking along +x; the side borders are the
    planes y = x and y = -x). A shape's box 1 x 25 x 1 m at 10 m ahead spans the view; its two
    parts, 1 m cubes centred at y = -12 and y = +12 (1.41 m beyond each border, worked out by
    hand), are both outside: the shape is hidden. With one part moved onto the axis it shows;
    without parts its box decides."""
    k = CameraIntrinsics.from_fov(320, 240, 90.0)
    r_wc = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    body = _ball(client, (10.0, 0.0, 0.0), 0.1)
    low, high = (9.5, -12.5, -0.5), (10.5, 12.5, 0.5)
    apart = ((9.5, -12.5, -0.5), (9.5, 11.5, -0.5)), ((10.5, -11.5, 0.5), (10.5, 12.5, 0.5))
    one_in = ((9.5, -12.5, -0.5), (9.5, -0.5, -0.5)), ((10.5, -11.5, 0.5), (10.5, 0.5, 0.5))
    shapes = [BoundingSphere.of_box(body, -1, low, high),  # no parts: its box decides
              BoundingSphere.of_box(body, -1, low, high, parts=(np.array(apart[0]),
                                                                np.array(apart[1]))),
              BoundingSphere.of_box(body, -1, low, high, parts=(np.array(one_in[0]),
                                                                np.array(one_in[1])))]
    assert shapes[1].parts[0] == (10.0, -12.0, 0.0, 0.5, 0.5, 0.5)
    culler = FrustumCuller(client, shapes, margin_m=0.0)
    vis = culler.visible(np.zeros(3), r_wc, k, near=0.05, far=100.0)
    assert vis.tolist() == [True, False, True]


def test_every_triangle_lies_in_the_box_of_a_part(tmp_path):
    """obj_part_boxes on a generated tree's crown and trunk: each triangle's three vertices lie
    in one part's box, and the parts lie in the shape's own box (to the 1e-5 m of the OBJ
    file's coordinates)."""
    world = load_world("bamberger-corridor")
    tree = next(lm for lm in world.scenery if lm.kind == "tree")
    for mesh in scene.landmark_meshes(tree, scene.landmark_viewer(world, tree)):
        if mesh is None:
            continue
        path = mesh.write_obj(tmp_path / "m.obj")
        lows, highs = obj_part_boxes(path)
        assert 1 < len(lows) <= 2 ** PART_LEVELS
        tri = mesh.vertices[mesh.faces]  # (T, 3, 3)
        inside = np.all((tri[:, None] >= lows[None, :, None] - 1e-5)
                        & (tri[:, None] <= highs[None, :, None] + 1e-5), axis=(2, 3))
        assert inside.any(axis=1).all()
        lo, hi = obj_bounds(path)
        assert np.all(lows >= lo) and np.all(highs <= hi)


@pytest.mark.parametrize("world_name", ["bamberger-corridor", "bamberger-corridor-both-sides"])
def test_parts_hide_more_and_change_no_pixel(world_name):
    """The trial camera (320 x 240, 90 degrees) on a sweep of poses: culling with the parts
    gives the frames of the whole scene pixel for pixel and hides more shapes than the
    shapes' boxes alone."""
    world = load_world(world_name)
    with Simulation(world, 240.0) as sim:
        cfg = CameraConfig(intrinsics=CameraIntrinsics.from_fov(320, 240, 90.0),
                           mount=CameraMount.forward())
        assert any(s.parts for s in sim.scene.spheres)
        boxes_only = [dataclasses.replace(s, parts=()) for s in sim.scene.spheres]
        with_parts = FrustumCuller(sim.client, sim.scene.spheres)
        without = FrustumCuller(sim.client, boxes_only)
        plain, culled = Camera(cfg), Camera(cfg, culler=with_parts)
        more = 0
        for i, x in enumerate(np.linspace(-1.0, 13.0, 12)):
            th = 2.0 * math.pi * i / 12 + 0.3
            pose = RigidPose(np.array([x, 1.0, 0.0]),
                             np.array([0.0, 0.0, math.sin(th / 2), math.cos(th / 2)]))
            p_wc, r_wc = cfg.mount.camera_pose(pose)
            a = with_parts.visible(p_wc, r_wc, cfg.intrinsics, cfg.near, cfg.far)
            b = without.visible(p_wc, r_wc, cfg.intrinsics, cfg.near, cfg.far)
            assert not np.any(a & ~b)  # parts only ever hide
            more += int((b & ~a).sum())
            with_parts.show_all()
            full = plain.render(sim.client, pose).rgb
            assert np.array_equal(full, culled.render(sim.client, pose).rgb), (x, th)
        assert more > 0
