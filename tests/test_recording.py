"""Recording to MCAP: read-back with the mcap library, schemas, chunking, truncation, damage."""

from __future__ import annotations

import base64
import json
import math
import pickle
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import pytest
import recording_stream as rs
from mcap.reader import make_reader
from mcap.stream_reader import breakup_chunk

from trials.cli.main import main
from trials.recording.messages import SCHEMA_NAMES, RecorderError, camera_quaternion, schema_text
from trials.recording.reader import RecordingError, open_recording
from trials.recording.recorder import McapRecorder
from trials.sim.stream import GuardedSink, TrialSummary

SECONDS = 2.5
TICKS = int(SECONDS * 30)


@pytest.fixture(scope="module")
def png_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, McapRecorder]:
    path = tmp_path_factory.mktemp("rec") / "trial.mcap"
    rec = rs.record(path, SECONDS, chunk_size=256 * 1024)
    return path, rec  # type: ignore[return-value]


def _rotate(q: dict[str, float], v: np.ndarray) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return r @ v


def test_mcap_library_reads_every_message_and_each_validates(png_recording) -> None:
    path, recorder = png_recording
    counts: dict[str, int] = {}
    validators: dict[int, jsonschema.Draft7Validator] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert len(summary.chunk_indexes) >= 10  # 2 s of PNG frames in 256 KiB chunks
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in validators:
                spec = json.loads(schema.data)
                jsonschema.Draft7Validator.check_schema(spec)
                validators[schema.id] = jsonschema.Draft7Validator(spec)
            errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
            assert errors == [], (channel.topic, errors[:1])
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert sum(counts.values()) == recorder.messages_written
    assert summary.statistics.message_count == recorder.messages_written
    assert counts["/follower/camera/image"] == TICKS
    assert counts["/follower/percept"] == TICKS
    assert counts["/follower/odometry"] == TICKS
    assert counts["/follower/wheel_command"] == TICKS
    assert counts["/follower/pose"] == TICKS
    assert counts["/follower/switch"] == 1  # the stream switches every 2 s
    assert counts["/trial/meta"] == counts["/trial/summary"] == 1
    assert counts["/follower/camera/calibration"] == 1
    assert counts["/tf"] == TICKS + 1  # world -> follower at 30 Hz, plus the static camera
    assert len(validators) == len(SCHEMA_NAMES)


def test_png_frames_and_values_read_back_exactly(png_recording) -> None:
    path, _ = png_recording
    items = list(rs.stream(SECONDS))
    frames = [i for i in items if type(i).__name__ == "FrameSample"]
    samples = [i for i in items if type(i).__name__ == "VehicleSample"]
    rec = open_recording(path)
    assert rec.complete and not rec.truncated and rec.problem == ""
    images = [m.data for m in rec.messages(["/follower/camera/image"])]
    for fs, msg in zip(frames, images, strict=True):
        raw = base64.b64decode(msg["data"])
        rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR),
                           cv2.COLOR_BGR2RGB)
        assert np.array_equal(rgb, fs.rgb)
    odo = [m.data for m in rec.messages(["/follower/odometry"])]
    assert [o["t"] for o in odo] == [s.t for s in samples]
    assert [o["truth"]["x"] for o in odo] == [s.x for s in samples]
    assert [o["odometry"]["omega"] for o in odo] == [s.odom_omega for s in samples]
    poses = [m.data["pose"] for m in rec.messages(["/follower/pose"])]
    theta = [2 * math.atan2(p["orientation"]["z"], p["orientation"]["w"]) for p in poses]
    assert np.max(np.abs(np.array(theta) - [s.theta for s in samples])) < 1e-12
    meta = rec.require_meta()
    assert meta["world_text"] == rs.meta().world_text
    assert meta["seed"] == 0 and meta["versions"] == {"loomlab": "test"}
    assert meta["settings"]["tuple"] == [1, 2] and meta["settings"]["path"] == "/x"
    assert rec.summary is not None and rec.summary["outcome"] == "timeout"
    assert abs(rec.duration_s - SECONDS) < 1e-9


def test_camera_transform_points_the_optical_axis_ahead() -> None:
    # optical frame: z forward, x right, y down; body: x ahead, y left, z up
    q = camera_quaternion(0.0, 0.0)
    assert np.allclose(_rotate(q, np.array([0, 0, 1.0])), [1, 0, 0], atol=1e-12)
    assert np.allclose(_rotate(q, np.array([1.0, 0, 0])), [0, -1, 0], atol=1e-12)
    q = camera_quaternion(90.0, 10.0)  # left camera pitched down 10 degrees
    z = _rotate(q, np.array([0, 0, 1.0]))
    assert np.allclose(z, [0, math.cos(math.radians(10)), -math.sin(math.radians(10))],
                       atol=1e-12)


