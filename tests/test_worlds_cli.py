"""``loomlab world list|show``: output, the map PNG, the start view, and errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.cli_helpers import fail, file_size_limit
from trials.cli.main import main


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
