"""World files: the schema, the bundled worlds, plans, scaling, and malformed-file errors."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from worlds.geometry import WorldGeometry
from worlds.loader import DEFAULT_WORLD, list_worlds, load_world, world_path
from worlds.schema import WorldFileError, parse_plan, parse_world
from worlds.tables import SCALE_RANGE, locate_key
from worlds.types import Primitive

CORRIDOR = world_path("bamberger-corridor")


# ----------------------------------------------------------------------------- bundled worlds


def test_bundled_worlds_load_and_default_is_listed():
    names = list_worlds()
    assert DEFAULT_WORLD == "bamberger-corridor"
    assert {"bamberger-corridor", "test-corridor", "open-field-pole"} <= set(names)
    for name in names:
        w = load_world(name)
        assert w.name == name and w.scale == 1.0
        # supervised worlds steer by a plan over landmarks; tau-balancing worlds by their walls
        assert (w.landmarks and w.plan) if w.controller == "supervisor" else w.solids


def test_corridor_reconstructs_fig1_as_the_paper_describes():
    w = load_world("bamberger-corridor")
    geo = WorldGeometry(w)
    pole, vine = w.landmark("pole"), w.landmark("vine")
    # The pole is near x = 9 m; vine and pole are passed on the right (bats pass them "from
    # the left"); u_c[pole] keeps the pole on the right.
    assert abs(pole.position[0] - 9.0) <= 0.5
    assert pole.side == -1 and vine.side == -1
    assert w.plan[0] == Primitive("u_c", ("pole",), -1)
    assert [str(p) for p in w.plan] == ["u_c[pole]", "u_d[b,c]", "u_d[c,d]", "u_d[d,e]"]
    assert [str(p) for p in w.leader_plan][:2] == ["u_f[leader]", "u_d[b,c]"]
    assert w.leader_plan[0].side == 0 and all(p.side == 1 for p in w.plan[1:])
    # Features a, b, c, d, e are on the wood edge (within 0.5 m of it), woods on +y.
    for fid in "abcde":
        lm = w.landmark(fid)
        assert lm.kind in ("tree", "branch") and lm.side == 1
        assert geo.distance_to_wood_edge(np.array([lm.position]))[0] < 0.5
    assert geo.in_woods(np.array([[9.0, 8.0]]))[0] and not geo.in_woods(np.array([[9.0, 0.0]]))[0]
    # Open space between the pole and the woods: at least 3 m.
    assert w.wood_edge.y_at(9.0) - pole.position[1] - pole.radius >= 3.0
    # The edge is concave seen from the corridor: its middle recedes beyond the chord of its ends.
    pts = np.asarray(w.wood_edge.points)
    assert w.wood_edge.y_at(8.0) > max(pts[0, 1], pts[-1, 1]) + 1.5
    # Paths span x in [0, 12]: entry across x = 0, goal line at x = 12.
    assert {p[0] for p in w.start.entry} == {0.0} and {p[0] for p in w.goal.line} == {12.0}
    # The numbers the paper does give (Sec. 3.3): mean bat speed and the intersubjective
    # distance under which pairs are analysed.
    assert w.vehicle.speed == pytest.approx(10.17) and w.vehicle.intersubjective_distance == 10.0


def test_scenery_is_deterministic_inside_the_woods_and_clear_of_landmarks():
    a, b = load_world("bamberger-corridor"), load_world("bamberger-corridor")
    assert a.scenery == b.scenery and len(a.scenery) >= 10
    geo = WorldGeometry(a, include_scenery=False)
    centres = np.array([s.position for s in a.scenery])
    assert geo.in_woods(centres).all()
    for s in a.scenery:
        ids, clearance = geo.nearest(np.array([s.position]), include_woods=False)
        assert clearance[0] - s.radius >= 1.5 - 1e-9, (s.id, ids[0])


def test_test_corridor_and_open_field():
    c = load_world("test-corridor")
    left = [lm for lm in c.landmarks if lm.side == 1]
    right = [lm for lm in c.landmarks if lm.side == -1]
    assert len(left) == len(right) == 10
    assert {lm.position[1] for lm in left} == {2.5} and {lm.position[1] for lm in right} == {-2.5}
    assert c.wood_edge is None and c.scenery == ()
    f = load_world("open-field-pole")
    assert [lm.id for lm in f.landmarks] == ["pole"] and f.plan == (
        Primitive("u_c", ("pole",), -1),
    )


def test_scale_multiplies_every_length_and_keeps_time_to_transit():
    w1 = load_world("bamberger-corridor")
    w = load_world("bamberger-corridor", scale=0.05)
    assert w.scale == 0.05
    for a, b in zip(w1.landmarks, w.landmarks, strict=True):
        assert b.position == pytest.approx((a.position[0] * 0.05, a.position[1] * 0.05))
        assert b.radius == pytest.approx(a.radius * 0.05)
        assert b.height == pytest.approx(a.height * 0.05)
    for a, b in zip(w1.scenery, w.scenery, strict=True):
        assert b.position == pytest.approx((a.position[0] * 0.05, a.position[1] * 0.05))
    assert w.vehicle.speed == pytest.approx(10.17 * 0.05)
    assert w.start.position_std == pytest.approx(0.6 * 0.05)
    assert w.start.heading_std == pytest.approx(w1.start.heading_std)  # angles never scale
    assert w.bounds.x_max == pytest.approx(18.0 * 0.05)
    tau1 = (w1.landmark("pole").position[0] - w1.start.mean[0]) / w1.vehicle.speed
    tau = (w.landmark("pole").position[0] - w.start.mean[0]) / w.vehicle.speed
    assert tau == pytest.approx(tau1, rel=1e-12)
    back = w.at_scale(1.0)
    for lm, l1 in zip(back.landmarks, w1.landmarks, strict=True):
        assert lm.position == pytest.approx(l1.position) and lm.radius == pytest.approx(l1.radius)
    with pytest.raises(ValueError, match="scale"):
        load_world("bamberger-corridor", scale=-1.0)
    # the documented range of scales, both ends included, and nothing beyond either
    lo, hi = SCALE_RANGE
    assert load_world("bamberger-corridor", scale=hi).scale == hi
    assert load_world("bamberger-corridor", scale=lo).scale == lo
    for bad in (hi * 1.01, lo / 1.01):
        with pytest.raises(ValueError, match=r"scale must be in \["):
            load_world("bamberger-corridor", scale=bad)


def test_start_sampling_matches_the_gaussian_entry_model():
    w = load_world("bamberger-corridor")
    rng = np.random.default_rng(7)
    pos, head = w.start.sample(rng, 20000)
    assert np.allclose(pos[:, 0], 0.0)  # on the entry line x = 0
    assert pos[:, 1].min() >= -1.0 and pos[:, 1].max() <= 3.2
    # Clipping to the segment (mean 1.5 m, ends 2.5 and 1.7 m away) barely touches 0.6 m std.
    assert abs(pos[:, 1].mean() - 1.5) < 0.02
    assert abs(pos[:, 1].std() - 0.6) / 0.6 < 0.03
    assert abs(np.degrees(head.std()) - 5.0) / 5.0 < 0.03
    again, _ = w.start.sample(np.random.default_rng(7), 20000)
    assert np.array_equal(pos, again)


def test_goal_line_crossing():
    g = load_world("bamberger-corridor").goal
    assert g.crossed((11.9, 1.0), (12.1, 1.0))
    assert not g.crossed((11.0, 1.0), (11.9, 1.0))
    assert not g.crossed((11.9, 20.0), (12.1, 20.0))  # beyond the segment's ends


def test_geometry_imports_without_pybullet_or_opencv():
    code = (
        "import sys, worlds.geometry, worlds.loader;"
        "worlds.geometry.WorldGeometry(worlds.loader.load_world());"
        "print(sorted(m for m in ('pybullet', 'cv2') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------------------------------- plans


def _lms():
    w = load_world("bamberger-corridor")
    return w.landmarks_by_id


def test_plan_parsing_sides_and_overrides():
    lms = _lms()
    assert parse_plan("u_c[pole] → u_d[ b , c ]", lms) == (
        Primitive("u_c", ("pole",), -1),
        Primitive("u_d", ("b", "c"), 1),
    )
    assert parse_plan("u_c[pole]@left", lms)[0].side == 1
    assert parse_plan("u_f[leader]", lms) == (Primitive("u_f", ("leader",), 0),)


@pytest.mark.parametrize(
    ("plan", "words"),
    [
        ("u_x[pole]", "unknown law"),
        ("u_d[pole]", "takes 2"),
        ("u_f[pole]", "literal 'leader'"),
        ("u_d[pole,b]", "different sides"),
        ("u_c[zz]", "missing landmark 'zz'"),
        ("u_c[pole] -> ", "not LAW"),
        ("u_c[pole]@up", "@left or @right"),
    ],
)
def test_plan_errors_say_what_is_wrong(plan, words):
    with pytest.raises(ValueError, match=words.replace("[", r"\[")):
        parse_plan(plan, _lms())


# ----------------------------------------------------------------------- malformed world files


def _line_of(text: str, needle: str, occurrence: int = 1) -> int:
    lines = [i for i, line in enumerate(text.splitlines(), 1) if needle in line]
    return lines[occurrence - 1]


def _write_variant(tmp_path: Path, old: str, new: str, count: int = 1) -> tuple[Path, str]:
    text = CORRIDOR.read_text()
    assert old in text, old
    text = text.replace(old, new, count)
    path = tmp_path / "broken-world.toml"
    path.write_text(text)
    return path, text


def _load_error(path: Path) -> WorldFileError:
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    err = info.value
    assert isinstance(err, ValueError)
    assert str(path) in str(err) and err.path == str(path)
    return err


# Each case: (old text, new text, expected key, words in the reason, text on the expected line).
MALFORMED = {
    "unknown key": (
        "visual = { seed = 103 }",
        "visual = { seed = 103 }\ncolour_temperature = 3",
        "landmarks[2].colour_temperature",
        "unknown key",
        "colour_temperature = 3",
    ),
    "wrong type": (
        "radius = 0.15\n",
        'radius = "thick"\n',
        "landmarks[2].radius",
        "must be a number, got a string",
        'radius = "thick"',
    ),
    "negative radius": (
        "radius = 0.15\n",
        "radius = -0.15\n",
        "landmarks[2].radius",
        "must be > 0, got -0.15",
        "radius = -0.15",
    ),
    "overlapping landmarks": (
        "position = [9.0, 0.0]",
        "position = [4.1, 0.5]",
        "landmarks[2].position",
        "'pole' overlaps landmark 'vine'",
        "position = [4.1, 0.5]",
    ),
    "plan names a missing landmark": (
        'default = "u_c[pole] -> u_d[b,c]',
        'default = "u_c[pole] -> u_d[b,zz]',
        "plan.default",
        "missing landmark 'zz'",
        'default = "u_c[pole] -> u_d[b,zz]',
    ),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_file_names_file_key_reason_and_line(tmp_path, case):
    old, new, key, words, line_text = MALFORMED[case]
    path, text = _write_variant(tmp_path, old, new)
    err = _load_error(path)
    assert err.key == key and f": {key}: " in str(err)
    assert words in err.reason
    assert err.line == _line_of(text, line_text)
    assert f"{path}:{err.line}: " in str(err)


def test_more_malformed_cases(tmp_path):
    cases = [
        ('[bounds]\n', '[bonds]\nx = 1\n[bounds]\n', "bonds", "unknown key"),
        ("id = \"vine\"", 'id = "pole"', "landmarks[2].id", "duplicate landmark id 'pole'"),
        ('kind = "vine"', 'kind = "liana"', "landmarks[1].kind", "must be one of"),
        ("position = [4.0, 0.5]", "position = [4.0]", "landmarks[1].position", "[x, y]"),
        ("mean = [0.0, 1.5]", "mean = [0.5, 1.5]", "start.mean", "entry line"),
        ("[2.0, 3.7], [4.0, 4.5]", "[2.0, 3.7], [1.0, 4.5]", "wood_edge.points[3]", "increase"),
        # a vertical step (two points at one x) is no edge y(x) either
        ("[2.0, 3.7], [4.0, 4.5]", "[2.0, 3.7], [2.0, 4.5]", "wood_edge.points[3]",
         "increase strictly"),
        # the pole (r = 0.15) 0.18 m from the vine (r = 0.05): they overlap by 0.02 m, which
        # only both radii together show
        ("position = [9.0, 0.0]", "position = [4.0, 0.68]", "landmarks[2].position",
         "'pole' overlaps landmark 'vine' (landmarks[1]) by 0.02 m"),
        ("visual = { seed = 102, sway", "visual = { seed = 102, twigs = 2, sway",
         "landmarks[1].visual.twigs", "unknown key"),
        ("height = 6.0\n", "height = true\n", "landmarks[2].height", "a boolean"),
        ('side = "right"\n', 'side = "up"\n', "landmarks[1].side", "must be one of left, right"),
        ('default = "u_c[pole]', 'default = "u_f[pole]', "plan.default", "'leader'"),
    ]  # fmt: skip
    for old, new, key, words in cases:
        path, text = _write_variant(tmp_path, old, new)
        err = _load_error(path)
        assert err.key == key, (old, str(err))
        assert words in err.reason, str(err)
        assert err.line is not None and 1 <= err.line <= len(text.splitlines())


def test_syntax_error_gives_the_line(tmp_path):
    path, text = _write_variant(tmp_path, "radius = 0.15\n", "radius = 0.15 0.2\n")
    err = _load_error(path)
    assert err.line == _line_of(text, "radius = 0.15 0.2") and "TOML syntax" in err.reason
    assert err.key == "radius"


def test_missing_required_key_points_at_its_table(tmp_path):
    path, text = _write_variant(tmp_path, "line = [[12.0, -5.0], [12.0, 10.0]]", "")
    err = _load_error(path)
    assert err.key == "goal.line" and "required" in err.reason
    assert err.line == _line_of(text, "[goal]")


def test_unknown_world_and_missing_file():
    with pytest.raises(ValueError, match="bundled worlds: .*bamberger-corridor"):
        load_world("no-such-world")
    with pytest.raises(FileNotFoundError):
        load_world("/nonexistent/world.toml")


def test_locate_key_follows_tables_and_arrays():
    text = 'name = "x"\n[a]\nb = 1\n[[l]]\nid = "p"\n[[l]]\nid = "q"\nv = { s = 1 }\n'
    assert locate_key(text, ("name",)) == 1
    assert locate_key(text, ("a", "b")) == 3
    assert locate_key(text, ("l", 1, "id")) == 7
    assert locate_key(text, ("l", 1, "v", "s")) == 8
    assert locate_key(text, ("l", 0, "zz")) == 4
    assert locate_key(text, ("nope",)) is None


def test_parse_world_from_text_scales_and_names_string_source():
    w = parse_world(CORRIDOR.read_text(), scale=2.0)
    assert w.source is None and w.landmark("pole").position == (18.0, 0.0)
    assert math.isclose(w.landmark("pole").radius, 0.3)


def test_entry_mean_beyond_the_segment_reports_its_distance_to_the_segment(tmp_path):
    """The entry runs (0, -1) to (0, 3.2): a mean at (0, 4.8) lies on the segment's line but
    1.6 m past its end, which the message says (the distance to the line would be 0)."""
    path, _ = _write_variant(tmp_path, "mean = [0.0, 1.5]", "mean = [0.0, 4.8]")
    err = _load_error(path)
    assert err.key == "start.mean" and "1.6 m off it" in err.reason, str(err)
    path, _ = _write_variant(tmp_path, "mean = [0.0, 1.5]", "mean = [0.3, -1.4]")
    assert "0.5 m off it" in _load_error(path).reason  # (0.3, -0.4) from the end (0, -1)


def test_a_misspelt_plan_key_lists_every_plan_key():
    """[plan] keys read only in some files (leader, default) are listed as allowed too: the
    test corridor has no leader plan, and the wall corridor neither plan."""
    text = world_path("test-corridor").read_text().replace("[plan]\n",
                                                           '[plan]\ncontroler = "x"\n', 1)
    with pytest.raises(WorldFileError) as e:
        parse_world(text)
    assert e.value.key == "plan.controler"
    assert "allowed here: controller, default, leader" in e.value.reason
