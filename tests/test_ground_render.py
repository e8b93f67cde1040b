"""The ground drawn in numpy (robots.ground_render) against TinyRenderer drawing its tiles.

The reference is TinyRenderer itself: the same pose rendered once by a camera without a
culler (TinyRenderer draws the ground's tiles, as before) and once by a camera whose culler
carries the scene's :class:`GroundPlane` (tiles hidden, ground drawn in numpy). The bar is the
one the "Performance" issue set for culling: pixels differ on less than 0.5 % of a frame.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from robots.camera import Camera, CameraConfig
from robots.camera_model import CameraIntrinsics, CameraMount, RigidPose, view_matrix
from robots.culling import BoundingSphere, FrustumCuller
from robots.ground_render import GroundPlane, GroundRenderer
from trials.sim.config import CAMERA_MOUNT, TrialConfig
from trials.sim.simulation import Simulation
from trials.sim.trial import Trial
from worlds import meshes
from worlds.loader import load_world
from worlds.textures import write_png

GOLDEN = Path(__file__).parent / "data" / "golden_seed0.json"


def _pose(x: float, y: float, heading: float) -> RigidPose:
    return RigidPose(np.array([x, y, 0.0]),
                     np.array([0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)]))


def _alpha(client: int, body: int) -> float:
    return float(pb.getVisualShapeData(body, physicsClientId=client)[0][7][3])


@pytest.mark.parametrize("colour", [(1.0, 1.0, 1.0, 1.0), (0.5, 0.8, 0.3, 1.0)])
def test_every_texel_value_is_lit_and_placed_as_tinyrenderer_does(colour):
    """A plane textured with all 256 values in each channel (a different order per channel),
    white or tinted by its rgbaColor, seen obliquely from 0.6 m, and a ball standing on it: the
    numpy ground, composited into TinyRenderer's frame of the ball alone, equals TinyRenderer's
    frame of both."""
    cid = pb.connect(pb.DIRECT)
    try:
        v = np.arange(256, dtype=np.uint8).reshape(16, 16)
        tex = np.stack([v, v.T[::-1], (v.astype(int) * 7 % 256).astype(np.uint8)], axis=-1)
        xs, ys = np.linspace(-4.0, 4.0, 9), np.linspace(-4.0, 4.0, 9)
        with tempfile.TemporaryDirectory() as tmp:
            write_png(tex, Path(tmp) / "t.png")
            meshes.ground_cells(xs, ys, tile_m=0.5).write_obj(Path(tmp) / "g.obj")
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(Path(tmp) / "g.obj"),
                                       rgbaColor=[1, 1, 1, 1], physicsClientId=cid)
            tile = pb.createMultiBody(0, -1, vis, physicsClientId=cid)
            tid = pb.loadTexture(str(Path(tmp) / "t.png"), physicsClientId=cid)
        pb.changeVisualShape(tile, -1, textureUniqueId=tid, rgbaColor=list(colour),
                             physicsClientId=cid)
        ball_vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.3, physicsClientId=cid)
        ball = pb.createMultiBody(0, -1, ball_vis, basePosition=[1.5, 0.2, 0.25],
                                  physicsClientId=cid)
        plane = GroundPlane(tex, 0.5, (xs[0], xs[-1]), (ys[0], ys[-1]),
                            np.array([[tile]], np.int32), rgba=colour)
        k = CameraIntrinsics.from_fov(320, 240, 70.0)
        n, f = 0.02, 100.0
        proj = k.gl_projection(n, f)
        cam_pose = CameraMount.forward(pitch_deg=35.0).camera_pose(_pose(0.0, 0.0, 0.1))
        view = view_matrix(cam_pose[0] + np.array([0.0, 0.0, 0.45]), cam_pose[1])

        def render() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            _, _, rgba, depth, seg = pb.getCameraImage(
                k.width, k.height, viewMatrix=view, projectionMatrix=proj,
                renderer=pb.ER_TINY_RENDERER, physicsClientId=cid)
            return (np.array(rgba, np.uint8).reshape(k.height, k.width, 4),
                    np.array(depth, np.float32).reshape(k.height, k.width),
                    np.array(seg, np.int32).reshape(k.height, k.width))

        ref_rgb, ref_depth, ref_seg = render()
        pb.changeVisualShape(tile, -1, rgbaColor=[*colour[:3], 0.0], physicsClientId=cid)
        rgb, depth, seg = render()
        drawn = GroundRenderer(plane).draw(rgb, depth, seg, view, proj, n, f)
    finally:
        pb.disconnect(physicsClientId=cid)
    ground = ref_seg == tile
    assert drawn == int(ground.sum()) and ground.mean() > 0.4  # the same pixels are ground
    assert np.any(ref_seg == ball)
    # Nearly every byte value of every channel is on screen, seen through the lighting table.
    seen = [len(np.unique(ref_rgb[..., c][ground])) for c in range(3)]
    assert min(np.array(seen) / np.array([max(1, round(255 * c)) for c in colour[:3]])) > 0.8
    differ = np.any(rgb[..., :3] != ref_rgb[..., :3], axis=-1)
    assert differ.mean() < 1e-3, differ.mean()  # only where a sample sits on a texel edge
    assert np.array_equal(seg, ref_seg)
    assert np.allclose(depth, ref_depth, rtol=1e-4, atol=0)


def _trial_paths() -> dict[str, list[tuple[float, float, float]]]:
    """Body poses along two trial paths: the stored golden vision trial in the default
    corridor, and a truth trial in the L-shaped wall corridor."""
    golden = json.loads(GOLDEN.read_text())["vision"]["pose"][::8]
    wall = Trial(TrialConfig(seed=0, perception="truth", world="wall-corridor-L")).run()
    return {"bamberger-corridor": [tuple(p) for p in golden],
            "wall-corridor-L": [tuple(p) for p in wall.logs["follower"].pose[::8]]}


def test_ground_frames_match_tinyrenderer_along_trial_paths():
    """Along two trial paths (about 130 frames, 320x240, the trials' camera), each pose turned
    through all headings in eighths: the frames with the ground in numpy differ from
    TinyRenderer's on < 0.5 % of a frame, and the segmentation and depth of the ground
    pixels agree."""
    fractions, ground_share = [], []
    for world_name, path in _trial_paths().items():
        with Simulation(load_world(world_name), 240.0) as sim:
            cfg = CameraConfig(intrinsics=TrialConfig().intrinsics(), mount=CAMERA_MOUNT,
                               depth=True, segmentation=True)
            plain, fast = Camera(cfg), Camera(cfg, culler=sim.culler)
            assert fast.ground_renderer(sim.client) is not None
            tiles = np.asarray(sim.scene.ground_tiles)
            for i, (x, y, th) in enumerate(path):
                pose = _pose(x, y, th + 2.0 * math.pi * (i % 8) / 8)
                sim.culler.show_all()
                ref = plain.render(sim.client, pose)
                got = fast.render(sim.client, pose)
                assert _alpha(sim.client, int(tiles[0])) == 0.0  # hidden for the numpy camera
                differ = np.any(ref.rgb != got.rgb, axis=-1)
                fractions.append(differ.mean())
                ground = np.isin(ref.seg, tiles)
                ground_share.append(ground.mean())
                assert np.mean(ref.seg != got.seg) < 5e-3, (world_name, i)
                close = np.isclose(got.depth, ref.depth, rtol=1e-4, atol=0)
                assert close[ground].mean() > 0.995, (world_name, i)
    assert len(fractions) >= 100 and np.mean(ground_share) > 0.3
    assert max(fractions) < 5e-3, max(fractions)
    assert np.mean(fractions) < 5e-4, np.mean(fractions)


@pytest.mark.parametrize("mount", [CameraMount("forward", (0.2, 0.0, 0.15), 5.0, 12.0, 8.0),
                                   CameraMount("forward", (0.2, 0.0, 0.15), -3.0, -20.0, -10.0)])
def test_ground_frames_of_a_turned_and_rolled_camera_match_tinyrenderer(mount):
    """A camera pitched, turned off the heading and rolled: along the default corridor's trial
    path (every fourth of its poses, headings in eighths), the ground drawn in numpy differs
    from TinyRenderer's on < 0.5 % of a frame."""
    path = _trial_paths()["bamberger-corridor"][::4]
    fractions = []
    with Simulation(load_world("bamberger-corridor"), 240.0) as sim:
        cfg = CameraConfig(intrinsics=TrialConfig().intrinsics(), mount=mount)
        plain, fast = Camera(cfg), Camera(cfg, culler=sim.culler)
        assert fast.ground_renderer(sim.client) is not None
        for i, (x, y, th) in enumerate(path):
            pose = _pose(x, y, th + 2.0 * math.pi * (i % 8) / 8)
            sim.culler.show_all()
            ref = plain.render(sim.client, pose).rgb
            got = fast.render(sim.client, pose).rgb
            fractions.append(np.any(ref != got, axis=-1).mean())
    assert len(fractions) >= 10
    assert max(fractions) < 5e-3, max(fractions)


def test_used_only_with_tinyrenderer_without_shadows_and_a_known_ground():
    world = load_world("bamberger-corridor")
    with Simulation(world, 240.0) as sim:
        cfg = CameraConfig(intrinsics=CameraIntrinsics.from_fov(80, 60, 90.0), segmentation=True)
        tiles = np.asarray(sim.scene.ground_tiles)
        fast = Camera(cfg, culler=sim.culler)
        shadowed = Camera(CameraConfig(intrinsics=cfg.intrinsics, segmentation=True,
                                       shadows=True), culler=sim.culler)
        bare = FrustumCuller(sim.client, sim.scene.spheres)  # knows no ground
        assert fast.ground_renderer(sim.client) is sim.culler.ground_renderer
        assert fast.ground_renderer(sim.client + 1) is None  # another client
        assert shadowed.ground_renderer(sim.client) is None
        assert Camera(cfg).ground_renderer(sim.client) is None
        assert Camera(cfg, culler=bare).ground_renderer(sim.client) is None
        pose = _pose(2.0, 1.0, 0.0)
        fast.render(sim.client, pose)
        assert _alpha(sim.client, int(tiles[0])) == 0.0
        frame = shadowed.render(sim.client, pose)  # TinyRenderer draws the tiles again
        assert np.isin(frame.seg, tiles).mean() > 0.3
        assert any(_alpha(sim.client, int(t)) == 1.0 for t in tiles)


def test_no_ground_from_below_beyond_the_far_plane_or_outside_the_tiles():
    k = CameraIntrinsics.from_fov(64, 48, 90.0)

    def draw(x_max: float, z: float, far: float, pitch_deg: float) -> tuple[int, np.ndarray]:
        plane = GroundPlane(np.full((4, 4, 3), 100, np.uint8), 1.0, (-1.0, x_max), (-5.0, 5.0),
                            np.array([[7]], np.int32))
        rgba = np.full((48, 64, 4), 255, np.uint8)
        depth = np.ones((48, 64), np.float32)
        p_wc, r_wc = CameraMount.forward(pitch_deg=pitch_deg).camera_pose(_pose(0.0, 0.0, 0.0))
        view = view_matrix(p_wc + np.array([0.0, 0.0, z]), r_wc)
        drawn = GroundRenderer(plane).draw(rgba, depth, None, view, k.gl_projection(0.02, far),
                                           0.02, far)
        assert drawn == int((rgba[..., 0] != 255).sum())  # the texture lit: 100 -> 93
        assert np.all((depth >= 0.0) & (depth <= 1.0))
        return drawn, rgba

    assert draw(10.0, 1.0, 100.0, 60.0)[0] > 0.9 * 64 * 48  # looking down: nearly all ground
    assert draw(10.0, -1.0, 100.0, 60.0)[0] == 0  # below the plane: back faces are culled
    assert draw(10.0, 1.0, 100.0, -60.0)[0] == 0  # looking up
    level, img = draw(1000.0, 1.0, 1000.0, 0.0)
    assert np.all(img[: 48 // 2, :, 0] == 255)  # nothing above the horizon
    assert 0 < draw(10.0, 1.0, 1000.0, 0.0)[0] < level  # the tiles end 10 m ahead
    assert 0 < draw(1000.0, 1.0, 3.0, 0.0)[0] < level  # the far plane cuts the ground


def test_bounding_spheres_of_every_tile_are_required():
    cid = pb.connect(pb.DIRECT)
    try:
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[1, 1, 0.01], physicsClientId=cid)
        body = pb.createMultiBody(0, -1, vis, physicsClientId=cid)
        plane = GroundPlane(np.zeros((2, 2, 3), np.uint8), 1.0, (0.0, 1.0, 2.0), (0.0, 1.0),
                            np.array([[body], [body + 1]], np.int32))
        with pytest.raises(ValueError, match="every tile"):
            FrustumCuller(cid, [BoundingSphere(body, -1, (0.0, 0.0, 0.0), 1.5)], ground=plane)
    finally:
        pb.disconnect(physicsClientId=cid)
