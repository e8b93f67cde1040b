"""The MeshCat scene's static parts against independent references: the rover body against its
URDF, the scenery against the landmark meshes placed by hand, the camera frustum against the
pinhole projection, the browser camera against its world-frame eye and target, colours against
their hex codes, and the leader ray against the truth leader percept. No server, no browser."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest
import umsgpack

from tests.viewer_tree import matrix as _matrix
from tests.viewer_tree import node as _node
from tests.viewer_tree import properties as _properties
from tests.viewer_tree import scene_object as _object
from trials.sim.stream import CameraInfo, TrialMeta, VehicleSample
from trials.viewer import (
    MeshcatViewer,
    SceneRecorder,
    ViewOptions,
    cameras_of,
    frustum_points,
    loom_colour,
    synthetic_stream,
    world_commands,
)
from trials.viewer.commands import Command
from trials.viewer.scene import _Scene, _trail_line, camera_commands, rover_commands, rover_rgb
from vision.geometry import truth_leader_percept
from worlds.loader import load_world


def _record(cmds: list[Command]) -> SceneRecorder:
    rec = SceneRecorder()
    for c in cmds:
        rec.send(c)
    return rec


def _attribute(obj: dict, name: str) -> np.ndarray:
    ext = obj["geometries"][0]["data"]["attributes"][name]["array"]
    return np.frombuffer(ext.data, np.float32).reshape(-1, 3)


def _urdf_origins(name: str) -> dict[str, np.ndarray]:
    """The ``xyz`` of each joint's origin and of the base link's visual, from the URDF text."""
    from robots.urdf import RoverSpec, rover_urdf

    spec = RoverSpec.leader() if name.startswith("leader") else RoverSpec()
    root = ET.fromstring(rover_urdf(spec))
    out = {j.get("name"): np.array(j.find("origin").get("xyz").split(), float)
           for j in root.iter("joint")}
    base = next(link for link in root.iter("link") if link.get("name") == "base_link")
    out["base_link_visual"] = np.array(base.find("visual/origin").get("xyz").split(), float)
    return out


@pytest.mark.parametrize("name", ["follower", "leader"])
def test_the_rover_body_is_placed_as_its_urdf(name: str) -> None:
    """Chassis, both wheels (left at +y) and the leader's marker panel sit where the rover's
    URDF puts them in the body frame (the URDF prints 4 decimals)."""
    rec = _record(rover_commands(name))
    urdf = _urdf_origins(name)
    body = f"/meshcat/rovers/{name}/body"
    np.testing.assert_allclose(_matrix(rec, f"{body}/chassis")[:3, 3], urdf["base_link_visual"],
                               atol=1e-4)
    for side in ("left", "right"):
        np.testing.assert_allclose(_matrix(rec, f"{body}/{side}_wheel")[:3, 3],
                                   urdf[f"{side}_wheel_joint"], atol=1e-4)
    assert _matrix(rec, f"{body}/left_wheel")[1, 3] > 0 > _matrix(rec, f"{body}/right_wheel")[1, 3]
    if name == "leader":
        np.testing.assert_allclose(_matrix(rec, f"{body}/marker")[:3, 3],
                                   urdf["marker_panel_joint"], atol=1e-4)
    else:
        assert "marker" not in _node(rec, body)


def test_the_scenery_meshes_are_the_landmark_meshes_at_their_places() -> None:
    """Every vertex of the merged scenery objects is a vertex of a scenery landmark's mesh moved
    by hand to the landmark's (x, y) -- as a multiset, so a mirrored or missing piece shows."""
    from worlds.scene import landmark_meshes

    world = load_world("bamberger-corridor")
    assert world.scenery
    rec = _record(world_commands(world))
    drawn = np.vstack([_attribute(umsgpack.unpackb(child.object)["object"], "position")
                       for child in _node(rec, "/meshcat/world/scenery").values()])
    expected = np.vstack([m.vertices + np.array([lm.position[0], lm.position[1], 0.0])
                          for lm in world.scenery for m in landmark_meshes(lm) if m is not None]
                         ).astype(np.float32)
    assert drawn.shape == expected.shape

    def lex(a: np.ndarray) -> np.ndarray:
        return a[np.lexsort(a.T[::-1])]

    np.testing.assert_allclose(lex(drawn), lex(expected), atol=1e-5)


def _pitched_forward_rotation(pitch_deg: float) -> np.ndarray:
    """Body-from-camera rotation of a forward camera pitched down by ``pitch_deg``, by hand:
    image right = -y, image down and the optical axis turned down about +y."""
    p = math.radians(pitch_deg)
    x_right = np.array([0.0, -1.0, 0.0])
    z_optical = np.array([math.cos(p), 0.0, -math.sin(p)])
    y_down = np.cross(z_optical, x_right)
    return np.column_stack([x_right, y_down, z_optical])


