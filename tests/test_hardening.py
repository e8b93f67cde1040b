"""Every failure cause of issue 16 ends in one clear line on stderr and exit status 1.

One test per cause in the issue's table (world files, camera YAML, odometry CSV, recordings,
output paths, ``replay --set``, ``demo``, ``run --record``), each through the command line as a
user meets it, plus the ``--debug`` behaviour of a genuine bug.
"""

from __future__ import annotations

import json
import os
import struct
import time
from pathlib import Path

import hostile
import numpy as np
import pytest
import recording_stream as rs
from cli_helpers import damage_images_at, fail

from trials.cli.main import main
from trials.recording.reader import RecordingError, open_recording

# -- world files --------------------------------------------------------------------------


@pytest.mark.parametrize("text", [
    "x = " + "[" * 3000 + "]" * 3000,                # arrays a few thousand levels deep
    "x = " + "{a = " * 3000 + "1" + "}" * 3000,       # inline tables
    "[" + ".".join(["t"] * 3000) + "]\n",             # table headers
], ids=["arrays", "inline-tables", "headers"])
def test_deeply_nested_toml(tmp_path, capsys, text):
    path = tmp_path / "deep.toml"
    path.write_text(text)
    fail(capsys, ["world", "show", str(path)], "deep.toml", "nested")


@pytest.mark.parametrize("factor", [1e4, 1e300])
def test_huge_coordinates_are_refused_at_once(tmp_path, capsys, factor):
    path = tmp_path / "huge.toml"
    path.write_text(hostile.scaled_world(factor))
    t0 = time.perf_counter()
    fail(capsys, ["world", "show", str(path)], "huge.toml", "bounds.x")
    assert time.perf_counter() - t0 < 5.0


def test_scenery_over_the_body_limit_is_refused_before_placement(tmp_path, capsys):
    path = tmp_path / "dense.toml"
    path.write_text(hostile.scaled_world(100.0))  # within the coordinate limit, 2e4 trees
    t0 = time.perf_counter()
    fail(capsys, ["world", "show", str(path)], "dense.toml", "wood_edge", "bodies")
    assert time.perf_counter() - t0 < 5.0


# -- camera YAML and odometry CSV (loomlab replay --video) -------------------------------


