"""Remembered landmarks from a CSV file (trials.recording.landmarks_file, replay
--landmarks): the default corridor's landmarks written as a file replay a bag to the trial's
percepts exactly, as its world file does; every bad file is one line naming the file, the row
and the column, and nothing is written."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbag_helpers import WORLD, assert_exact, write_run

from trials.cli.main import main
from trials.recording.footage import FootageError
from trials.recording.landmarks_file import read_landmarks_csv
from trials.recording.rosbag_replay import replay_bag
from worlds.loader import load_world


def corridor_csv(path: Path) -> Path:
    """The default corridor's landmarks (from its world file) as a landmarks file."""
    rows = [f"{lm.id},{lm.position[0]!r},{lm.position[1]!r},{lm.radius!r}"
            for lm in load_world(WORLD).landmarks]
    path.write_text("# the default corridor\nid,x,y,radius\n\n" + "\n".join(rows) + "\n")
    return path


def test_landmarks_file_replays_as_the_world_file(sim, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    run, _ = sim
    bag = write_run("mcap", tmp_path / "run", run, "rgb8")
    lms = corridor_csv(tmp_path / "lm.csv")
    world = {lm.id: (lm.position[0], lm.position[1], lm.radius)
             for lm in load_world(WORLD).landmarks}
    assert read_landmarks_csv(lms) == world and len(world) >= 5
    assert_exact(run, replay_bag(bag, tmp_path / "p.csv", landmarks=lms).percepts)
    assert main(["replay", "--bag", str(bag), "--landmarks", str(lms), "--out",
                 str(tmp_path / "p.mcap")]) == 0
    capsys.readouterr()
    assert main(["info", str(tmp_path / "p.mcap"), "--json"]) == 0
    assert '"landmarks_file"' in capsys.readouterr().out
    # nor can its world file be printed
    with pytest.raises(SystemExit) as exc:
        main(["info", str(tmp_path / "p.mcap"), "--world"])
    assert exc.value.code == 1
    assert "--world: this recording holds no trial metadata" in capsys.readouterr().err
    # a recording without a world cannot be drawn: one line that says so and what to do
    with pytest.raises(SystemExit) as exc:
        main(["view", str(tmp_path / "p.mcap"), "--html", str(tmp_path / "v.html")])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "names no world to draw" in err and "--world" in err
    assert not (tmp_path / "v.html").exists()
    # without remembered landmarks nothing is measured
    bare = replay_bag(bag, tmp_path / "q.csv").percepts
    assert all(not p.landmarks for p in bare)


def test_radius_is_optional(tmp_path: Path) -> None:
    p = tmp_path / "lm.csv"
    p.write_text("x,id,y\n1.5,pole,-2\n3,b_2,0\n")
    assert read_landmarks_csv(p) == {"pole": (1.5, -2.0, 0.0), "b_2": (3.0, 0.0, 0.0)}
    # the ends of [0, 5] m are radii too: 0 (a point, as when the column is left out) and 5
    p.write_text("id,x,y,radius\npole,1.5,-2,0\nbig,3,0,5\n")
    assert read_landmarks_csv(p) == {"pole": (1.5, -2.0, 0.0), "big": (3.0, 0.0, 5.0)}


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty; need a header row"),
    ("id,x\npole,1\n", "row 1: the header lacks the column(s) y"),
    ("id,x,y,z\npole,1,2,3\n", "row 1: unknown column(s) z"),
    ("id,x,y\n", "no landmark after the header"),
    ("id,x,y\npole,1\n", "row 2: 2 fields, the header has 3"),
    ("id,x,y\npole,1,2\npole,3,4\n", "row 3: id: 'pole' appears twice"),
    ("id,x,y\nleader,1,2\n", "row 2: id: 'leader' is reserved"),
    ("id,x,y\nthe pole,1,2\n", "row 2: id: 'the pole' is not 1-64 letters"),
    ("id,x,y\npole,one,2\n", "row 2: x: not a number: 'one'"),
    ("id,x,y\npole,1,inf\n", "row 2: y: 'inf' is not a finite number within 1e6 m"),
    ("id,x,y,radius\npole,1,2,-0.1\n", "row 2: radius: '-0.1' is not a finite number in [0, 5]"),
])
def test_bad_landmarks_files(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "lm.csv"
    p.write_text(text)
    with pytest.raises(FootageError) as exc:
        read_landmarks_csv(p)
    assert str(exc.value).startswith(f"{p}: ") and message in str(exc.value)


def test_bad_landmarks_on_the_command_line(sim, tmp_path: Path,
                                           capsys: pytest.CaptureFixture) -> None:
    run, _ = sim
    bag = write_run("mcap", tmp_path / "run", run, "rgb8")
    bad = tmp_path / "lm.csv"
    bad.write_bytes(b"id,x,y\n\xff\xfe,1,2\n")
    lms = corridor_csv(tmp_path / "good.csv")
    for argv, message in (
            (["--landmarks", str(bad)], "lm.csv: not UTF-8 text"),
            (["--landmarks", str(tmp_path)], "is a directory, not a landmarks file"),
            (["--landmarks", str(lms), "--world", WORLD], "either --world or --landmarks"),
            (["--landmarks", str(tmp_path / "none.csv")], "no such landmarks file")):
        with pytest.raises(SystemExit) as exc:
            main(["replay", "--bag", str(bag), "--out", str(tmp_path / "p.csv"), *argv])
        assert exc.value.code == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
        assert not (tmp_path / "p.csv").exists()
        assert not list(tmp_path.glob("*.partial"))


@pytest.mark.parametrize("remember", ["world", "landmarks"])
def test_a_footage_recording_replays_to_itself(sim, tmp_path: Path, remember: str,
                                               capsys: pytest.CaptureFixture) -> None:
    """Tuning the estimator on real data: replay the bag once to an MCAP recording (PNG
    frames), then replay that recording: with unchanged settings it reproduces itself (the
    same landmarks, overrides and footage perception: no dead reckoning, no commands), and a
    changed setting shows. Before, its unmeasured landmarks were dead-reckoned and its
    missing commands compared, so it never did."""
    run, _ = sim
    bag = write_run("mcap", tmp_path / "run", run, "rgb8")
    source = (["--world", WORLD] if remember == "world"
              else ["--landmarks", str(corridor_csv(tmp_path / "lm.csv"))])
    rec = tmp_path / "rec.mcap"
    assert main(["replay", "--bag", str(bag), *source, "--frames", "png", "--out", str(rec),
                 "--set", "vision.tracker.detector.threshold=22"]) == 0
    assert main(["replay", str(rec), "--check"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("IDENTICAL: every field within 1e-09")
    again = tmp_path / "again.mcap"
    assert main(["replay", str(rec), "--out", str(again)]) == 0
    assert main(["replay", str(again), "--check"]) == 0  # and a replay of the replay
    capsys.readouterr()
    assert main(["replay", str(rec), "--check", "--set",
                 "vision.tracker.detector.threshold=30"]) == 3
    assert "DIFFERENT" in capsys.readouterr().out