def test_the_frustum_of_an_anisotropic_pitched_camera_spans_the_image() -> None:
    """With fx != fy, an off-centre principal point and a pitched mount, the four apex segments
    end where the image corners project at the frustum depth, and the four far segments are the
    image's edges, each joining two corners that share a row or a column."""
    info = CameraInfo(400, 300, 210.0, 150.0, 190.0, 160.0, "forward", 30.0,
                      (0.2, 0.05, 0.15), 0.0, 12.0, 0.0)
    rot = _pitched_forward_rotation(info.pitch_deg)
    pts = frustum_points(info, 1.5)
    apex = np.asarray(info.offset_m)

    def pixel(p: np.ndarray) -> np.ndarray:
        cam = (p - apex) @ rot
        np.testing.assert_allclose(cam[..., 2], 1.5, atol=1e-9)
        return np.stack([info.cx + info.fx * cam[..., 0] / cam[..., 2],
                         info.cy + info.fy * cam[..., 1] / cam[..., 2]], axis=-1)

    np.testing.assert_allclose(pts[0::4], np.tile(apex, (4, 1)), atol=1e-12)
    corners = {(0.0, 0.0), (info.width, 0.0), (info.width, info.height), (0.0, info.height)}
    got = {tuple(np.round(uv, 6)) for uv in pixel(pts[1::4])}
    assert got == corners
    edges = set()
    for a, b in zip(pixel(pts[2::4]), pixel(pts[3::4]), strict=True):
        same = np.isclose(a, b, atol=1e-6)
        assert same.sum() == 1, (a, b)  # an edge of the image, not a diagonal
        edges.add(frozenset({tuple(np.round(a, 6)), tuple(np.round(b, 6))}))
    assert len(edges) == 4 and set().union(*edges) == corners


def test_the_frustum_depth_is_in_world_units() -> None:
    """A world at half scale draws the frustum half as deep: ``frustum_m`` times the scale."""
    meta = synthetic_stream("bamberger-corridor", duration_s=0.1, leader=False)[0]
    meta = replace(meta, settings={**meta.settings, "scale": 0.5})
    scene = _Scene(meta, ViewOptions(frustum_m=2.0))
    assert scene.scale == pytest.approx(0.5)
    rec = _record(scene.setup_commands())
    pts = _attribute(_object(rec, "/meshcat/rovers/follower/frustum/0"), "position")
    info = meta.cameras["follower"]
    depth = (pts[1::4] - np.asarray(info.offset_m)) @ np.array([1.0, 0.0, 0.0])  # forward
    np.testing.assert_allclose(depth, 1.0, atol=1e-5)


def test_cameras_belong_to_their_vehicle_only() -> None:
    """``follower2``'s camera is not ``follower``'s (a name that merely starts with another)."""
    a = CameraInfo(320, 240, 160.0, 160.0, 160.0, 120.0)
    b = replace(a, mount="left")
    c = replace(a, mount="right")
    meta = TrialMeta("w", "", 0, "truth", 240.0, 30.0, ["follower", "follower2"],
                     {"follower": a, "follower2": b, "follower2/right": c})
    assert cameras_of(meta, "follower") == [a]
    assert cameras_of(meta, "follower2") == [b, c]