@pytest.fixture(scope="module")
def footage(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("footage")
    (d / "camera.yaml").write_text(hostile.CAMERA_YAML)
    (d / "odom.csv").write_text(hostile.ODOMETRY_CSV)
    return {"dir": d, "video": hostile.write_video(d / "v.mp4"), "camera": d / "camera.yaml",
            "odometry": d / "odom.csv"}


def replay_video(footage, camera=None, odometry=None, out="p.csv") -> list[str]:
    return ["replay", "--video", str(footage["video"]),
            "--camera", str(camera or footage["camera"]),
            "--odometry", str(odometry or footage["odometry"]),
            "--out", str(footage["dir"] / out)]


def test_good_footage_replays(footage, capsys):
    assert main(replay_video(footage)) == 0
    assert "replayed 4 frames" in capsys.readouterr().out


@pytest.mark.parametrize(("name", "text", "words"), [
    ("deep", "image_width: " + "[" * 5000 + "]" * 5000 + "\n", ("nested",)),
    ("laughs", hostile.billion_laughs(), ("aliases",)),
    ("inf", hostile.CAMERA_YAML.replace("image_height: 240", "image_height: .inf"),
     ("image_height", "integer")),
    ("dist3", hostile.CAMERA_YAML.replace("cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]",
                                          "cols: 3, data: [0.1, 0.0, 0.0]"),
     ("distortion_coefficients", "got 3")),
    ("dist6", hostile.CAMERA_YAML.replace("cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]",
                                          "cols: 6, data: [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]"),
     ("distortion_coefficients", "got 6")),
    ("syntax", hostile.CAMERA_YAML + "camera_matrix: [1, 2\n  - ]: :\n", ("not valid YAML",)),
    # straight down: the mount refuses it, and then the message named no file
    ("pitch90", hostile.CAMERA_YAML + "pitch_deg: 90\n", ("pitch_deg", "(-90, 90)", "got 90")),
])
def test_bad_camera_yaml(footage, capsys, name, text, words):
    path = footage["dir"] / f"{name}.yaml"
    path.write_text(text)
    t0 = time.perf_counter()
    fail(capsys, replay_video(footage, camera=path), f"{name}.yaml", *words)
    assert time.perf_counter() - t0 < 10.0


def test_odometry_path_is_a_directory(footage, capsys):
    fail(capsys, replay_video(footage, odometry=footage["dir"]), "is a directory")


def test_odometry_field_of_two_million_digits(footage, capsys):
    path = footage["dir"] / "long.csv"
    path.write_text("t,v,omega\n0," + "1" * 2_000_000 + ",0\n1,1,0\n")
    fail(capsys, replay_video(footage, odometry=path), "long.csv", "row 2")


def test_odometry_times_far_beyond_a_clock(footage, capsys):
    path = footage["dir"] / "far.csv"
    path.write_text("t,v,omega\n" + "".join(f"{k * 1e150:g},0.5,0\n" for k in range(1, 5)))
    fail(capsys, replay_video(footage, odometry=path, out="p.mcap"), "far.csv", "column 't'")


# -- recordings ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    rs.record(path, 1.0)
    return path


def _edit_meta(change):
    def edit(topic, data):
        return change(data) if topic == "/trial/meta" else data
    return edit


def _drop(field):
    def change(meta):
        del meta["cameras"]["follower"][field]
        return meta
    return change


def _null(field):
    def change(meta):
        meta["cameras"]["follower"][field] = None
        return meta
    return change


@pytest.mark.parametrize("command", ["info", "replay"])
@pytest.mark.parametrize(("name", "change"), [
    ("no-width", _drop("width")), ("no-height", _drop("height")), ("no-cy", _drop("cy")),
    ("null-width", _null("width")), ("null-cy", _null("cy")),
    ("meta-string", lambda meta: "not an object"),
])
def test_bad_trial_meta(recording, tmp_path, capsys, command, name, change):
    path = hostile.rewrite_recording(recording, tmp_path / f"{name}.mcap", _edit_meta(change))
    fail(capsys, [command, str(path)], f"{name}.mcap", "/trial/meta")


def test_percept_that_is_a_json_string(recording, tmp_path, capsys):
    path = hostile.rewrite_recording(
        recording, tmp_path / "pstr.mcap",
        lambda topic, data: "a string" if topic.endswith("/percept") else data)
    fail(capsys, ["replay", str(path), "--check"], "pstr.mcap", "/follower/percept")


@pytest.mark.parametrize("value", [2**63, 2**40, 10**9])
def test_corrupted_chunk_length_fields(recording, tmp_path, capsys, value):
    data = recording.read_bytes()
    off = 8  # after the magic: find the first chunk record (opcode 0x06)
    while data[off] != 0x06:
        off += 9 + struct.unpack_from("<Q", data, off + 1)[0]
    compression_len = struct.unpack_from("<I", data, off + 9 + 28)[0]
    for name, pos in (("size", off + 9 + 16), ("records", off + 9 + 32 + compression_len)):
        bad = bytearray(data)
        struct.pack_into("<Q", bad, pos, value)
        path = tmp_path / f"{name}.mcap"
        path.write_bytes(bad)
        if name == "size" and value <= 2**30:  # a size the reader may allocate: zstd's frame
            capsys.readouterr()                 # header says the true size, the chunk reads
            assert main(["info", str(path)]) == 0
            continue
        fail(capsys, ["info", str(path)], f"{name}.mcap", "corrupted")


def test_recording_cut_at_fifty_random_bytes(recording, tmp_path, capsys):
    """Read up to the last complete chunk, or refused in one line; never a traceback."""
    data = recording.read_bytes()
    cuts = np.random.default_rng(16).integers(0, len(data), 50)
    read = refused = 0
    for cut in cuts:
        path = tmp_path / "cut.mcap"
        path.write_bytes(data[:cut])
        t0 = time.perf_counter()
        try:
            rec = open_recording(path)
        except RecordingError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
            refused += 1
            fail(capsys, ["info", str(path)], "cut.mcap")
        else:
            assert rec.truncated and not rec.complete
            n = sum(1 for _ in rec.messages())
            assert n == rec.message_count and rec.bytes_read <= cut
            read += 1
            assert main(["info", str(path), "--json"]) == 0
            assert json.loads(capsys.readouterr().out)["status"] == "truncated"
        assert time.perf_counter() - t0 < 10.0
    assert read + refused == 50 and read > 0


# -- output paths -------------------------------------------------------------------------


def _bad_paths(tmp_path: Path, name: str) -> dict[str, str]:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    return {"folder": str(tmp_path), "under-a-file": str(blocker / name),
            "dev-null": os.devnull, "long-name": str(tmp_path / ("n" * 300 + name))}


@pytest.mark.parametrize("kind", ["under-a-file", "dev-null", "long-name"])
def test_run_out_folder_that_cannot_be_written(tmp_path, capsys, kind):
    path = _bad_paths(tmp_path, "")[kind]
    t0 = time.perf_counter()
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--out", path], "--out")
    assert time.perf_counter() - t0 < 5.0  # refused before the trial


@pytest.mark.parametrize("kind", ["folder", "under-a-file", "dev-null", "long-name"])
def test_run_record_that_cannot_be_written_fails_at_start(tmp_path, capsys, kind):
    path = _bad_paths(tmp_path, "r.mcap")[kind]
    t0 = time.perf_counter()
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--out", str(tmp_path / "o"),
                  "--record", path], "--record")
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "o" / "results.json").exists()


