"""Foliage stored nearest first to the cameras (worlds.draw_order.nearest_first) and trunk
triangles enclosed by the foliage left out (worlds.draw_order.enclosed_faces): the same frames
as with the meshes as generated."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import worlds.scene as scene
from robots.camera import Camera, CameraConfig
from robots.camera_model import RigidPose
from trials.sim.config import CAMERA_MOUNT, TrialConfig
from trials.sim.simulation import Simulation
from worlds.loader import load_world

GOLDEN = Path(__file__).parent / "data" / "golden_seed0.json"


def _triangles(mesh) -> np.ndarray:
    """The mesh's triangles as sorted rows of vertex coordinates (order-free)."""
    tri = np.round(mesh.vertices[mesh.faces].reshape(len(mesh.faces), -1), 9)
    return tri[np.lexsort(tri.T[::-1])]


def _rows(a: np.ndarray) -> set[bytes]:
    return {row.tobytes() for row in a}


def test_the_nearest_clusters_come_first_and_only_enclosed_triangles_go():
    """The foliage keeps its triangles, the trunk and limbs lose some (about 13 % in the
    default corridor) and gain none."""
    world = load_world("bamberger-corridor")
    trees = [lm for lm in world.landmarks + world.scenery if lm.kind in ("tree", "bush")]
    assert len(trees) > 10
    solid_before = solid_after = 0
    for lm in trees:
        viewer = scene.landmark_viewer(world, lm)
        plain, ordered = scene.landmark_meshes(lm), scene.landmark_meshes(lm, viewer)
        if plain[1] is not None:
            assert np.array_equal(_triangles(plain[1]), _triangles(ordered[1])), lm.id
        if lm.kind == "tree":
            assert _rows(_triangles(ordered[0])) <= _rows(_triangles(plain[0])), lm.id
            solid_before += len(plain[0].faces)
            solid_after += len(ordered[0].faces)
        else:
            assert np.array_equal(_triangles(plain[0]), _triangles(ordered[0])), lm.id
        foliage = ordered[1] if ordered[1] is not None else ordered[0]
        blob = 12 if lm.kind == "tree" and not lm.remembered else None
        if blob is not None:  # woods trees: 12-vertex clusters; their distances increase
            centres = foliage.vertices.reshape(-1, blob, 3)[:, :, :2].mean(axis=1)
            dist = np.hypot(*(centres - np.asarray(viewer)).T)
            assert np.all(np.diff(dist) >= 0.0), lm.id
    assert 0.05 < 1.0 - solid_after / solid_before < 0.3


@pytest.fixture(params=["bamberger-corridor", "bamberger-corridor-both-sides"])
def two_scenes(request, monkeypatch):
    """A corridor built twice: as the scene builds it (the default) and with the meshes as
    generated (no viewer: foliage in generation order, nothing left out)."""
    world = load_world(request.param)
    ordered = Simulation(world, 240.0).open()
    monkeypatch.setattr(scene, "landmark_viewer", lambda w, lm: None)
    plain = Simulation(world, 240.0).open()
    yield ordered, plain
    ordered.close()
    plain.close()


def test_frames_equal_those_of_the_generated_order(two_scenes):
    """The trial camera along the stored vision path of the default corridor (30 poses,
    headings turned in eighths): identical frames."""
    ordered, plain = two_scenes
    cfg = CameraConfig(intrinsics=TrialConfig().intrinsics(), mount=CAMERA_MOUNT)
    cams = [Camera(cfg, culler=s.culler) for s in (ordered, plain)]
    path = json.loads(GOLDEN.read_text())["vision"]["pose"][::17]
    for i, (x, y, th) in enumerate(path):
        h = th + 2.0 * math.pi * (i % 8) / 8
        pose = RigidPose(np.array([x, y, 0.0]), np.array([0.0, 0.0, math.sin(h / 2),
                                                          math.cos(h / 2)]))
        a, b = (c.render(s.client, pose).rgb for c, s in zip(cams, two_scenes, strict=True))
        assert np.array_equal(a, b), i
