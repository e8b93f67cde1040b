"""Solid obstacles (boxes, walls, cylinders, spheres, meshes): 2-D geometry against
independent references (the analytic box distance, corridor trigonometry, PyBullet's ray
tests), the world loader's one-line errors, the scene's bodies and contacts, the map."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from worlds.geometry import WorldGeometry
from worlds.loader import load_world
from worlds.schema import WorldFileError, parse_world
from worlds.solid_geometry import SolidGeometry
from worlds.solids import Solid, Texture
from worlds.textures import make_texture

HEAD = """
name = "solids"
[bounds]
x = [-5.0, 15.0]
y = [-6.0, 6.0]
[start]
entry = [[0.0, -0.5], [0.0, 0.5]]
[goal]
line = [[12.0, -6.0], [12.0, 6.0]]
[plan]
controller = "tau-balancing"
"""


def _world(tmp_path: Path, obstacles: str, head: str = HEAD):
    f = tmp_path / "w.toml"
    f.write_text(textwrap.dedent(head) + textwrap.dedent(obstacles))
    return load_world(f)


def _box_sdf(q: np.ndarray, centre, length, width, yaw) -> np.ndarray:
    """The signed distance of points to a rotated rectangle, by the closed-form box formula in
    the box's own frame (independent of the footprint code's edges)."""
    c, s = math.cos(yaw), math.sin(yaw)
    rel = q - np.asarray(centre)
    local = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
    d = np.abs(local) - np.array([length / 2, width / 2])
    return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(axis=1), 0.0)


def test_box_clearance_matches_the_closed_form_distance():
    rng = np.random.default_rng(5)
    for _ in range(5):
        centre, yaw = rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi)
        length, width = rng.uniform(0.2, 3.0, 2)
        box = Solid("b", "box", Texture(), tuple(centre), yaw, 0.0, (length, width, 1.0))
        q = centre + rng.uniform(-4, 4, (400, 2))
        _, got = SolidGeometry((box,)).nearest(q)
        assert np.max(np.abs(got - _box_sdf(q, centre, length, width, yaw))) < 1e-9


def test_corridor_distances_along_bearings_follow_the_wall_trigonometry():
    geo = WorldGeometry(load_world("wall-corridor"))
    y0 = 0.2
    eta = np.radians([20.0, 45.0, 90.0, 135.0, -30.0, -90.0])
    d, ids = geo.distances_along_bearings((5.0, y0), 0.0, eta)
    # inner faces at y = +-0.75: a ray at bearing eta meets the left one after (0.75 - y0)/sin
    expect = np.where(eta > 0, (0.75 - y0) / np.sin(eta), (-0.75 - y0) / np.sin(eta))
    assert np.allclose(d, expect, atol=1e-12)
    assert ids == ["wall-left"] * 4 + ["wall-right"] * 2
    ahead, hit = geo.distances_along_bearings((5.0, -0.5), 0.0, [0.0])
    assert hit == ["box"] and ahead[0] == pytest.approx(9.7 - 5.0)  # the box's near face
    one = [geo.cast_ray((5.0, y0), (math.cos(a), math.sin(a))).distance for a in eta]
    assert np.allclose(one, d)


def test_segments_and_inflated_rays_meet_walls_and_the_box():
    geo = WorldGeometry(load_world("wall-corridor"))
    assert geo.segment_hit((5.0, 0.0), (5.0, 2.0)) == pytest.approx((0.75 / 2.0, "wall-left"))
    assert geo.segment_hit((8.0, -0.2), (12.0, -0.6))[1] == "box"  # y = -0.37 at x = 9.7
    # a ray at y = -0.3 passes 5 cm above the box (top edge y = -0.35): inflated by 0.1 m it
    # meets the rounded corner, the circle of 0.1 m around (9.7, -0.35)
    t, ids = geo.cast_rays((5.0, -0.3), [[1.0, 0.0]], margin=0.1, include_woods=False)
    assert ids == ["box"] and t[0] == pytest.approx(9.7 - math.sqrt(0.1**2 - 0.05**2) - 5.0)
    t, _ = geo.cast_rays((5.0, -0.5), [[1.0, 0.0]], margin=0.1)
    assert t[0] == pytest.approx(9.7 - 0.1 - 5.0)  # the face, moved out by the margin
    # a ray starting 5 cm from the left wall's face (y = 0.75), outside the wall but inside
    # its inflation by 0.1 m, hits it at once, also when it points away from the wall (it
    # would otherwise report where it leaves the inflation, 5 cm on)
    for direction in ((0.0, -1.0), (1.0, 0.0), (0.0, 1.0)):
        hit = geo.cast_ray((5.0, 0.7), direction, margin=0.1)
        assert (hit.distance, hit.id) == (0.0, "wall-left"), direction
        t, ids = geo.cast_rays((5.0, 0.7), [direction], margin=0.1)
        assert (t[0], ids) == (0.0, ["wall-left"])
    assert geo.segment_hit((5.0, 0.7), (5.0, 0.0), margin=0.1) == (0.0, "wall-left")


MIXED = """
[[obstacles]]
id = "w"
kind = "wall"
points = [[1.0, 2.0], [8.0, 2.0], [8.0, -3.0]]
thickness = 0.2
height = 2.0
[[obstacles]]
id = "b"
kind = "box"
position = [4.0, -1.0]
size = [1.2, 0.6, 0.8]
yaw_deg = 30.0
[[obstacles]]
id = "c"
kind = "cylinder"
position = [2.0, -3.5]
radius = 0.3
height = 1.5
[[obstacles]]
id = "s"
kind = "sphere"
position = [6.0, 0.5]
radius = 0.2
[[obstacles]]
id = "m"
kind = "mesh"
file = "prism.obj"
position = [-2.0, -2.0]
yaw_deg = 15.0
texture = { image = "tex.png", tile = 0.5 }
"""

PRISM = """v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1.5
v 1 0 1.5
v 0 1 1.5
f 1 3 2
f 4 5 6
f 1 2 5
f 1 5 4
f 2 3 6
f 2 6 5
f 3 1 4
f 3 4 6
"""


def _mixed(tmp_path: Path):
    import cv2

    (tmp_path / "prism.obj").write_text(PRISM)
    cv2.imwrite(str(tmp_path / "tex.png"), (make_texture("binary", 3, 64)))
    return _world(tmp_path, MIXED)


def ray_comparison(world, n: int = 600, seed: int = 2, z: float = 0.2, reach: float = 20.0
                   ) -> tuple[list, list, np.ndarray, np.ndarray]:
    """``n`` random rays at height ``z`` (the sphere's centre: there its section is the
    footprint circle) from free points of ``world``: the first obstacle and its distance by
    ``WorldGeometry.cast_rays`` and by PyBullet's ``rayTestBatch`` in the built scene,
    ``(ids_2d, ids_pybullet, dist_2d, dist_pybullet)`` (also used by bench/solids.py)."""
    from worlds.scene import build_scene

    geo = WorldGeometry(world)
    client = p.connect(p.DIRECT)
    try:
        scene = build_scene(world, client)
        rng = np.random.default_rng(seed)
        o = np.column_stack([rng.uniform(-4, 10, n), rng.uniform(-5, 5, n)])
        o = o[geo.clearance(o) > 0.01]
        a = rng.uniform(-math.pi, math.pi, len(o))
        u = np.column_stack([np.cos(a), np.sin(a)])
        dist, ids = geo.cast_rays(o, u, max_range=reach)
        ends = o + reach * u
        res = p.rayTestBatch([[*q, z] for q in o], [[*q, z] for q in ends],
                             physicsClientId=client)
        pb_ids = [scene.obstacle_of_body(r[0]) if r[0] >= 0 else None for r in res]
        pb_dist = np.array([r[2] * reach for r in res])
    finally:
        p.disconnect(physicsClientId=client)
    return list(ids), pb_ids, np.asarray(dist), pb_dist


def test_rays_agree_with_pybullet_for_every_kind(tmp_path):
    ids, pb_ids, dist, pb_dist = ray_comparison(_mixed(tmp_path))
    assert pb_ids == ids
    hits = {i: 0 for i in ("w", "b", "c", "s", "m")}
    err: dict[str, float] = {}
    for k, hit in enumerate(ids):
        if hit is not None:
            hits[hit] += 1
            err[hit] = max(err.get(hit, 0.0), abs(pb_dist[k] - dist[k]))
    assert min(hits.values()) >= 5, hits
    # boxes and walls are exact; PyBullet's ray tests against cylinders, spheres and convex
    # hulls carry its own tessellation and collision margin: a few mm (landmark cylinders
    # alike, docs/worlds.md)
    assert max(err["w"], err["b"]) < 1e-9 and max(err.values()) < 0.01, err


def test_mesh_footprint_is_the_yawed_hull_and_scales(tmp_path):
    world = _mixed(tmp_path)
    fp = {f.id: f for f in WorldGeometry(world).solid_footprints}
    yaw = math.radians(15.0)
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    expect = np.array([[0, 0], [1, 0], [0, 1]]) @ rot.T + [-2.0, -2.0]
    got = fp["m"].polygons[0]
    assert len(got) == 3 and max(np.min(np.linalg.norm(got - e, axis=1)) for e in expect) < 1e-9
    half = world.at_scale(0.5)
    assert np.allclose(WorldGeometry(half).solid_footprints[1].polygons[0],
                       fp["b"].polygons[0] * 0.5)
    wall = fp["w"].polygons  # the corner is closed: the first segment runs on by t/2
    assert np.isclose(wall[0][:, 0].max(), 8.1) and np.isclose(wall[1][:, 1].max(), 2.1)


BAD = [
    ('kind = "box"\nposition = [1.0, 1.0]\nsize = [1.0, 0.0, 1.0]', "size", "> 0"),
    ('kind = "wall"\npoints = [[0.0, 0.0], [4.0, 0.0]]\nthickness = -0.1\nheight = 1.0',
     "thickness", "> 0"),
    ('kind = "cylinder"\nposition = [1.0, 1.0]\nradius = 0.0\nheight = 1.0', "radius", "> 0"),
    ('kind = "mesh"\nfile = "missing.stl"\nposition = [1.0, 1.0]', "file", "not found"),
    ('kind = "box"\nposition = [1.0, 1.0]\nsize = [1.0, 1.0, 1.0]\ntexture = { image = '
     '"nope.png" }', "texture.image", "not found"),
    ('kind = "box"\nposition = [14.8, 1.0]\nsize = [1.0, 1.0, 1.0]', "position", "bounds"),
    ('kind = "box"\nposition = [0.0, 0.0]\nsize = [0.5, 0.5, 1.0]', "start.mean", "inside"),
    ('kind = "wall"\npoints = [[0.0, 3.0], [4.0, 3.0], [2.0, 5.0], [2.0, 1.0]]\n'
     'thickness = 0.1\nheight = 1.0', "points", "crosses itself"),
    ('kind = "cone"\nposition = [1.0, 1.0]', "kind", "must be one of"),
]


@pytest.mark.parametrize(("body", "key", "reason"), BAD)
def test_bad_obstacles_give_one_line_errors(tmp_path, body, key, reason):
    f = tmp_path / "bad.toml"
    f.write_text(HEAD + "[[obstacles]]\n" + body + "\n")
    with pytest.raises(WorldFileError) as info:
        load_world(f)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(f)) and key in msg and reason in msg, msg


def test_crossing_walls_are_refused_touching_walls_are_not(tmp_path):
    walls = """
    [[obstacles]]
    id = "a"
    kind = "wall"
    points = [[0.0, 2.0], [6.0, 2.0]]
    thickness = 0.1
    height = 1.0
    [[obstacles]]
    id = "b"
    kind = "wall"
    points = [[3.0, {y0}], [3.0, 5.0]]
    thickness = 0.1
    height = 1.0
    """
    assert len(_world(tmp_path, walls.format(y0="2.0")).solids) == 2  # a T: they meet
    with pytest.raises(WorldFileError, match=r"obstacles\[0\]\.points: wall 'a' segment 0 "
                                             r"crosses wall 'b' \(obstacles\[1\]\)"):
        _world(tmp_path, walls.format(y0="1.0"))


def test_binary_texture_is_two_levels_seeded():
    a, b = make_texture("binary", 7), make_texture("binary", 8)
    levels = np.unique(a.reshape(-1, 3), axis=0)
    assert len(levels) == 2 and np.array_equal(a, make_texture("binary", 7))
    bright = (a[..., 0] == levels[:, 0].max()).mean()
    assert abs(bright - 0.5) < 0.05 and not np.array_equal(a, b)  # 64x64 fair coin flips


def test_rover_touching_a_wall_is_a_contact_with_that_wall():
    from robots.odometry import Pose2D
    from trials.sim.simulation import Simulation
    from trials.sim.task import CorridorTask

    world = load_world("wall-corridor")
    with Simulation(world, 240.0) as sim:
        clear_rover = sim.add_rover(Pose2D(5.0, 0.0, 0.0))
        touching = sim.add_rover(Pose2D(8.0, 0.62, 0.0))  # footprint 0.19 m: into y = 0.75
        for _ in range(3):
            sim.step()
        assert sim.contact(touching) == "wall-left" and sim.contact(clear_rover) is None
        task = CorridorTask(world)
        r = clear_rover.spec.footprint_radius
        assert task.clearance(clear_rover, np.array([5.0, 0.0])) == pytest.approx(0.75 - r)


def test_map_and_viewer_draw_the_footprints(tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from trials.viewer.scene import world_commands
    from worlds.mapplot import map_figure

    world = load_world("wall-corridor")
    geo = WorldGeometry(world)
    fig, ax = map_figure(world)
    drawn = [pt.get_xy()[:-1] for pt in ax.patches if isinstance(pt, Polygon)]
    plt.close(fig)
    for fp in geo.solid_footprints:
        assert any(d.shape == fp.polygons[0].shape and np.allclose(d, fp.polygons[0])
                   for d in drawn), fp.id
    paths = [c for c in world_commands(world) if "obstacles" in str(c)]
    assert len(paths) == len(world.solids)


def test_parse_world_text_without_obstacles_is_unchanged():
    default = load_world("bamberger-corridor")
    assert default.solids == () and default.controller == "supervisor"
    with pytest.raises(WorldFileError, match="landmarks"):
        parse_world(HEAD.replace('controller = "tau-balancing"', 'default = "u_c[x]"'))


def test_mutated_obstacle_worlds_load_or_fail_in_one_line():
    """Hypothesis edits of a world with every obstacle kind (values replaced, keys dropped or
    added, numbers scaled): a valid world or one WorldFileError line, never another error."""
    import tomllib
    from hypothesis import given
    from hypothesis import strategies as st
    from test_loaders_properties import SETTINGS, clear_error_or, mutate, to_toml

    base = tomllib.loads(HEAD + MIXED.replace('file = "prism.obj"', 'file = "none.obj"')
                         .replace('{ image = "tex.png", tile = 0.5 }', '"bark"'))

    @SETTINGS
    @given(st.data())
    def check(data):
        text = to_toml(mutate(data.draw, base))
        clear_error_or(parse_world, text, "w.toml", name="w.toml")

    check()


def test_a_recording_of_a_mesh_world_views_and_replays_from_any_folder(tmp_path, monkeypatch,
                                                                        capsys):
    """The recording holds the world file's text; its mesh and image files were looked up in
    the working folder, so `loomlab view` and `replay` failed anywhere but the world's own
    folder ("file 'prism.obj' not found next to the world file")."""
    from trials.cli.main import main

    worlds = tmp_path / "worlds"
    worlds.mkdir()
    world = _mixed(worlds).source
    rec = tmp_path / "rec" / "trial.mcap"
    assert main(["run", "--world", str(world), "--perception", "truth", "--no-video",
                 "--duration", "0.5", "--out", str(tmp_path / "run"), "--record",
                 str(rec)]) == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["view", str(rec), "--html", "v.html"]) == 0
    assert main(["replay", str(rec), "--out", "again.mcap"]) == 0
    assert (elsewhere / "v.html").stat().st_size > 0 and (elsewhere / "again.mcap").exists()
    # moved away from its files, the error says where they were looked for
    (worlds / "prism.obj").rename(worlds / "moved.obj")
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["view", str(rec), "--html", "w.html"])
    err = capsys.readouterr().err
    assert f"file 'prism.obj' not found in {worlds}, the recorded world file's folder" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