@pytest.mark.parametrize("kind", ["folder", "under-a-file", "dev-null", "long-name"])
def test_world_show_png_outputs(tmp_path, capsys, kind):
    for option in ("--out", "--view"):
        path = _bad_paths(tmp_path, "m.png")[kind]
        fail(capsys, ["world", "show", "open-field-pole", option, path], option)


@pytest.mark.parametrize("kind", ["folder", "under-a-file", "dev-null", "long-name"])
def test_view_html_output(recording, tmp_path, capsys, kind):
    path = _bad_paths(tmp_path, "v.html")[kind]
    fail(capsys, ["view", str(recording), "--html", path], "--html")


@pytest.mark.parametrize("kind", ["under-a-file", "dev-null", "long-name"])
def test_export_csv_folder(recording, tmp_path, capsys, kind):
    path = _bad_paths(tmp_path, "")[kind]
    fail(capsys, ["export", str(recording), "--csv", path], "--csv")


# -- command-line values ------------------------------------------------------------------


@pytest.mark.parametrize("value", ["NaN", "Infinity", "1.5", "true", "1e400"])
def test_replay_set_value_typed_against_the_field(recording, capsys, value):
    fail(capsys, ["replay", str(recording), "--set", f"vision.tracker.lk_iterations={value}"],
         "vision.tracker.lk_iterations", "integer")


def test_demo_tiny_duration(tmp_path, capsys):
    fail(capsys, ["demo", "--duration", "1e-9", "--out", str(tmp_path)], "--duration")


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_run_duration_is_named_as_typed(tmp_path, capsys, value):
    line = fail(capsys, ["run", "--duration", value, "--no-video", "--out", str(tmp_path)],
                "--duration", "> 0")
    assert "timeout_s" not in line


# -- the one line of a bug ----------------------------------------------------------------


def test_internal_error_says_so_and_points_to_debug(monkeypatch, capsys):
    import worlds.cli

    def broken(world):
        raise KeyError("boom")

    monkeypatch.setattr(worlds.cli, "summary", broken)
    with pytest.raises(SystemExit) as info:
        main(["world", "show", "open-field-pole"])
    err = capsys.readouterr().err
    assert info.value.code == 1 and err.count("\n") == 1
    assert "internal error" in err and "--debug" in err and "Traceback" not in err
    with pytest.raises(KeyError):
        main(["world", "show", "open-field-pole", "--debug"])


# -- outputs exist, and are written atomically --------------------------------------------


