"""``loomlab world import``: Gazebo SDF worlds written here (a straight corridor and an L of
3 x 0.15 x 2.5 m wall boxes, with nested poses) load, and their maps match footprint corners
computed independently from the SDF poses within 1 cm; bad SDF gives one line and exit 1."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trials.cli.main import main
from worlds.geometry import WorldGeometry
from worlds.loader import load_world

WALL = (3.0, 0.15, 2.5)


def _wall(name: str, x: float, y: float, yaw: float, link_pose: str = "0 0 0 0 0 0") -> str:
    """A static wall-box model; the link pose is composed with the model pose."""
    return f"""
    <model name="{name}">
      <static>true</static>
      <pose>{x} {y} 0 0 0 {yaw}</pose>
      <link name="link">
        <pose>{link_pose}</pose>
        <collision name="collision">
          <pose>0 0 1.25 0 0 0</pose>
          <geometry><box><size>{WALL[0]} {WALL[1]} {WALL[2]}</size></box></geometry>
        </collision>
        <visual name="visual">
          <geometry><box><size>{WALL[0]} {WALL[1]} {WALL[2]}</size></box></geometry>
          <material><script><name>Gazebo/Grey</name></script></material>
        </visual>
      </link>
    </model>"""


def _sdf(models: str) -> str:
    return f"""<?xml version="1.0"?>
<sdf version="1.6">
  <world name="test">
    <include><uri>model://sun</uri></include>
    <model name="ground_plane">
      <static>true</static>
      <link name="link"><collision name="collision"><geometry>
        <plane><normal>0 0 1</normal><size>100 100</size></plane>
      </geometry></collision></link>
    </model>{models}
    <model name="rover"><link name="base"><collision name="c"><geometry>
      <box><size>0.3 0.2 0.1</size></box></geometry></collision></link></model>
  </world>
</sdf>
"""


def straight() -> tuple[str, dict[str, tuple[float, float, float]]]:
    """Seven wall pairs along +x, inner faces at y = +-0.75 m: SDF text and each wall's
    (x, y, yaw) of its box centre."""
    walls = {}
    for i in range(7):
        walls[f"left{i}"] = (1.5 + 3 * i, 0.825, 0.0)
        walls[f"right{i}"] = (1.5 + 3 * i, -0.825, 0.0)
    return _sdf("".join(_wall(n, *v) for n, v in walls.items())), walls


#: The L's walls stand in a parent model (a building) at this pose (x, y, yaw): nested poses.
BUILDING = (2.0, 1.0, 0.35)


def _in_building(x: float, y: float) -> tuple[float, float]:
    bx, by, byaw = BUILDING
    return (bx + math.cos(byaw) * x - math.sin(byaw) * y,
            by + math.sin(byaw) * x + math.cos(byaw) * y)


def l_shaped() -> tuple[str, dict[str, tuple[float, float, float]]]:
    """An L turning left after 9 m, its walls nested in a yawed building model; the second
    leg's walls are yawed 90 deg, and the model pose of each is offset by 1 m along its own x,
    undone by the link pose (pose composition). Returns each wall's world (x, y, yaw)."""
    local, text = {}, ""
    for i in range(3):
        local[f"a{i}"] = (1.5 + 3 * i, 0.825, 0.0)
        local[f"b{i}"] = (1.5 + 3 * i, -0.825, 0.0)
    local["b3"] = (10.5, -0.825, 0.0)
    for i in range(3):
        local[f"c{i}"] = (9.075, 2.4 + 3 * i, math.pi / 2)
        local[f"d{i}"] = (10.575, 0.9 + 3 * i, math.pi / 2)
    for n, (x, y, yaw) in local.items():
        if yaw:  # model 1 m further along the wall, link pose -1 m back
            text += _wall(n, x + math.cos(yaw), y + math.sin(yaw), yaw, "-1 0 0 0 0 0")
        else:
            text += _wall(n, x, y, yaw)
    bx, by, byaw = BUILDING
    text = (f'<model name="building"><static>true</static><pose>{bx} {by} 0 0 0 {byaw}</pose>'
            f"{text}</model>")
    walls = {f"building-{n}": (*_in_building(x, y), yaw + BUILDING[2])
             for n, (x, y, yaw) in local.items()}
    return _sdf(text), walls


