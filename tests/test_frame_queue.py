"""Frames encoded beside the recorder (trials/recording/frame_queue.py): the writes keep the
order of the calls, the caller does not wait for an encoding unless too many are pending, an
encoder's error reaches the caller, and both recorders write the same messages with the
encoder thread as without it."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.recording_stream import feed, meta, stream
from trials.recording.frame_queue import FrameQueue
from trials.recording.messages import RecorderError
from trials.recording.recorder import McapRecorder
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.sim.stream import TrialSummary


def _slow(delay_s: float, value: bytes) -> bytes:
    time.sleep(delay_s)  # releases the GIL, as OpenCV's encoder does
    return value


@settings(max_examples=40, deadline=None)
@given(ops=st.lists(st.tuples(st.booleans(), st.integers(0, 3)), min_size=1, max_size=25),
       max_pending=st.integers(1, 4), threaded=st.booleans())
def test_writes_come_out_in_the_order_of_the_calls(ops: list[tuple[bool, int]],
                                                    max_pending: int, threaded: bool) -> None:
    """Whatever mix of plain writes and frames (each encoding for 0-3 ms), the written values
    are the calls' own, in the calls' order."""
    queue = FrameQueue(max_pending=max_pending, threaded=threaded)
    out: list[tuple[int, bytes | None]] = []
    for k, (is_frame, ms) in enumerate(ops):
        if is_frame:
            fut = queue.encode(_slow, ms / 1000.0, bytes([k]))
            queue.write(lambda data, k: out.append((k, data)), k, encoded=fut)
        else:
            queue.write(lambda k: out.append((k, None)), k)
    queue.drain()
    queue.shutdown()
    assert [k for k, _ in out] == list(range(len(ops)))
    assert all(data == bytes([k]) for k, data in out if data is not None)
    assert [data is not None for _, data in out] == [f for f, _ in ops]


def test_the_caller_goes_on_while_a_frame_is_encoded() -> None:
    """A write behind a frame that is still encoding waits in the queue, and the call returns:
    the encoder is held until the caller has made three more calls."""
    release = threading.Event()
    queue = FrameQueue(max_pending=4)
    out: list[str] = []
    fut = queue.encode(lambda: b"frame" if release.wait(10.0) else b"timeout")
    queue.write(lambda data: out.append(data.decode()), encoded=fut)
    for name in ("odom", "pose", "percept"):
        queue.write(out.append, name)
    assert out == []  # all behind the frame, none lost, the caller not held
    release.set()
    queue.drain()
    queue.shutdown()
    assert out == ["frame", "odom", "pose", "percept"]
    assert queue.waits == 0


def test_the_caller_waits_once_too_many_frames_are_pending() -> None:
    """With ``max_pending`` frames encoding, the next frame's write waits for the oldest."""
    release = threading.Event()
    queue = FrameQueue(max_pending=2)
    out: list[bytes] = []
    for k in range(2):
        queue.write(out.append, encoded=queue.encode(
            lambda k=k: bytes([k]) if release.wait(10.0) else b""))
    third = threading.Thread(target=lambda: queue.write(
        out.append, encoded=queue.encode(lambda: b"\x02")))
    third.start()
    third.join(0.3)
    assert third.is_alive()  # held: a third frame would exceed max_pending
    release.set()
    third.join(10.0)
    assert not third.is_alive()
    queue.drain()
    queue.shutdown()
    assert out == [b"\x00", b"\x01", b"\x02"]
    assert queue.waits >= 1


def test_an_encoders_error_reaches_the_caller_and_the_order_holds() -> None:
    """An encoding that fails raises its error at the caller's next call (here drain()); the
    writes queued behind it are still made, in order."""
    release = threading.Event()
    queue = FrameQueue()
    out: list[object] = []

    def fail() -> bytes:
        release.wait(10.0)
        raise RecorderError("OpenCV could not encode a (2, 2, 3) frame as png")

    queue.write(out.append, encoded=queue.encode(fail))
    queue.write(out.append, "after")
    release.set()
    with pytest.raises(RecorderError, match="could not encode"):
        queue.drain()
    queue.drain()
    queue.shutdown()
    assert out == ["after"]


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="max_pending"):
        FrameQueue(max_pending=0)


def _mcap_messages(path: Path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return [(channel.topic, message.log_time, message.data)
                for _, channel, message in make_reader(fh).iter_messages(log_time_order=False)]


def _bag_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """A ROS 2 bag's messages as ``rosbags`` reads them, which must be its file's messages in
    the order they were written (read with ``mcap``: ``rosbags`` sorts by time)."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        by_rosbags = [(con.topic, ns, bytes(raw)) for con, ns, raw in reader.messages()]
    (storage,) = path.glob("*.mcap")
    in_file = _mcap_messages(storage)
    assert sorted(in_file, key=lambda m: m[1]) == sorted(by_rosbags, key=lambda m: m[1])
    return in_file


@pytest.mark.parametrize("kind", ["mcap", "ros2"])
def test_a_recorder_writes_the_same_messages_with_the_encoder_thread(kind: str,
                                                                      tmp_path: Path) -> None:
    """The same stream (3 s at 30 Hz, PNG frames and a JPEG overlay-free MCAP) recorded with
    the frames encoded in the recorder's call and on the worker thread: the files hold the same
    messages in the same order, read back by mcap's and rosbags' own readers."""
    got = {}
    for threaded in (False, True):
        path = tmp_path / (f"{threaded}.mcap" if kind == "mcap" else f"bag_{threaded}")
        rec = (McapRecorder(path, encode_thread=threaded) if kind == "mcap"
               else Ros2BagRecorder(path, encode_thread=threaded))
        rec.start(meta())
        feed(rec, stream(3.0))
        rec.close(TrialSummary(3.0, "timeout", {"time_s": 3.0}))
        got[threaded] = _mcap_messages(path) if kind == "mcap" else _bag_messages(path)
    assert len(got[True]) > 90 * 3
    assert got[True] == got[False]


def test_an_encoded_frame_waits_behind_a_frame_still_encoding(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    """``encoded_frame`` (export's path, bytes already encoded) right after a ``frame`` whose
    encoding takes 0.2 s: the bag holds the two images in the order of the calls."""
    import trials.recording.messages as messages
    from trials.sim.stream import FrameSample

    real = messages.encode_checked_frame
    monkeypatch.setattr(messages, "encode_checked_frame", lambda *a: _slow(0.2, real(*a)))
    rec = Ros2BagRecorder(tmp_path / "bag")
    rec.start(meta())
    first = next(s for s in stream(0.1) if isinstance(s, FrameSample))
    rec.frame(first)
    rec.encoded_frame(1.0, "follower", real(first.rgb, "png"), "png", None)
    rec.close(None)
    stamps = [ns for topic, ns, _ in _bag_messages(tmp_path / "bag")
              if topic.endswith("image_raw/compressed")]
    assert stamps == [0, 1_000_000_000]