def test_run_lists_only_files_that_exist_and_leaves_no_temporary(tmp_path, capsys):
    out, record = tmp_path / "out", tmp_path / "rec" / "r.mcap"
    assert main(["run", "--perception", "truth", "--no-video", "--duration", "1",
                 "--out", str(out), "--record", str(record)]) == 0
    listed = capsys.readouterr().out.split("outputs:\n", 1)[1].split()
    assert {Path(p).name for p in listed} == {"results.json", "trajectory.png", "r.mcap"}
    assert all(Path(p).is_file() and Path(p).stat().st_size > 0 for p in listed)
    assert json.loads((out / "results.json").read_text())["metrics"]["time_s"] > 0
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "trajectory.png"]


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    from trials.cli.outputs import atomic_path, atomic_write_text

    target = atomic_write_text(tmp_path / "results.json", '{"complete": true}')
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text('{"compl')  # a crash half-way through writing
        raise RuntimeError("crash")
    assert json.loads(target.read_text()) == {"complete": True}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]
    assert (target.stat().st_mode & 0o777) == (0o666 & ~_umask())



def test_a_write_that_fails_part_way_names_the_output_not_its_temporary(tmp_path):
    """The disk fills 100 bytes into results.json: the error names results.json (not the
    hidden .results.xxxx.tmp.json), the older file is kept and no temporary is left; an
    error about another file (an input the writer reads) is raised as it was."""
    import errno

    from cli_helpers import file_size_limit

    from trials.cli.outputs import atomic_path, atomic_write_text

    target = atomic_write_text(tmp_path / "results.json", '{"complete": true}')
    with file_size_limit(100), pytest.raises(OSError) as info:
        atomic_write_text(target, "x" * 10_000)
    assert info.value.errno == errno.EFBIG and info.value.filename == str(target)
    assert json.loads(target.read_text()) == {"complete": True}
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]
    other = tmp_path / "input.csv"
    with pytest.raises(FileNotFoundError) as info, atomic_path(target) as tmp:
        tmp.write_text("half")
        open(other)  # noqa: SIM115 - the writer's input is missing
    assert info.value.filename == str(other)
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]

def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# -- resource limits ----------------------------------------------------------------------


def test_camera_image_over_the_pixel_limit(footage, capsys):
    from trials.recording.footage import MAX_IMAGE_PIXELS

    side = int(MAX_IMAGE_PIXELS ** 0.5) + 16  # square, just over the limit, under 8192
    path = footage["dir"] / "big.yaml"
    path.write_text(hostile.CAMERA_YAML.replace("image_width: 320", f"image_width: {side}")
                    .replace("image_height: 240", f"image_height: {side}"))
    fail(capsys, replay_video(footage, camera=path), "big.yaml", "pixels")


def test_world_file_over_the_size_limit(tmp_path, capsys):
    from worlds.tables import MAX_FILE_BYTES

    path = tmp_path / "big.toml"
    path.write_text(hostile.default_world_text() + "#" * MAX_FILE_BYTES)
    fail(capsys, ["world", "show", str(path)], "big.toml", "bytes")


def test_mesh_parts_over_the_limit(tmp_path, capsys):
    from worlds.tables import MAX_PARTS

    path = tmp_path / "parts.toml"
    path.write_text(hostile.default_world_text().replace(
        "branches = 6, foliage = 9", f"branches = {MAX_PARTS + 1}, foliage = 9"))
    fail(capsys, ["world", "show", str(path)], "parts.toml", "landmarks[3].visual.branches")


def test_run_record_that_fails_mid_trial_exits_1(tmp_path, capsys, monkeypatch):
    from trials.recording.recorder import McapRecorder

    def disk_full(self, sample):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(McapRecorder, "frame", disk_full)
    record = tmp_path / "r.mcap"
    line = fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "1",
                         "--out", str(tmp_path / "out"), "--record", str(record)],
                "--record", "not written completely", "No space left on device")
    assert str(record) in line


def _disk_full_at_frame_10(monkeypatch) -> list[int]:
    """Make the mp4 encoder fail with a full disk on its 10th frame; returns the list its
    calls are counted in."""
    from trials.recording.video import Mp4Writer

    write, calls = Mp4Writer.write, []

    def disk_full_at_frame_10(self, rgb):
        calls.append(1)
        if len(calls) == 10:
            raise OSError(28, "No space left on device")
        write(self, rgb)

    monkeypatch.setattr(Mp4Writer, "write", disk_full_at_frame_10)
    return calls