def test_jpeg_and_lz4_options(tmp_path: Path, png_recording) -> None:
    png_path, _ = png_recording
    path = tmp_path / "jpeg.mcap"
    rs.record(path, SECONDS, frame_format="jpeg", jpeg_quality=80, compression="lz4")
    rec = open_recording(path)
    assert rec.compression == {"lz4"}
    assert rec.require_meta()["recording"]["frame_format"] == "jpeg"
    assert path.stat().st_size < 0.5 * png_path.stat().st_size
    first = next(iter(rec.messages(["/follower/camera/image"]))).data
    assert first["format"] == "jpeg"
    rgb = cv2.imdecode(np.frombuffer(base64.b64decode(first["data"]), np.uint8),
                       cv2.IMREAD_COLOR)[:, :, ::-1]
    original = next(i for i in rs.stream(0.1) if type(i).__name__ == "FrameSample").rgb
    err = np.abs(rgb.astype(float) - original).mean()
    assert 0.5 < err < 30.0  # lossy, but the same picture


def test_bad_options_and_frames_raise_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(RecorderError, match="frame_format"):
        McapRecorder(tmp_path / "x.mcap", frame_format="gif")
    with pytest.raises(RecorderError, match="compression"):
        McapRecorder(tmp_path / "x.mcap", compression="bz2")
    with pytest.raises(RecorderError, match="chunk_size"):
        McapRecorder(tmp_path / "x.mcap", chunk_size=10)
    with pytest.raises(RecorderError, match="unknown schema"):
        schema_text("loomlab.Nothing")
    rec = McapRecorder(tmp_path / "x.mcap")
    rec.start(rs.meta())
    frame = next(i for i in rs.stream(0.1) if type(i).__name__ == "FrameSample")
    with pytest.raises(RecorderError, match="uint8 RGB"):
        rec.frame(type(frame)(frame.t, "follower", frame.rgb.astype(np.float32), frame.percept))
    # behind a GuardedSink the failure is logged once and the rest is dropped, never raised
    guarded = GuardedSink(rec)
    guarded.frame(type(frame)(frame.t, "follower", frame.rgb[:, :, 0:2], frame.percept))
    assert isinstance(guarded.failed, RecorderError)
    rec.close(None)


def test_chunks_are_on_disk_while_recording(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    rec = McapRecorder(path, chunk_size=64 * 1024, flush_interval_s=60.0)
    rec.start(rs.meta())
    rs.feed(rec, rs.stream(1.0))
    assert rec.chunks_flushed >= 5
    assert 0 < rec.messages_flushed <= rec.messages_written
    live = open_recording(path)  # the writer is still open: no footer yet
    assert live.truncated and not live.complete
    assert live.message_count == rec.messages_flushed
    rec.close(TrialSummary(1.0, "timeout", {}))
    done = open_recording(path)
    assert done.complete and done.message_count == rec.messages_written


def _chunk_ends(path: Path) -> list[tuple[int, int]]:
    """(end offset, messages) of every chunk, from the complete file's own index."""
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        out = []
        for ci in summary.chunk_indexes:
            from mcap.records import Chunk
            from mcap.stream_reader import StreamReader

            fh.seek(ci.chunk_start_offset)
            chunk = next(StreamReader(fh, skip_magic=True, emit_chunks=True).records)
            assert isinstance(chunk, Chunk)
            n = sum(1 for r in breakup_chunk(chunk) if type(r).__name__ == "Message")
            out.append((ci.chunk_start_offset + ci.chunk_length, n))
    return out


def test_truncated_file_yields_every_complete_chunk(tmp_path: Path, png_recording) -> None:
    src, _ = png_recording
    ends = _chunk_ends(src)
    data = src.read_bytes()
    for frac in (0.13, 0.5, 0.77, 0.999):
        cut = int(len(data) * frac)
        path = tmp_path / f"cut{frac}.mcap"
        path.write_bytes(data[:cut])
        rec = open_recording(path)
        expected = sum(n for end, n in ends if end <= cut)
        assert rec.truncated and not rec.complete, frac
        assert "did not close the file" in rec.problem
        assert rec.message_count == expected, frac
        assert sum(1 for _ in rec.messages()) == expected
        assert rec.meta is not None
        assert (rec.summary is None) == (expected < sum(n for _, n in ends))  # in the last chunk


def test_damaged_and_foreign_files_give_clear_errors(tmp_path: Path, png_recording,
                                                     capsys: pytest.CaptureFixture) -> None:
    src, _ = png_recording
    data = bytearray(src.read_bytes())
    ends = _chunk_ends(src)
    flipped = tmp_path / "flipped.mcap"
    mid = (ends[3][0] + ends[4][0]) // 2  # inside the fifth chunk's compressed data
    data[mid] ^= 0xFF
    data[mid + 1] ^= 0x55
    flipped.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"flipped.mcap: corrupted recording: chunk"):
        open_recording(flipped)
    kept = open_recording(flipped, on_corrupt="stop")
    assert kept.message_count == sum(n for _, n in ends[:4])
    text = tmp_path / "notes.mcap"
    text.write_text("this is not a recording\n")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        open_recording(text)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(RecordingError, match="only 0 bytes"):
        open_recording(empty)
    header_only = tmp_path / "header.mcap"
    header_only.write_bytes(bytes(data[:40]))
    with pytest.raises(RecordingError, match="no complete chunk|before the MCAP header"):
        open_recording(header_only)
    with pytest.raises(FileNotFoundError):
        open_recording(tmp_path / "missing.mcap")
    for bad in (flipped, text, empty):
        with pytest.raises(SystemExit) as exc:
            main(["info", str(bad)])
        assert exc.value.code == 1
        err = capsys.readouterr().err
        assert err.startswith("loomlab info: error:") and str(bad) in err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1


