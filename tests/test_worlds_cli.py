"""``loomlab world list|show``: output, the map PNG, the start view, and errors."""

from __future__ import annotations

import cv2
import pytest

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