def test_run_video_that_fails_mid_trial_exits_1_and_leaves_no_mp4(tmp_path, capsys,
                                                                   monkeypatch):
    calls = _disk_full_at_frame_10(monkeypatch)
    out = tmp_path / "out"
    (out).mkdir()
    (out / "camera.mp4").write_bytes(b"an older run's video")
    line = fail(capsys, ["run", "--perception", "truth", "--duration", "1", "--out", str(out)],
                "camera.mp4", "not written", "No space left on device")
    assert len(calls) == 10
    assert sorted(p.name for p in out.iterdir()) == ["camera.mp4", "results.json",
                                                     "trajectory.png"], line
    assert (out / "camera.mp4").read_bytes() == b"an older run's video"  # left as it was


def test_a_video_that_fails_mid_trial_leaves_the_recording_whole(tmp_path, capsys,
                                                                 monkeypatch):
    """The encoder and the recorder share the background sinks: the video's failure on frame
    10 must not cost the recording its later frames or its end."""
    calls = _disk_full_at_frame_10(monkeypatch)
    out, record = tmp_path / "out", tmp_path / "r.mcap"
    line = fail(capsys, ["run", "--perception", "truth", "--duration", "1", "--out", str(out),
                         "--record", str(record)],
                "camera.mp4", "not written", "No space left on device")
    assert "--record" not in line  # the recording is not among the problems
    assert not (out / "camera.mp4").exists()
    rec = open_recording(record)
    assert rec.complete and not rec.truncated
    assert rec.summary is not None and rec.summary["outcome"] == "timeout"
    frames = [m.t for m in rec.messages(["/follower/camera/image"])]
    assert len(calls) == 10 and len(frames) > 20  # the encoder stopped; the recorder went on
    assert frames[-1] > 0.9  # to the trial's end (1 s)


def _overlay_breaks_at_4(monkeypatch, same_size: bool) -> list[int]:
    """Make the vision overlay fail on the 4th frame; with ``same_size`` every other overlay
    is the frame itself (an overlay of the camera's size, as a plug-in's may be)."""
    import vision.overlay

    draw, calls = vision.overlay.draw_overlay, []

    def breaks_at_4(rgb, *args, **kwargs):
        calls.append(1)
        if len(calls) == 4:
            raise ValueError("the overlay broke on frame 4")
        return rgb.copy() if same_size else draw(rgb, *args, **kwargs)

    monkeypatch.setattr(vision.overlay, "draw_overlay", breaks_at_4)
    return calls


def test_a_vision_overlay_that_fails_to_draw_costs_the_video_not_the_recording(
        tmp_path, capsys, monkeypatch):
    """The 4th frame's overlay fails: the video (which cannot mix the bare frame with the
    larger overlays) is not written, the command exits 1 naming the overlay's error, and the
    recording holds every frame to the end."""
    calls = _overlay_breaks_at_4(monkeypatch, same_size=False)
    out, record = tmp_path / "out", tmp_path / "r.mcap"
    line = fail(capsys, ["run", "--duration", "0.5", "--out", str(out), "--record",
                         str(record)],
                "camera.mp4", "not written", "the overlay broke on frame 4")
    assert "--record" not in line and not (out / "camera.mp4").exists()
    rec = open_recording(record)
    assert rec.complete and rec.summary is not None
    frames = [m.t for m in rec.messages(["/follower/camera/image"])]
    assert len(frames) == len(calls) > 4


