"""``loomlab world list|show|import``: output, the map PNG, the start view, the imported
world file, and errors."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.cli_helpers import fail, file_size_limit
from trials.cli.main import main
from worlds.loader import load_world


def test_world_list_names_every_bundled_world(capsys):
    assert main(["world", "list"]) == 0
    out = capsys.readouterr().out
    assert "bamberger-corridor (default)" in out
    assert "test-corridor" in out and "open-field-pole" in out


def test_world_show_prints_landmarks_and_plan(capsys):
    assert main(["world", "show", "bamberger-corridor", "--scale", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "bamberger-corridor (scale 0.5)" in out
    assert "pole   pole    at (4.5, 0) m, radius 0.075 m" in out
    assert "plan: u_c[pole] -> u_d[b,c] -> u_d[c,d] -> u_d[d,e]" in out
    assert "leader plan: u_f[leader] -> u_d[b,c]" in out


def test_world_show_draws_a_map(tmp_path, capsys):
    out_png = tmp_path / "maps" / "corridor.png"
    assert main(["world", "show", "bamberger-corridor", "--out", str(out_png)]) == 0
    assert f"map written to {out_png}" in capsys.readouterr().out
    img = cv2.imread(str(out_png))
    assert img is not None and img.shape[1] >= 900 and img.shape[0] >= 500
    assert img.std() > 10  # not a blank canvas


def test_world_show_renders_the_start_view(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LOOMLAB_CACHE_DIR", str(tmp_path / "cache"))
    out_png = tmp_path / "view.png"
    assert main(["world", "show", "open-field-pole", "--view", str(out_png)]) == 0
    img = cv2.imread(str(out_png))
    assert img.shape == (240, 320, 3)
    # The pole is 10 m ahead and 1.5 m to the right: a non-sky column right of centre.
    sky = (img[:60] > 245).all(axis=2)
    assert (~sky[:, 160:230]).any() and sky[:, :100].all()


def _view(tmp_path, name: str, *args: str):
    out_png = tmp_path / f"{Path(name).stem}{'-'.join(args)}.png"
    assert main(["world", "show", name, "--view", str(out_png), *args]) == 0
    return cv2.imread(str(out_png)).astype(int)


def _ground_rows(img) -> int:
    """How many of the image's bottom rows show something in every pixel (no white sky)."""
    sky = (img > 240).all(axis=2)
    n = 0
    while n < img.shape[0] and not sky[-1 - n].any():
        n += 1
    return n


def test_the_start_view_of_a_small_world_shows_the_near_ground(tmp_path, monkeypatch,
                                                               capsys):
    """``wall-corridor`` at scale 0.02 (bounds.x [-0.04, 0.44] m, eye height 5 mm) is the
    scale-1 view: the near ground shows down to the bottom row. With the near plane fixed at
    0.05 m, 4 cm of ground in front of the eye was clipped and the bottom 92 rows were sky."""
    monkeypatch.setenv("LOOMLAB_CACHE_DIR", str(tmp_path / "cache"))
    full, small = _view(tmp_path, "wall-corridor"), _view(tmp_path, "wall-corridor",
                                                         "--scale", "0.02")
    assert _ground_rows(full) >= 100 and _ground_rows(small) >= 100
    assert (np.abs(full - small).max(axis=2) > 30).mean() < 0.02


