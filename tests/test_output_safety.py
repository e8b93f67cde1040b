"""Outputs never destroy inputs or good old outputs, and options that do not apply are refused.

Found by an exploratory pass over ``loomlab replay`` and ``loomlab export`` (2026-12-25):
``replay X.mcap --out X.mcap`` emptied the recording, a ROS 2 bag written into an existing
bag's folder deleted every other file there, a replay or CSV export that failed part-way left
its output (and had already replaced the old one), and ``--world``, ``--check`` and others were
ignored without a word where they do not apply.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import hostile
import pytest
import recording_stream as rs
from cli_helpers import damage_images_at, fail

from trials.cli.main import main
from trials.recording.reader import RecordingError


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    rs.record(path, 1.0)
    return path


@pytest.fixture()
def rec(recording, tmp_path) -> Path:
    """A copy of the recording that a test may try to destroy."""
    return Path(shutil.copy(recording, tmp_path / "run.mcap"))


@pytest.fixture(scope="module")
def footage(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("footage")
    (d / "camera.yaml").write_text(hostile.CAMERA_YAML)
    (d / "odom.csv").write_text(hostile.ODOMETRY_CSV)
    return {"video": hostile.write_video(d / "v.mp4"), "camera": d / "camera.yaml",
            "odometry": d / "odom.csv"}


def video_args(footage, out, *extra: str) -> list[str]:
    return ["replay", "--video", str(footage["video"]), "--camera", str(footage["camera"]),
            "--odometry", str(footage["odometry"]), "--out", str(out), *extra]


@pytest.fixture()
def bag(rec, tmp_path) -> Path:
    """A ROS 2 bag loomlab wrote (a folder holding bag.mcap and metadata.yaml)."""
    out = tmp_path / "bag"
    assert main(["export", str(rec), "--ros2", str(out)]) == 0
    return out


# -- an output that is an input ------------------------------------------------------------

def test_replay_onto_its_own_recording_is_refused(rec, tmp_path, capsys):
    before = digest(rec)
    fail(capsys, ["replay", str(rec), "--out", str(rec)], "--out", "is the input recording")
    link = tmp_path / "link.mcap"
    link.symlink_to(rec)
    fail(capsys, ["replay", str(rec), "--out", str(link)], "is the input recording")
    assert digest(rec) == before


def test_replay_into_its_own_bag_is_refused(bag, capsys):
    files = {p.name: digest(p) for p in bag.iterdir()}
    fail(capsys, ["replay", "--bag", str(bag), "--world", "bamberger-corridor", "--out",
                  str(bag / "bag.mcap")], "--out", "the input --bag")
    fail(capsys, ["replay", "--bag", str(bag), "--world", "bamberger-corridor", "--out",
                  str(bag / "p.csv")], "lies inside the input --bag")
    assert {p.name: digest(p) for p in bag.iterdir()} == files


def test_outputs_beside_the_input_are_fine(rec, capsys):
    assert main(["export", str(rec), "--csv", str(rec.parent)]) == 0  # tables beside it
    assert main(["replay", str(rec), "--out", str(rec.with_name("again.mcap"))]) == 0
    assert (rec.parent / "percepts.csv").exists() and rec.with_name("again.mcap").exists()


def test_replay_onto_its_odometry_is_refused(footage, capsys):
    before = digest(footage["odometry"])
    fail(capsys, video_args(footage, footage["odometry"]), "is the input --odometry")
    assert digest(footage["odometry"]) == before


# -- a ROS 2 bag's folder ------------------------------------------------------------------

def test_a_bag_folder_that_holds_other_files_is_not_replaced(rec, bag, tmp_path, capsys):
    (bag / "notes.txt").write_text("calibration notes")
    files = {p.name: digest(p) for p in bag.iterdir()}
    fail(capsys, ["export", str(rec), "--ros2", str(bag)], "--ros2",
         "also holds notes.txt; not replacing it")
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.3",
                  "--out", str(tmp_path / "o"), "--record", str(bag), "--record-format",
                  "ros2"], "--record", "also holds notes.txt")
    assert {p.name: digest(p) for p in bag.iterdir()} == files
    # the input inside the folder it would be written to
    inside = Path(shutil.copy(rec, bag / "run.mcap"))
    fail(capsys, ["export", str(inside), "--ros2", str(bag)], "--ros2")
    assert inside.exists() and (bag / "notes.txt").exists()


def test_a_bag_that_holds_only_itself_is_replaced(rec, bag, capsys):
    old = digest(bag / "bag.mcap")
    shorter = rec.with_name("short.mcap")
    assert main(["replay", str(rec), "--out", str(shorter), "--vehicle", "follower"]) == 0
    assert main(["export", str(shorter), "--ros2", str(bag)]) == 0
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert digest(bag / "bag.mcap") != old
    assert not list(bag.parent.glob(".*partial*"))


def test_a_bag_path_ending_in_mcap_is_refused(rec, tmp_path, capsys):
    fail(capsys, ["export", str(rec), "--ros2", str(tmp_path / "r.mcap")], "--ros2",
         "a ROS 2 bag is a folder")
    assert not (tmp_path / "r.mcap").exists()


# -- failing part-way ------------------------------------------------------------------------

def test_a_replay_that_fails_part_way_keeps_the_old_output(rec, tmp_path, capsys,
                                                           monkeypatch):
    import trials.recording.replay as replay

    out = tmp_path / "old.mcap"
    shutil.copy(rec, out)
    before = digest(out)
    calls = damage_images_at(monkeypatch, replay, 5)
    fail(capsys, ["replay", str(rec), "--out", str(out)], "damaged image")
    assert len(calls) == 5 and digest(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap", "run.mcap"]


def test_a_csv_export_that_fails_part_way_keeps_the_old_tables(rec, tmp_path, capsys,
                                                               monkeypatch):
    import trials.recording.export as export

    tables = tmp_path / "tables"
    assert main(["export", str(rec), "--csv", str(tables)]) == 0
    before = {p.name: digest(p) for p in tables.iterdir()}
    parse, calls = export.percept_from_dict, []

    def damaged_at_percept_5(data):
        calls.append(1)
        if len(calls) == 5:
            raise RecordingError("damaged percept")
        return parse(data)

    monkeypatch.setattr(export, "percept_from_dict", damaged_at_percept_5)
    fail(capsys, ["export", str(rec), "--csv", str(tables)], "damaged percept")
    assert len(calls) == 5 and {p.name: digest(p) for p in tables.iterdir()} == before


# -- options -------------------------------------------------------------------------------

@pytest.mark.parametrize(("extra", "words"), [
    (["--world", "wall-corridor"], "--world applies to --video and --bag only"),
    (["--odometry", "o.csv", "--t0", "1"], "--odometry, --t0 apply to --video only"),
    (["--image-topic", "/cam"], "--image-topic applies to --bag only"),
    (["--tolerance", "-1"], "--tolerance must be a finite number >= 0, got -1"),
    (["--tolerance", "nan"], "--tolerance must be a finite number >= 0, got nan"),
    (["--frames", "png"], "--frames applies to --out only"),
    (["--vehicle", "nobody"], "no vehicle 'nobody' (vehicles: follower)"),
])
def test_recording_replay_options(rec, capsys, extra, words):
    fail(capsys, ["replay", str(rec), *extra], words)


@pytest.mark.parametrize(("extra", "words"), [
    (["--check"], "--check applies to a recording PATH only"),
    (["--fps", "30"], "--fps applies to --video only"),
    (["--frames", "png"], "--frames applies to an .mcap --out only"),
])
def test_bag_replay_options(bag, tmp_path, capsys, extra, words):
    fail(capsys, ["replay", "--bag", str(bag), "--world", "bamberger-corridor", "--out",
                  str(tmp_path / "p.csv"), *extra], words)
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize(("extra", "words"), [
    (["--fps", "0"], "--fps must be a finite number > 0 and <= 10000, got 0.0"),
    (["--fps", "nan"], "--fps must be a finite number > 0"),
    (["--t0", "nan"], "--t0 (s) must be a finite number, got nan"),
    (["--t0", "1e6"], "v.mp4: no frame lies within the odometry's time span"),
    (["--image-topic", "/cam"], "--image-topic applies to --bag only"),
])
def test_video_replay_options(footage, tmp_path, capsys, extra, words):
    out = tmp_path / "p.csv"
    fail(capsys, video_args(footage, out, *extra), words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("extra", "words"), [
    (["--video", "v.mp4", "--fps", "inf"], "--fps must be a finite number >= 1 and <= 1000"),
    (["--video", "v.mp4", "--fps", "0.001"], "--fps must be a finite number >= 1"),
    (["--csv", "t", "--vehicle", "nobody"], "--vehicle applies to --video only"),
    (["--csv", "t", "--no-overlay"], "--no-overlay applies to --video only"),
])
def test_export_options(rec, tmp_path, capsys, extra, words):
    argv = [a if a not in ("v.mp4", "t") else str(tmp_path / a) for a in extra]
    fail(capsys, ["export", str(rec), *argv], words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


@pytest.mark.parametrize(("extra", "words"), [
    (["--record-frames", "jpeg"], "--record-frames applies to --record only"),
    (["--record-format", "ros2"], "--record-format applies to --record only"),
])
def test_run_record_options_without_record(tmp_path, capsys, extra, words):
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.3", "--out",
                  str(tmp_path / "o"), *extra], words)


def test_a_replay_without_the_region_bands_is_not_identical(tmp_path, capsys):
    """The replay report did not compare region time-to-transit: ``--set
    vision.region_tau=null`` replayed as IDENTICAL (and passed ``--check``)."""
    rec = tmp_path / "t.mcap"
    assert main(["run", "--perception", "vision", "--no-video", "--duration", "0.7", "--out",
                 str(tmp_path / "run"), "--record", str(rec)]) == 0
    assert main(["replay", str(rec), "--check"]) == 0
    capsys.readouterr()
    assert main(["replay", str(rec), "--check", "--set", "vision.region_tau=null"]) == 3
    out = capsys.readouterr().out
    assert "regions.presence" in out and "DIFFERENT" in out
    assert main(["replay", str(rec), "--check", "--set",
                 "vision.region_tau.trim_fraction=0.4"]) == 3


def test_a_bag_is_never_replaced_through_a_link_or_outside_its_folder(rec, bag, tmp_path,
                                                                      capsys):
    """Through a symbolic link the old bag was deleted and the new one left hidden; a
    metadata.yaml listing ``../victim.txt`` had that file deleted."""
    link = tmp_path / "link"
    link.symlink_to(bag)
    files = {p.name: digest(p) for p in bag.iterdir()}
    fail(capsys, ["export", str(rec), "--ros2", str(link)], "--ros2", "is a symbolic link")
    assert {p.name: digest(p) for p in bag.iterdir()} == files
    evil = tmp_path / "evil"
    evil.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (evil / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  relative_file_paths: [evil.mcap, ../victim.txt, "
        f"{victim}]\n")
    fail(capsys, ["export", str(rec), "--ros2", str(evil)], "--ros2",
         "exists and is not a ROS 2 bag")
    assert victim.read_text() == "keep me"
    assert not list(tmp_path.glob(".*partial*"))


@pytest.mark.parametrize("argv", [
    ["export", "{rec}", "--ros2", "{d}/b", "--csv", "{d}/b"],
    ["export", "{rec}", "--ros2", "{d}/b", "--video", "{d}/b/v.mp4"],
    ["run", "--perception", "truth", "--no-video", "--duration", "0.3", "--out", "{d}/b",
     "--record", "{d}/b", "--record-format", "ros2"],
])
def test_outputs_inside_a_bag_folder_are_refused_before_anything_is_written(rec, tmp_path,
                                                                            capsys, argv):
    argv = [a.replace("{rec}", str(rec)).replace("{d}", str(tmp_path)) for a in argv]
    fail(capsys, argv, "the --", "bag folder", "which holds the bag alone")
    assert not (tmp_path / "b").exists()


def test_a_replay_into_the_folder_of_a_bag_given_as_its_storage_file_is_refused(bag, capsys):
    fail(capsys, ["replay", "--bag", str(bag / "bag.mcap"), "--world", "bamberger-corridor",
                  "--out", str(bag / "p.csv")], "lies inside the input --bag's folder")
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