def test_a_vision_overlay_that_fails_to_draw_leaves_a_whole_video_and_exits_1(
        tmp_path, capsys, monkeypatch):
    """With overlays of the camera's size the bare 4th frame takes its place: camera.mp4
    holds every frame, and the command exits 1 saying some lack the overlay."""
    import cv2

    calls = _overlay_breaks_at_4(monkeypatch, same_size=True)
    out = tmp_path / "out"
    line = fail(capsys, ["run", "--duration", "0.5", "--out", str(out)],
                "camera.mp4", "written, but", "lack the vision overlay",
                "the overlay broke on frame 4")
    cap = cv2.VideoCapture(str(out / "camera.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == len(calls) > 4, line


FAILING_CONTROLLER = """
def make(ctx):
    ticks = []

    def steer(percept):
        ticks.append(1)
        if len(ticks) == 21:
            raise RuntimeError("the controller broke on tick 21")
        return 0.0
    return steer
"""


@pytest.mark.parametrize("error", ["RuntimeError", "KeyboardInterrupt"])
def test_a_trial_that_fails_or_is_interrupted_leaves_no_camera_mp4(tmp_path, capsys,
                                                                   monkeypatch, error):
    (tmp_path / "breaks.py").write_text(FAILING_CONTROLLER.replace("RuntimeError", error))
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    try:
        code = main(["run", "--perception", "truth", "--controller", "breaks:make",
                     "--duration", "2", "--out", str(out)])
    except SystemExit as exc:
        code = exc.code
    assert code == (1 if error == "RuntimeError" else 130)
    assert not (out / "camera.mp4").exists()
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_export_video_that_fails_part_way_leaves_no_mp4(recording, tmp_path, capsys,
                                                        monkeypatch):
    import trials.recording.export as export

    calls = damage_images_at(monkeypatch, export, 5)
    mp4 = tmp_path / "v" / "camera.mp4"
    fail(capsys, ["export", str(recording), "--video", str(mp4), "--no-overlay"],
         "damaged image")
    assert len(calls) == 5 and list(mp4.parent.iterdir()) == []


def test_run_record_ros2_bag_path_checked_at_start(tmp_path, capsys):
    not_a_bag = tmp_path / "photos"
    not_a_bag.mkdir()
    t0 = time.perf_counter()
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--out", str(tmp_path / "o"),
                  "--record-format", "ros2", "--record", str(not_a_bag)], "--record",
         "not a ROS 2 bag")
    assert time.perf_counter() - t0 < 5.0 and list(not_a_bag.iterdir()) == []


@pytest.mark.parametrize(("argv", "words"), [
    (["--duration", "1e308"], "--duration (s) must be a finite number > 0 and <= 3600"),
    (["--set", "vision.loom.fit_window_s=1e308"], "fit_window_s must be a finite number <= 60"),
    (["--blur-samples", "100000", "--blur-exposure", "0.01"],
     "blur_samples must be an integer >= 1 and <= 64"),
    (["--blur-exposure", "0.1"], "blur_exposure_s (0.1 s) must not exceed the frame period"),
    (["--latency-frames", "1000000000"], "latency_frames must be an integer >= 0 and <= 1000"),
])
def test_huge_but_finite_settings_are_refused_before_the_trial(tmp_path, capsys, argv, words):
    """They ended in an OverflowError mid-trial ("internal error"), or ran for hours."""
    t0 = time.perf_counter()
    fail(capsys, ["run", "--perception", "vision", "--out", str(tmp_path / "o"), *argv], words)
    assert time.perf_counter() - t0 < 5.0 and not (tmp_path / "o" / "camera.mp4").exists()


def test_a_batch_of_huge_durations_is_refused_before_any_trial(tmp_path, capsys):
    fail(capsys, ["batch", "--seeds", "0:2", "--set", "timeout_s=1e308", "--out",
                  str(tmp_path / "b")], "--set timeout_s=1e+308", "<= 3600")
    assert not (tmp_path / "b").exists()


def test_run_names_an_earlier_runs_files_it_did_not_replace(tmp_path, capsys, caplog):
    """An --out folder of an earlier run with a video and a leader: a run without either
    keeps that camera.mp4 and follower.png as they were, warns that they are not its own, and
    does not list them; a run that writes every file of its own says nothing."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "camera.mp4").write_bytes(b"an older run's video")
    (out / "follower.png").write_bytes(b"an older run's figure")
    quick = ["run", "--perception", "truth", "--duration", "0.2", "--out", str(out)]
    with caplog.at_level("WARNING", logger="trials.cli.run"):
        assert main([*quick, "--no-video"]) == 0
    listed = capsys.readouterr().out.split("outputs:\n", 1)[1].split()
    assert sorted(Path(p).name for p in listed) == ["results.json", "trajectory.png"]
    (warned,) = [r.getMessage() for r in caplog.records]
    assert warned.startswith("follower.png, camera.mp4 in ") and "earlier run" in warned
    assert (out / "camera.mp4").read_bytes() == b"an older run's video"
    caplog.clear()
    (out / "follower.png").unlink()
    with caplog.at_level("WARNING", logger="trials.cli.run"):
        assert main(quick) == 0  # writes camera.mp4 over the old one
    assert not caplog.records
    assert (out / "camera.mp4").read_bytes() != b"an older run's video"