def l_start_goal() -> tuple[str, ...]:
    """``--start`` and ``--goal`` of the L: entry on the first leg's centre line, goal across
    the second leg at 8 m, in the building's frame."""
    sx, sy = _in_building(0.5, 0.0)
    (g0x, g0y), (g1x, g1y) = _in_building(9.2, 8.0), _in_building(10.6, 8.0)
    return ("--start", f"{sx},{sy},{math.degrees(BUILDING[2])}",
            "--goal", f"{g0x},{g0y},{g1x},{g1y}")


def corners(x: float, y: float, yaw: float) -> np.ndarray:
    """The footprint corners of a wall box from its SDF pose, by explicit trigonometry."""
    hl, hw = WALL[0] / 2, WALL[1] / 2
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[x + c * a - s * b, y + s * a + c * b]
                     for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))])


def hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance from a corner of either set to the nearest corner of the other."""
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(max(d.min(axis=0).max(), d.min(axis=1).max()))


def _import(tmp_path: Path, text: str, *extra: str) -> tuple[int, Path]:
    src = tmp_path / "corridor.world"
    src.write_text(text)
    out = tmp_path / "out" / "corridor.toml"
    return main(["world", "import", str(src), "--out", str(out), *extra]), out


@pytest.mark.parametrize("layout", [straight, l_shaped])
def test_imported_walls_match_the_sdf_poses(tmp_path, capsys, layout):
    text, walls = layout()
    extra = l_start_goal() if layout is l_shaped else ()
    rc, out = _import(tmp_path, text, *extra)
    stdout = capsys.readouterr().out
    assert rc == 0 and out.is_file()
    world = load_world(out)
    fps = {f.id: f.polygons[0] for f in WorldGeometry(world).solid_footprints}
    assert set(fps) == set(walls)
    worst = max(hausdorff(fps[n], corners(*v)) for n, v in walls.items())
    assert worst < 0.01
    assert all(s.top == pytest.approx(2.5) and s.z == pytest.approx(0.0) for s in world.solids)
    # everything else is listed, not dropped
    assert "model 'rover': not static" in stdout and "model://sun" in stdout
    assert "Gazebo/Grey" in stdout and "ground: model 'ground_plane'" in stdout


def test_straight_import_derives_start_and_goal_inside_the_corridor(tmp_path, capsys):
    rc, out = _import(tmp_path, straight()[0])
    assert rc == 0
    world = load_world(out)
    geo = WorldGeometry(world)
    assert world.controller == "tau-balancing"
    mx, my = world.start.mean
    assert mx == pytest.approx(1.0) and my == pytest.approx(0.0, abs=1e-9)  # mid-corridor
    up, down = (geo.cast_ray((mx, my), d).distance for d in ((0, 1), (0, -1)))
    assert up == pytest.approx(0.75) and down == pytest.approx(0.75)
    (gx0, gy0), (gx1, gy1) = world.goal.line
    assert gx0 == gx1 == pytest.approx(20.0) and (gy0, gy1) == pytest.approx((-0.75, 0.75))
    ends = np.array(world.start.entry)
    assert (geo.clearance(ends) > 0.2).all()  # the entry line keeps clear of the walls


def test_mesh_reference_is_converted_when_the_file_exists(tmp_path, capsys):
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(2.0, 1.0, 1.0)).export(tmp_path / "meshes" / "block.stl")
    mesh = """
    <model name="block"><static>true</static><pose>4 0.3 0 0 0 0.5</pose><link name="l">
      <collision name="c"><geometry><mesh><uri>model://meshes/block.stl</uri>
      <scale>0.5 0.5 1</scale></mesh></geometry></collision></link></model>"""
    rc, out = _import(tmp_path, straight()[0].replace("<model name=\"rover\">", mesh
                                                      + "<model name=\"rover\">"))
    assert rc == 0
    world = load_world(out)
    block = next(f for f in WorldGeometry(world).solid_footprints if f.id == "block")
    ref = np.array([[4 + math.cos(0.5) * a - math.sin(0.5) * b,
                     0.3 + math.sin(0.5) * a + math.cos(0.5) * b]
                    for a, b in ((0.5, 0.25), (-0.5, 0.25), (-0.5, -0.25), (0.5, -0.25))])
    assert hausdorff(block.polygons[0], ref) < 1e-6


@pytest.mark.parametrize(("text", "reason"), [
    ("<sdf><world name='x'><model name='a'></world></sdf>", "not XML"),
    ("<sdf version='1.6'><world name='x'><light name='sun'/></world></sdf>", "no <model>"),
    ("<robot name='r'/>", "not an SDF file"),
    (_sdf("""<model name="m"><static>true</static><link name="l"><collision name="c">
     <geometry><mesh><uri>meshes/missing.stl</uri></mesh></geometry></collision></link>
     </model>"""), "mesh file 'meshes/missing.stl' not found"),
    (_sdf("""<model name="m"><static>true</static><link name="l"><collision name="c">
     <geometry><box><size>1e300 0.2 0.2</size></box></geometry></collision></link>
     </model>"""), "box <size> '1e300 0.2 0.2' must hold numbers within ±100000"),
    (_sdf("""<model name="m"><static>true</static><pose>0 1e200 0 0 0 0</pose><link name="l">
     <collision name="c"><geometry><box><size>1 1 1</size></box></geometry></collision></link>
     </model>"""), "<pose> '0 1e200 0 0 0 0' must hold numbers within ±100000"),
    (_sdf('<model name="m">' * 3000 + "</model>" * 3000),
     "models nested more than 50 deep"),  # was a RecursionError, an "internal error"
])
def test_bad_sdf_gives_one_line_and_exit_1(tmp_path, capsys, text, reason):
    with pytest.raises(SystemExit) as info:
        _import(tmp_path, text)
    err = capsys.readouterr().err
    assert info.value.code == 1 and not (tmp_path / "out" / "corridor.toml").exists()
    assert len(err.strip().splitlines()) == 1 and reason in err and "corridor.world" in err


def test_shapes_poses_and_listing_of_other_geometry(tmp_path, capsys):
    """Upright cylinder (pose in degrees), sphere, a box lying on its side (its long axis
    vertical after pitch 90 deg), a tilted box and a polyline: footprints from the SDF poses,
    the last two listed."""
    def model(name: str, pose: str, geometry: str, degrees: bool = False) -> str:
        attr = ' degrees="true"' if degrees else ""
        return (f'<model name="{name}"><static>1</static><pose{attr}>{pose}</pose><link '
                f'name="l"><collision name="c"><geometry>{geometry}</geometry></collision>'
                "</link></model>")

    text = _sdf("".join([
        model("post", "3 2 0.5 0 0 90", "<cylinder><radius>0.2</radius><length>1</length>"
              "</cylinder>", degrees=True),
        model("ball", "5 -2 0.3 0 0 0", "<sphere><radius>0.3</radius></sphere>"),
        model("slab", f"7 1 1 0 {math.pi / 2} 0.3", "<box><size>2 0.5 1</size></box>"),
        model("tilted", "9 0 1 0.2 0 0", "<box><size>1 1 1</size></box>"),
        model("outline", "0 0 0 0 0 0", "<polyline><point>0 0</point></polyline>"),
    ]))
    rc, out = _import(tmp_path, text, "--start", "1,0", "--goal", "10,-3,10,3")
    stdout = capsys.readouterr().out
    assert rc == 0
    world = load_world(out)
    fps = {f.id: f for f in WorldGeometry(world).solid_footprints}
    assert set(fps) == {"post", "ball", "slab"}
    assert fps["post"].circle == ((3.0, 2.0), 0.2) and fps["ball"].circle == ((5.0, -2.0), 0.3)
    c, s = math.cos(0.3), math.sin(0.3)  # pitch 90 deg: body z lies along the yaw, y across
    ref = np.array([[7 + a * c - b * s, 1 + a * s + b * c]
                    for a, b in ((0.5, 0.25), (-0.5, 0.25), (-0.5, -0.25), (0.5, -0.25))])
    assert hausdorff(fps["slab"].polygons[0], ref) < 1e-9
    slab = next(o for o in world.solids if o.id == "slab")
    assert slab.z == pytest.approx(0.0) and slab.top == pytest.approx(2.0)
    assert "model 'tilted' link 'l' collision 'c': box tilted" in stdout
    assert "<polyline> geometry is not converted" in stdout


def _static_model(name: str, pose: str, geometry: str) -> str:
    return (f'<model name="{name}"><static>1</static><pose>{pose}</pose><link name="l">'
            f'<collision name="c"><geometry>{geometry}</geometry></collision></link></model>')


def _with(models: str) -> str:
    """The straight corridor with ``models`` added."""
    return straight()[0].replace('<model name="rover">', models + '<model name="rover">')


@pytest.mark.parametrize(("name", "pose", "geometry", "fields"), [
    ("vault", "5 0 -2 0 0 0", "<box><size>1 1 1</size></box>",
     "top is at z = -1.5 m (its centre at z = -2 m from its composed <pose>s, its vertical "
     "<size> 1 m)"),
    ("pipe", "5 0 -3 0 0 0", "<cylinder><radius>0.2</radius><length>1</length></cylinder>",
     "top is at z = -2.5 m (its centre at z = -3 m from its composed <pose>s, <length> 1 m)"),
    ("rock", "5 0 -1 0 0 0", "<sphere><radius>0.3</radius></sphere>",
     "top is at z = -0.7 m (its centre at z = -1 m from its composed <pose>s, twice its "
     "<radius> 0.6 m)"),
    ("slab", "5 0 -0.5 0 0 0", "<box><size>1 1 1</size></box>", "top is at z = 0 m"),
])
def test_a_shape_wholly_below_the_ground_is_listed_naming_the_shape_and_not_converted(
        tmp_path, capsys, name, pose, geometry, fields):
    """A buried shape (a foundation, a pipe) is nothing a rover meets: it is listed, with the
    fields that put it underground, and the rest of the world is imported. It used to reach
    the loader, whose error named a line of the world file that was never written
    (``out/corridor.toml:167: obstacles[14].size: ...``), and a buried sphere was written
    resting on the ground."""
    rc, out = _import(tmp_path, _with(_static_model(name, pose, geometry)))
    stdout = capsys.readouterr().out
    assert rc == 0
    ids = [o.id for o in load_world(out).solids]
    assert name not in ids and len(ids) == 14  # the straight corridor's walls, all of them
    assert (f"model {name!r} link 'l' collision 'c': the " in stdout
            and "lies wholly below the ground, not converted" in stdout and fields in stdout)
    assert "lies wholly below the ground, not converted" in out.read_text()  # its comments


def test_a_sphere_reaching_below_the_ground_is_lifted_onto_it_and_listed(tmp_path, capsys):
    rc, out = _import(tmp_path, _with(_static_model("rock", "5 0 0.1 0 0 0",
                                                    "<sphere><radius>0.3</radius></sphere>")))
    assert rc == 0
    rock = next(o for o in load_world(out).solids if o.id == "rock")
    assert rock.z == 0.0 and rock.radius == pytest.approx(0.3)
    assert "model 'rock' link 'l' collision 'c': reaches below the ground (z < 0): lifted by " \
           "0.2 m to rest on it" in capsys.readouterr().out


def test_a_converted_world_the_loader_refuses_names_the_sdf_file_not_the_unwritten_one(
        tmp_path, capsys):
    posts = "".join(_static_model(f"post{i}", f"{30 + 0.5 * i} 5 0.5 0 0 0",
                                  "<cylinder><radius>0.1</radius><length>1</length></cylinder>")
                    for i in range(500))
    with pytest.raises(SystemExit):
        _import(tmp_path, _with(posts), "--start", "1,0", "--goal", "20,-1,20,1")
    err = capsys.readouterr().err.strip()
    assert err == (f"loomlab world: error: {tmp_path / 'corridor.world'}: the converted world "
                   f"fails the loader's checks and is not written to "
                   f"{tmp_path / 'out' / 'corridor.toml'}: obstacles: at most 500 obstacles, "
                   f"got 514")


def test_a_loader_key_of_an_imported_world_names_its_shape():
    from worlds.cli import _imported_key
    from worlds.solids import Solid, Texture

    solids = (Solid("vault", "box", Texture("binary", 1, 3.0), (0.0, 0.0), size=(1, 1, 1)),)
    assert _imported_key("obstacles[0].size", solids) == "obstacles[0].size (shape 'vault')"
    assert _imported_key("obstacles[3].size", solids) == "obstacles[3].size"
    assert _imported_key("bounds.x", solids) == "bounds.x"


@pytest.mark.parametrize(("mesh", "pose", "listed"), [
    # a foundation slab, its top 0.5 m under the ground
    ("box", "5 0 -1 0 0 0", "lies wholly below the ground, not converted: its top is at "
                            "z = -0.5 m"),
    # a vertical sheet: one triangle standing upright, no area seen from above
    ("sheet", "5 0 0 0 0 0", "its footprint has no area (a vertical sheet or a line), not "
                             "converted"),
])
def test_a_mesh_a_rover_cannot_meet_or_without_a_footprint_is_listed(tmp_path, capsys, mesh,
                                                                     pose, listed):
    import trimesh

    (tmp_path / "meshes").mkdir()
    shape = (trimesh.creation.box(extents=(1.0, 1.0, 1.0)) if mesh == "box" else
             trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0.5, 0, 1]], [[0, 1, 2]]))
    shape.export(tmp_path / "meshes" / f"{mesh}.stl")
    rc, out = _import(tmp_path, _with(_static_model(
        mesh, pose, f"<mesh><uri>meshes/{mesh}.stl</uri></mesh>")))
    stdout = capsys.readouterr().out
    assert rc == 0
    ids = [o.id for o in load_world(out).solids]
    assert mesh not in ids and len(ids) == 14
    assert f"model {mesh!r} link 'l' collision 'c': mesh 'meshes/{mesh}.stl'" in stdout
    assert listed in stdout and "Traceback" not in stdout


def test_a_model_named_leader_is_imported_under_another_id(tmp_path, capsys):
    """``leader`` is the leader rover's id in a world file: the import failed on the loader's
    "'leader' is reserved"; the importer renames it as it renames duplicates."""
    rc, out = _import(tmp_path, _with(_static_model("leader", "6 -2 0.5 0 0 0",
                                                    "<box><size>1 1 1</size></box>")))
    assert rc == 0
    ids = {o.id for o in load_world(out).solids}
    assert "leader-2" in ids and "leader" not in ids


def _import_solids(tmp_path: Path, models: str) -> dict:
    """The solids :func:`worlds.sdf.import_sdf` makes of the straight corridor with
    ``models`` added, by id."""
    from worlds.sdf import import_sdf

    src = tmp_path / "extra.world"
    src.write_text(_with(models))
    return {s.id: s for s in import_sdf(src).solids}


def _box_corners(solid) -> np.ndarray:
    from worlds.solids import footprint

    return footprint(solid).polygons[0]


def test_a_pose_in_degrees_turns_a_box(tmp_path):
    """``<pose degrees="true">``: yaw 90 (degrees) turns a 2 x 0.5 m box's long side along
    world y, so its corners are (4 +- 0.25, 2 +- 1); read as 90 rad it would lie at another
    angle."""
    solids = _import_solids(tmp_path, (
        '<model name="crate"><static>1</static><pose degrees="true">4 2 0.5 0 0 90</pose>'
        '<link name="l"><collision name="c"><geometry><box><size>2 0.5 1</size></box>'
        "</geometry></collision></link></model>"))
    ref = np.array([[4.25, 3.0], [3.75, 3.0], [3.75, 1.0], [4.25, 1.0]])
    assert hausdorff(_box_corners(solids["crate"]), ref) < 1e-9


def test_a_collision_pose_is_taken_in_its_link_frame(tmp_path):
    """Poses compose parent first: the link stands at (11, 3), yawed 90 deg, and its
    collision 1 m along the link's own x, i.e. along world +y: the box's centre is (11, 4),
    its 1 m length along world y (corners (11 +- 0.2, 4 +- 0.5)). Composed the other way
    round the box would stand at (12, 3)."""
    solids = _import_solids(tmp_path, (
        '<model name="cabinet"><static>1</static><pose>10 3 0 0 0 0</pose>'
        f'<link name="l"><pose>1 0 0 0 0 {math.pi / 2}</pose><collision name="c">'
        "<pose>1 0 0.5 0 0 0</pose><geometry><box><size>1 0.4 1</size></box></geometry>"
        "</collision></link></model>"))
    box = solids["cabinet"]
    assert box.position == pytest.approx((11.0, 4.0), abs=1e-12)
    ref = np.array([[11.2, 4.5], [10.8, 4.5], [10.8, 3.5], [11.2, 3.5]])
    assert hausdorff(_box_corners(box), ref) < 1e-9
    assert box.z == pytest.approx(0.0) and box.top == pytest.approx(1.0)


def test_a_box_reaching_below_the_ground_keeps_only_its_part_above_it(tmp_path):
    """A 1 m cube centred at z = 0.25 spans z = -0.25 ... 0.75: imported, it stands on the
    ground (z = 0) and reaches up to 0.75 m, not 1 m."""
    solids = _import_solids(tmp_path, _static_model("plinth", "14 3 0.25 0 0 0",
                                                    "<box><size>1 1 1</size></box>"))
    plinth = solids["plinth"]
    assert plinth.z == 0.0 and plinth.top == pytest.approx(0.75, abs=1e-12)