def test_a_miniature_world_files_start_view_shows_the_near_ground(tmp_path, monkeypatch,
                                                                 capsys):
    """A world file (scale 1) with a short bounds.x and a 1 cm eye height: the ground in front
    of the eye, at 2.4 cm and beyond, shows (the bounds' length never mattered; the eye
    height below the fixed 0.05 m near plane did: the bottom rows were sky)."""
    monkeypatch.setenv("LOOMLAB_CACHE_DIR", str(tmp_path / "cache"))
    world = tmp_path / "tabletop.toml"
    world.write_text(
        'name = "tabletop"\ndescription = "a miniature world"\n\n[bounds]\nx = [-0.1, 0.5]\n'
        'y = [-0.2, 0.2]\n\n[start]\nentry = [[0.0, -0.05], [0.0, 0.05]]\nmean = [0.0, 0.0]\n'
        'position_std = 0.01\nheading_deg = 0.0\nheading_std_deg = 1.0\neye_height = 0.01\n'
        '\n[goal]\nline = [[0.4, -0.2], [0.4, 0.2]]\n\n[[obstacles]]\nid = "block"\n'
        'kind = "box"\nposition = [0.3, 0.1]\nsize = [0.05, 0.05, 0.05]\n\n'
        '[plan]\ncontroller = "tau-balancing"\n')
    img = _view(tmp_path, str(world))
    assert _ground_rows(img) >= 110


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["world", "show", "no-such-world"], "unknown world 'no-such-world'"),
        (["world", "show", "bamberger-corridor", "--scale", "-2"], "--scale must be a positive"),
        (["world", "show", "/nonexistent/w.toml"], "does not exist"),
    ],
)
def test_world_show_errors_exit_1_with_a_message(argv, words, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 1
    assert words in capsys.readouterr().err


# -- list -----------------------------------------------------------------------------------


def test_world_list_gives_each_world_with_its_description_in_name_order(capsys):
    """Pins: a line with each bundled world's name, in alphabetical order, then its
    description indented by four spaces; "(default)" marks the default world alone."""
    assert main(["world", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    heads, descriptions = lines[0::2], lines[1::2]
    names = [h.removesuffix(" (default)") for h in heads]
    assert len(heads) == len(descriptions) >= 7 and names == sorted(names)
    assert [h for h in heads if h.endswith("(default)")] == ["bamberger-corridor (default)"]
    assert all(not h.startswith(" ") for h in heads)
    assert all(d.startswith("    ") and d.strip() for d in descriptions)
    i = names.index("open-field-pole")
    assert descriptions[i] == "    open field with a single pole, for circling tests"


def test_world_without_an_action_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["world"])
    assert info.value.code == 2
    assert "the following arguments are required: ACTION" in capsys.readouterr().err


# -- show -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("value", "shown"), [("0", "0.0"), ("-0.5", "-0.5"), ("inf", "inf"),
                                              ("nan", "nan")])
def test_a_scale_that_is_not_a_positive_number_is_refused_in_one_line(capsys, value, shown):
    fail(capsys, ["world", "show", "open-field-pole", "--scale", value],
         f"--scale must be a positive number, got {shown}")


@pytest.mark.parametrize(("option", "name"), [("--out", "map.jpg"), ("--view", "view.svg"),
                                              ("--view", "view")])
def test_a_png_output_with_another_suffix_is_refused_before_any_work(tmp_path, capsys, option,
                                                                    name):
    """Pins: --out and --view must end in .png, checked before the world is even loaded (an
    unknown world is not the error named)."""
    path = tmp_path / name
    fail(capsys, ["world", "show", "no-such-world", option, str(path)],
         f"{option} {path}: must end in .png")
    assert list(tmp_path.iterdir()) == []