class _Trap:
    """Unpickling this object writes a marker file: proof that the payload was executed."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "unpickled"))


def test_a_pickled_channel_is_refused_not_executed(tmp_path: Path) -> None:
    """A recording whose channel claims the pickle encoding is an error naming the channel;
    the payload is never unpickled."""
    from mcap.writer import Writer

    marker = tmp_path / "executed"
    path = tmp_path / "pickled.mcap"
    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start()
        schema = writer.register_schema("trap", "", b"")
        channel = writer.register_channel("/follower/odometry", "pickle", schema)
        writer.add_message(channel, 1, pickle.dumps(_Trap(marker)), 1)
        writer.finish()
    rec = open_recording(path)
    with pytest.raises(RecordingError, match="/follower/odometry has message encoding "
                                             "'pickle'; loomlab reads only 'json'"):
        list(rec.messages())
    assert not marker.exists()


def test_info_cli_reports_channels_and_metadata(png_recording,
                                                capsys: pytest.CaptureFixture) -> None:
    path, recorder = png_recording
    assert main(["info", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "complete" and d["messages"] == recorder.messages_written
    assert abs(d["duration_s"] - SECONDS) < 1e-9
    topics = {c["topic"]: c for c in d["channels"]}
    assert topics["/follower/camera/image"]["messages"] == TICKS
    assert abs(topics["/follower/odometry"]["rate_hz"] - 30.0) < 1e-6
    # each channel's first and last log time: the stream's ticks run k / 30 s, k < TICKS
    odometry_times = [0.0, (TICKS - 1) / 30.0]
    assert topics["/follower/odometry"]["first_s"] == pytest.approx(odometry_times[0], abs=1e-9)
    assert topics["/follower/odometry"]["last_s"] == pytest.approx(odometry_times[-1], abs=1e-9)
    assert topics["/trial/meta"]["first_s"] == topics["/trial/meta"]["last_s"] == 0.0
    assert d["meta"]["world_name"] == "bamberger-corridor" and d["meta"]["seed"] == 0
    assert d["world_text_chars"] == len(rs.meta().world_text)
    assert "world_text" not in d
    assert main(["info", str(path), "--json", "--world"]) == 0
    assert json.loads(capsys.readouterr().out)["world_text"] == rs.meta().world_text
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "status:      complete" in text and "/follower/camera/image" in text
    assert "foxglove.CompressedImage" in text and "world_name:  bamberger-corridor" in text
    row = next(line.split() for line in text.splitlines()
               if line.startswith("/follower/odometry "))
    assert row[-2:] == [f"{odometry_times[0]:.3f}", f"{odometry_times[-1]:.3f}"]


def test_camera_size_limit_of_the_trial_metadata(png_recording) -> None:
    """A recorded ``/trial/meta`` conforms; a camera of exactly 4096 x 4096 pixels (the limit
    docs/recording.md states) is allowed, one pixel row or column more (or the same count in a
    long strip) is refused naming the camera; a schema loomlab does not know is never
    checked."""
    from trials.recording.validate import message_problem

    path, _ = png_recording
    with open(path, "rb") as fh:
        (raw,) = [m.data for _, c, m in make_reader(fh).iter_messages(topics=["/trial/meta"])]
    meta = json.loads(raw)
    assert message_problem("loomlab.TrialMeta", meta) is None
    (name,) = meta["cameras"]
    cam = meta["cameras"][name]
    for (w, h), refused in (((4096, 4096), False), ((4097, 4096), True), ((4096, 4097), True),
                            ((2 ** 24, 1), False), ((2 ** 24 + 1, 1), True),
                            ((8192, 8192), True)):
        cam["width"], cam["height"] = w, h
        problem = message_problem("loomlab.TrialMeta", meta)
        if refused:
            assert problem is not None and problem.startswith(f"field $.cameras.{name}: a "
                                                              f"{w}x{h} camera is over"), problem
        else:
            assert problem is None, (w, h, problem)
    cam["width"] = 0
    assert message_problem("loomlab.TrialMeta", meta).startswith("field $.cameras.")
    assert message_problem("someone.Else", {"width": "any"}) is None
