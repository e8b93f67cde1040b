"""What ``loomlab export`` prints and writes, against the files themselves.

A 0.5 s synthetic recording (:mod:`recording_stream`: 15 camera frames of the follower at
30 Hz, 15 percepts of three landmarks). The printed ``wrote ...`` lines must name what was
written: the video's frame count, vehicle and frame rate (read back with OpenCV), the CSV
tables' row counts (counted in the files).
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import pytest
import recording_stream as rs

from tests.cli_helpers import fail
from trials.cli.main import main

SECONDS = 0.5
FRAMES = 15  # 0.5 s at 30 Hz


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("export") / "run.mcap"
    rs.record(path, SECONDS)
    return path


def _video(path: Path) -> tuple[int, float]:
    cap = cv2.VideoCapture(str(path))
    try:
        n = 0
        while cap.read()[0]:
            n += 1
        return n, cap.get(cv2.CAP_PROP_FPS)
    finally:
        cap.release()


def test_the_video_line_says_what_the_file_holds(recording: Path, tmp_path: Path,
                                                 capsys) -> None:
    """Pins: the printed frame count, vehicle and rate are the file's; the rate is the
    camera's (30 Hz) unless --fps says otherwise, and --fps 1 (the lowest allowed) is taken."""
    for fps, want in ((None, 30.0), ("1", 1.0)):
        out = tmp_path / f"v{fps}.mp4"
        capsys.readouterr()
        assert main(["export", str(recording), "--video", str(out),
                     *(["--fps", fps] if fps else [])]) == 0
        line = capsys.readouterr().out.strip()
        assert line == f"wrote {out}: {FRAMES} frames of follower at {want:g} fps"
        assert _video(out) == (FRAMES, pytest.approx(want))


def test_no_overlay_gives_other_pixels(recording: Path, tmp_path: Path, capsys) -> None:
    """Pins: the percept overlay is drawn by default and not with --no-overlay."""
    firsts = []
    for extra in ([], ["--no-overlay"]):
        out = tmp_path / f"v{len(extra)}.mp4"
        assert main(["export", str(recording), "--video", str(out), *extra]) == 0
        cap = cv2.VideoCapture(str(out))
        ok, frame = cap.read()
        cap.release()
        assert ok
        firsts.append(frame.astype(int))
    assert abs(firsts[0] - firsts[1]).max() > 100  # the overlay's lines, not codec noise


def test_the_csv_line_counts_the_rows_of_each_table(recording: Path, tmp_path: Path,
                                                    capsys) -> None:
    """Pins: the printed row counts are the data rows of trajectory.csv, percepts.csv and
    switches.csv, in that order (0.5 s of the stream: 15 samples, 3 landmarks x 15 frames,
    no switch)."""
    out = tmp_path / "t"
    capsys.readouterr()
    assert main(["export", str(recording), "--csv", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    rows = {}
    for table in ("trajectory", "percepts", "switches"):
        with (out / f"{table}.csv").open(newline="") as fh:
            rows[table] = sum(1 for _ in csv.DictReader(fh))
    assert rows == {"trajectory": FRAMES, "percepts": 3 * FRAMES, "switches": 0}
    assert line == (f"wrote {out / 'trajectory.csv'} ({rows['trajectory']} rows), "
                    f"{out / 'percepts.csv'} ({rows['percepts']} rows), "
                    f"{out / 'switches.csv'} ({rows['switches']} rows)")


@pytest.mark.parametrize("extra", [["--fps", "30"], ["--vehicle", "follower"]])
def test_video_options_without_video_name_the_option(recording: Path, tmp_path: Path, capsys,
                                                     extra: list[str]) -> None:
    """Pins: --fps and --vehicle apply to --video only; --vehicle says why (the tables and the
    bag hold every vehicle)."""
    line = fail(capsys, ["export", str(recording), "--csv", str(tmp_path / "t"), *extra],
                f"{extra[0]} applies to --video only")
    assert ("--csv and --ros2 write every vehicle" in line) == (extra[0] == "--vehicle")
    assert not (tmp_path / "t").exists()


def test_a_video_onto_the_recording_is_refused(recording: Path, tmp_path: Path,
                                               capsys) -> None:
    """Pins: --video must end in .mp4 and is never the input."""
    fail(capsys, ["export", str(recording), "--video", str(tmp_path / "v.avi")], "--video",
         ".mp4")
    link = tmp_path / "same.mp4"
    link.symlink_to(recording)
    fail(capsys, ["export", str(recording), "--video", str(link)], "--video",
         "is the input recording")


def test_a_bag_is_not_replaced_by_an_export_of_its_own_storage_file(recording: Path,
                                                                    tmp_path: Path,
                                                                    capsys) -> None:
    """Pins: ``export BAG/FILE.mcap --ros2 BAG``, the bag's own storage file as the input,
    is refused as holding the input (docs/cli.md, "Outputs": an output is never one of the
    command's inputs), and the bag is left as it was."""
    bag = tmp_path / "bag"
    assert main(["export", str(recording), "--ros2", str(bag)]) == 0
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    [storage] = [p for p in bag.iterdir() if p.suffix == ".mcap"]
    fail(capsys, ["export", str(storage), "--ros2", str(bag)], "--ros2",
         "holds the input recording")
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