def test_show_with_view_alone_writes_the_view_says_so_and_draws_no_map(tmp_path, monkeypatch,
                                                                      capsys):
    """Pins: the summary, then "start view written to PATH" last, with the PNG (in a new
    folder) a 320 x 240 image and nothing else written; no map without --out."""
    monkeypatch.setenv("LOOMLAB_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "views" / "start.png"
    assert main(["world", "show", "open-field-pole", "--view", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("open-field-pole (scale 1): open field with a single pole, for "
                        "circling tests")
    assert lines[-1] == f"start view written to {out}"
    assert not any(line.startswith("map written") for line in lines)
    assert [p.name for p in out.parent.iterdir()] == ["start.png"]
    assert cv2.imread(str(out)).shape == (240, 320, 3)


def test_a_start_view_that_fails_half_way_keeps_the_earlier_png(tmp_path, monkeypatch, capsys):
    """Pins: the view is written under a temporary name and renamed: a write that fails part
    of the way (the file system refuses to grow the file) leaves the earlier view as it was
    and no temporary file, and the one error line names the --view path."""
    monkeypatch.setenv("LOOMLAB_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "views" / "start.png"
    argv = ["world", "show", "open-field-pole", "--view", str(out)]
    assert main(argv) == 0
    earlier = out.read_bytes()
    with file_size_limit(len(earlier) // 2):
        fail(capsys, argv, f"could not write the view to {out}")
    assert out.read_bytes() == earlier
    assert [p.name for p in out.parent.iterdir()] == ["start.png"]


# -- import ---------------------------------------------------------------------------------

#: a static crate (a 1 x 0.5 x 1 m box at (4, 0.5)), a moving cart, and no ground plane
HALL = """<?xml version="1.0"?>
<sdf version="1.6">
  <world name="hall">
    <model name="crate">
      <static>true</static>
      <pose>4 0.5 0 0 0 0</pose>
      <link name="l"><collision name="c"><pose>0 0 0.5 0 0 0</pose>
        <geometry><box><size>1 0.5 1</size></box></geometry></collision></link>
    </model>
    <model name="cart"><link name="base"><collision name="c"><geometry>
      <box><size>0.3 0.2 0.1</size></box></geometry></collision></link></model>
  </world>
</sdf>
"""

#: the hall's start and goal (its crate blocks the corridor a derived start would need)
HALL_START_GOAL = ("--start", "0,0", "--goal", "8,-2,8,2")


def _hall(tmp_path: Path) -> Path:
    src = tmp_path / "sdf" / "hall.world"
    src.parent.mkdir(exist_ok=True)
    src.write_text(HALL, encoding="utf-8")
    return src


def test_import_prints_what_it_converted_and_skipped_and_writes_file_dot_toml(tmp_path,
                                                                              capsys):
    """Pins the report, line by line (one box converted; the cart and the missing ground
    plane listed), and the default --out: FILE with the suffix .toml, next to FILE."""
    src = _hall(tmp_path)
    assert main(["world", "import", str(src), *HALL_START_GOAL]) == 0
    out = tmp_path / "sdf" / "hall.toml"
    assert capsys.readouterr().out.splitlines() == [
        "converted 1:",
        "  model 'crate' link 'l' collision 'c': box -> crate",
        "ground: none in the file (the default ground)",
        "not converted 2:",
        "  model 'cart': not static (a moving model)",
        "  no ground plane: the default ground is used",
        f"world written to {out}",
    ]
    assert sorted(p.name for p in out.parent.iterdir()) == ["hall.toml", "hall.world"]
    world = load_world(out)
    [crate] = world.solids
    assert (crate.id, crate.kind, crate.position, crate.size) == ("crate", "box", (4.0, 0.5),
                                                                  (1.0, 0.5, 1.0))


def test_import_start_goal_and_name_reach_the_world_file(tmp_path, capsys):
    """Pins: --start X,Y,HEADING_DEG (heading 0 when left out), --goal X0,Y0,X1,Y1 as the
    line from (X0, Y0) to (X1, Y1), --name as the world's name."""
    src = _hall(tmp_path)
    out = tmp_path / "a.toml"
    assert main(["world", "import", str(src), "--out", str(out), "--start", "0.5,-0.25,30",
                 "--goal", "8,-2,9,2", "--name", "hall-b"]) == 0
    world = load_world(out)
    assert world.name == "hall-b"
    assert world.start.mean == pytest.approx((0.5, -0.25))
    assert world.start.heading == pytest.approx(math.radians(30))
    assert world.goal.line == ((8.0, -2.0), (9.0, 2.0))
    assert main(["world", "import", str(src), "--out", str(out), *HALL_START_GOAL]) == 0
    assert load_world(out).start.heading == 0.0


@pytest.mark.parametrize(("option", "value", "counts"), [
    ("--start", "1", "2 or 3"), ("--start", "1,2,3,4", "2 or 3"), ("--start", "1,nan", "2 or 3"),
    ("--goal", "8,-2,8", "4"), ("--goal", "8,-2,8,inf", "4"), ("--goal", "8,a,8,2", "4")])
def test_import_start_and_goal_must_be_so_many_finite_numbers(tmp_path, capsys, option, value,
                                                              counts):
    src = _hall(tmp_path)
    fail(capsys, ["world", "import", str(src), "--out", str(tmp_path / "w.toml"),
                  f"{option}={value}"],
         f"{option} must be {counts} comma-separated numbers, got {value!r}")
    assert not (tmp_path / "w.toml").exists()


@pytest.mark.parametrize("kind", ["suffix", "default-is-a-folder"])
def test_import_output_is_checked_before_the_sdf_is_read(tmp_path, capsys, kind):
    """Pins: --out must end in .toml; the default output (FILE.toml) is checked like a given
    one. Both before the SDF file is read: it does not even exist here."""
    src = tmp_path / "hall.world"
    if kind == "suffix":
        out = tmp_path / "hall.txt"
        fail(capsys, ["world", "import", str(src), "--out", str(out)],
             f"--out {out}: must end in .toml")
    else:
        (tmp_path / "hall.toml").mkdir()
        fail(capsys, ["world", "import", str(src)],
             f"--out {tmp_path / 'hall.toml'}: is a folder, not a file")
    assert [p.name for p in tmp_path.iterdir()] == ([] if kind == "suffix" else ["hall.toml"])


def test_an_import_that_fails_half_way_keeps_the_earlier_world_file(tmp_path, capsys):
    """Pins: the world file is written under a temporary name and renamed: a write that fails
    part of the way leaves the earlier file as it was and no temporary file."""
    src = _hall(tmp_path)
    out = tmp_path / "sdf" / "hall.toml"
    argv = ["world", "import", str(src), *HALL_START_GOAL]
    assert main(argv) == 0
    earlier = out.read_bytes()
    with file_size_limit(len(earlier) // 4):
        fail(capsys, argv + ["--name", "hall-b"], "File too large")
    assert out.read_bytes() == earlier
    assert sorted(p.name for p in out.parent.iterdir()) == ["hall.toml", "hall.world"]