def test_the_browser_camera_looks_from_eye_at_target() -> None:
    """The scene is shifted so that ``target`` is at the origin (where MeshCat's orbit controls
    look) and the camera, in its y-up frame, sits at ``eye - target`` in world axes; the default
    eye is above the world and on its open (-y) side."""
    world = load_world("bamberger-corridor")
    eye, target = np.array([1.0, -8.0, 5.0]), np.array([2.0, 3.0, 0.5])
    rec = _record(camera_commands(world, ViewOptions(eye=tuple(eye), target=tuple(target))))
    np.testing.assert_allclose(_matrix(rec, "/meshcat")[:3, 3], -target, atol=1e-12)
    np.testing.assert_allclose(_matrix(rec, "/meshcat")[:3, :3], np.eye(3), atol=1e-12)
    p = np.array(_properties(rec, "/Cameras/default/rotated/<object>")["position"])
    # y-up (three.js) -> z-up (world): (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose([p[0], -p[2], p[1]], eye - target, atol=1e-12)
    rec = _record(camera_commands(world, ViewOptions()))
    p = np.array(_properties(rec, "/Cameras/default/rotated/<object>")["position"])
    rel = np.array([p[0], -p[2], p[1]])
    b = world.bounds
    np.testing.assert_allclose(-_matrix(rec, "/meshcat")[:2, 3],
                               [(b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2], atol=1e-12)
    assert rel[2] > 0 and rel[1] < 0  # above, on the -y side


def test_mesh_colours_are_their_hex_codes() -> None:
    """The ground's material colour is the world's ground colour as 0xRRGGBB."""
    from worlds.textures import DEFAULT_COLOURS

    world = load_world("bamberger-corridor")
    rgb = world.ground.colour or DEFAULT_COLOURS[world.ground.texture]
    assert len({round(255 * c) for c in rgb}) == 3  # a swap of channels would show
    rec = _record(world_commands(world))
    colour = _object(rec, "/meshcat/world/ground")["materials"][0]["color"]
    assert colour == int("".join(f"{round(255 * c):02x}" for c in rgb), 16)


@pytest.mark.parametrize("name", ["follower", "leader"])
def test_a_trail_is_the_rovers_colour_blended_toward_white(name: str) -> None:
    """Every channel of the trail colour lies between the rover's and white, the same share of
    the way there for each channel (a blend toward white, not a different hue)."""
    rover = np.array(rover_rgb(name))
    obj = _trail_line(name, [(0.0, 0.0), (1.0, 0.0)]).lower()
    trail = np.frombuffer(obj["geometries"][0]["data"]["attributes"]["color"]["array"].data,
                          np.float32).reshape(-1, 3)[0]
    assert np.all(trail >= rover - 1e-6) and np.all(trail <= 1.0 + 1e-6)
    open_ = rover < 1.0 - 1e-6  # channels already white stay white
    np.testing.assert_allclose(trail[~open_], 1.0, atol=1e-6)
    share = (trail[open_] - rover[open_]) / (1.0 - rover[open_])
    assert len(share) >= 2 and 0.05 < share[0] < 0.95
    np.testing.assert_allclose(share, share[0], atol=1e-6)


def test_the_leader_ray_is_coloured_by_the_truth_leader_loom() -> None:
    """A follower on ``u_f[leader]`` without percepts: its ray ends at the leader and has the
    loom colour of the exact leader percept for both vehicles' poses and speeds."""
    meta = synthetic_stream("bamberger-corridor", duration_s=0.1, leader=True)[0]
    f = VehicleSample(1.0, "follower", 3.0, 1.0, 0.3, 1.0, 0.0, 3.0, 1.0, 0.3, 1.0, 0.0,
                      1.0, 0.0, 0.0, 0.0, False, "u_f[leader]")
    lead = replace(f, vehicle="leader", x=5.5, y=1.8, theta=1.1, v=0.4, mode="u_d[b,c]")
    rec = SceneRecorder()
    viewer = MeshcatViewer(channel=rec, clock=lambda: 0.0)
    viewer.start(meta)
    viewer.vehicle(lead)
    viewer.vehicle(f)
    viewer.flush()
    assert viewer.failed is None
    path = "/meshcat/rays/follower/leader"
    m = _matrix(rec, path)
    np.testing.assert_allclose((m[:3, 3] + m[:3, 0])[:2], [lead.x, lead.y], atol=1e-9)
    ref = truth_leader_percept((f.x, f.y), (math.cos(f.theta), math.sin(f.theta)), f.v,
                               (lead.x, lead.y), (math.cos(lead.theta), math.sin(lead.theta)),
                               lead.v)
    want = loom_colour(ref.virtual_loom, ref.valid and ref.virtual_loom_valid)
    assert want != loom_colour(0.0)
    assert _properties(rec, path)["color"][:3] == pytest.approx(list(want), abs=1e-9)


def test_an_unknown_feature_does_not_hide_the_known_ones() -> None:
    """``u_d[nowhere,b]``: no ray to a feature neither the world nor the trial knows, but the
    ray to ``b`` still runs from the camera to the landmark."""
    from trials.viewer.scene import _VehicleState, ray_segments

    world = load_world("bamberger-corridor")
    s = VehicleSample(0.0, "follower", 1.0, 0.5, 0.1, 1.0, 0.0, 1.0, 0.5, 0.1, 1.0, 0.0,
                      1.0, 0.0, 0.0, 0.0, False, "u_d[nowhere,b]")
    states = {"follower": _VehicleState("follower", 0.15, sample=s, mode=s.mode)}
    rays = ray_segments(world, states, "follower")
    assert [r[0] for r in rays] == ["b"]
    np.testing.assert_allclose(rays[0][1], [s.x, s.y, 0.15])
    np.testing.assert_allclose(rays[0][2][:2], world.landmarks_by_id["b"].position)
