"""Record the trial stream to MCAP, the robotics community's log format (Foxglove, ``mcap`` CLI).

:class:`McapRecorder` is a :class:`~trials.sim.stream.TrialSink`: attach it to a trial and every
message it observes is written as JSON (``message_encoding="json"``) on a channel whose schema is
a JSON schema (``schema_encoding="jsonschema"``), shipped in ``trials/recording/schemas/``.

Channels (``V`` is a vehicle name, e.g. ``follower``):

=========================  ===========================  ========================================
topic                      schema                       when
=========================  ===========================  ========================================
``/trial/meta``            ``loomlab.TrialMeta``        once, at the start (t = 0)
``/trial/summary``         ``loomlab.Summary``          once, at the end (missing if killed)
``/V/pose``                ``foxglove.PoseInFrame``     every control tick (true pose, ``world``)
``/tf``                    ``foxglove.FrameTransform``  ``world -> V`` at ``tf_rate_hz``; the
                                                        static ``V -> V/camera`` at the start
``/V/odometry``            ``loomlab.Odometry``         every control tick
``/V/wheel_command``       ``loomlab.WheelCommand``     every control tick
``/V/mode``                ``loomlab.Mode``             first tick and every change
``/V/switch``              ``loomlab.Switch``           every switch of primitive
``/V/camera/calibration``  ``foxglove.CameraCalibration`` once, at the start
``/V/camera/image``        ``foxglove.CompressedImage``  every frame (``png`` or ``jpeg``)
``/V/camera/overlay``      ``foxglove.CompressedImage``  every frame with an overlay, if enabled
``/V/percept``             ``loomlab.Percept``          every frame
=========================  ===========================  ========================================

Log times are trial times in nanoseconds (``round(t * 1e9)``); the exact float ``t`` is also in
each loomlab message. Messages are grouped in chunks compressed with zstd (or lz4). A chunk is
closed and flushed to the operating system whenever it holds ``chunk_size`` bytes or
``flush_interval_s`` seconds of wall time have passed, so a process killed with SIGKILL loses
at most the chunk in progress; :attr:`McapRecorder.messages_flushed` counts the messages that
are already safe.

PNG frames are lossless, so a replay sees exactly the pixels the live estimator saw and
reproduces its percepts; JPEG frames are about 5x smaller but lossy.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import time
from concurrent.futures import Future
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from contract.checks import check_number
from contract.percept import Percept, percept_to_dict
from trials.recording.frame_queue import FrameQueue
from trials.recording.messages import (
    RecorderError,
    SampleSchedule,
    calibration_message,
    camera_info_dict,
    camera_quaternion,
    check_frame,
    encode_checked_frame,
    foxglove_time,
    sample_frame_bytes,
    schema_text,
    time_ns,
    to_jsonable,
    wheel_command_dict,
    yaw_quaternion,
)
from trials.sim.stream import (
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSummary,
    VehicleSample,
)

log = logging.getLogger(__name__)

#: version of the channel layout written by this module (``/trial/meta`` ``format_version``)
FORMAT_VERSION = 1
#: the MCAP header's profile field (empty = no ROS profile)
PROFILE = ""
LIBRARY = "loomlab-recorder"

FRAME_FORMATS = ("png", "jpeg")
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


class McapRecorder:
    """A trial sink that writes the stream to an MCAP file (see the module docstring).

    Args:
        path: the ``.mcap`` file to write (its directory is created).
        frame_format: ``"png"`` (lossless, replay is exact) or ``"jpeg"``.
        jpeg_quality: 1..100, for ``"jpeg"``.
        png_level: zlib level 0..9 for ``"png"`` (1 is fast and nearly as small as 9).
        compression: chunk compression, ``"zstd"``, ``"lz4"`` or ``"none"``.
        chunk_size: bytes of messages after which a chunk is closed and flushed.
        flush_interval_s: wall time after which a chunk in progress is closed and flushed.
        tf_rate_hz: rate of the ``world -> V`` transforms on ``/tf`` (0: every tick).
        record_overlay: also record :attr:`FrameSample.overlay` images when present.
        encode_thread: encode the frames on a worker thread beside the caller
            (:mod:`trials.recording.frame_queue`; the messages keep their order); False
            encodes each in :meth:`frame`.

    Use it as a sink, or as a context manager around the calls. The file is complete (has a
    summary and footer) after :meth:`close`; before that, every flushed chunk is readable.
    """

    def __init__(self, path: str | os.PathLike, *, frame_format: str = "png",
                 jpeg_quality: int = 90, png_level: int = 1, compression: str = "zstd",
                 chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0,
                 tf_rate_hz: float = 30.0, record_overlay: bool = False,
                 encode_thread: bool = True) -> None:
        if frame_format not in FRAME_FORMATS:
            raise RecorderError(f"frame_format must be one of {FRAME_FORMATS}, got "
                                f"{frame_format!r}")
        if compression not in COMPRESSIONS:
            raise RecorderError(f"compression must be one of {tuple(COMPRESSIONS)}, got "
                                f"{compression!r}")
        if not (isinstance(jpeg_quality, int) and 1 <= jpeg_quality <= 100):
            raise RecorderError(f"jpeg_quality must be an int in 1..100, got {jpeg_quality!r}")
        if not (isinstance(png_level, int) and 0 <= png_level <= 9):
            raise RecorderError(f"png_level must be an int in 0..9, got {png_level!r}")
        if not (isinstance(chunk_size, int) and chunk_size >= 1024):
            raise RecorderError(f"chunk_size must be an int >= 1024 bytes, got {chunk_size!r}")
        for name, value in (("flush_interval_s", flush_interval_s), ("tf_rate_hz", tf_rate_hz)):
            check_number(name, value, error=RecorderError, ge=0)
        self.path = Path(path)
        self.frame_format = frame_format
        self.jpeg_quality = jpeg_quality
        self.png_level = png_level
        self.compression = compression
        self.chunk_size = chunk_size
        self.flush_interval_s = float(flush_interval_s)
        self.tf_period_s = 0.0 if tf_rate_hz == 0 else 1.0 / float(tf_rate_hz)
        self.record_overlay = record_overlay
        #: messages handed to the writer / messages in chunks already flushed to the OS
        self.messages_written = 0
        self.messages_flushed = 0
        self.chunks_flushed = 0
        #: wall time spent inside the sink's methods, s (for the overhead benchmark)
        self.busy_s = 0.0
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._meta: TrialMeta | None = None
        self._pending_bytes = 0
        self._last_flush = time.monotonic()
        self._schedule = SampleSchedule(self.tf_period_s)
        self._frames = FrameQueue(threaded=encode_thread)
        self._closed = False

    # -- context manager ------------------------------------------------------------------------

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed:
            self.close(None)

    # -- sink protocol --------------------------------------------------------------------------

    def start(self, meta: TrialMeta) -> None:
        """Open the file and write the schemas, the trial metadata and the calibrations."""
        t0 = time.perf_counter()
        if self._writer is not None:
            raise RecorderError(f"{self.path}: start() called twice")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=2**62,
                              compression=COMPRESSIONS[self.compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._meta = meta
        ns0 = time_ns(meta.t0)
        cameras = {str(k): camera_info_dict(v) for k, v in meta.cameras.items()}
        self._write("/trial/meta", "loomlab.TrialMeta", ns0, {
            "timestamp": foxglove_time(ns0), "format_version": FORMAT_VERSION,
            "world_name": str(meta.world_name), "world_text": str(meta.world_text),
            "seed": int(meta.seed), "perception": str(meta.perception),
            "physics_hz": float(meta.physics_hz), "control_hz": float(meta.control_hz),
            "vehicles": [str(v) for v in meta.vehicles], "cameras": cameras,
            "versions": {str(k): str(v) for k, v in meta.versions.items()},
            "settings": to_jsonable(dict(meta.settings)),
            "recording": {"frame_format": self.frame_format, "jpeg_quality": self.jpeg_quality,
                          "png_level": self.png_level, "compression": self.compression,
                          "chunk_size": self.chunk_size},
        })
        self._writer.add_metadata("loomlab", {
            "world_name": str(meta.world_name), "seed": str(meta.seed),
            "perception": str(meta.perception), "format_version": str(FORMAT_VERSION),
            **{f"version.{k}": str(v) for k, v in meta.versions.items()}})
        for key, info in meta.cameras.items():
            frame_id = f"{key}/camera"
            self._write(f"/{key}/camera/calibration", "foxglove.CameraCalibration", ns0,
                        calibration_message(ns0, frame_id, info))
            self._write("/tf", "foxglove.FrameTransform", ns0, {
                "timestamp": foxglove_time(ns0), "parent_frame_id": str(key),
                "child_frame_id": frame_id,
                "translation": dict(zip("xyz", (float(v) for v in info.offset_m), strict=True)),
                "rotation": camera_quaternion(info.yaw_deg, info.pitch_deg, info.roll_deg)})
        # the start of the trial is always on disk at once
        self.flush()
        self.busy_s += time.perf_counter() - t0

    def vehicle(self, sample: VehicleSample, odom_t: float | None = None) -> None:
        """Write the pose, odometry, wheel command (and mode, on change) of one tick.

        ``odom_t`` (or ``sample.odom_t`` when the sample has it) is the odometry reading's own
        time, recorded when it differs from the tick time so that a replay can give the
        estimator exactly the reading it saw."""
        t0 = time.perf_counter()
        s = sample
        if odom_t is None:
            odom_t = getattr(sample, "odom_t", None)
        ns = time_ns(s.t)
        ts = foxglove_time(ns)
        name = str(s.vehicle)
        q = yaw_quaternion(s.theta)
        self._write(f"/{name}/pose", "foxglove.PoseInFrame", ns, {
            "timestamp": ts, "frame_id": "world",
            "pose": {"position": {"x": s.x, "y": s.y, "z": 0.0}, "orientation": q}})
        if self._schedule.tf_due(name, s.t):
            self._write("/tf", "foxglove.FrameTransform", ns, {
                "timestamp": ts, "parent_frame_id": "world", "child_frame_id": name,
                "translation": {"x": s.x, "y": s.y, "z": 0.0}, "rotation": q})
        odometry = {"x": s.odom_x, "y": s.odom_y, "theta": s.odom_theta, "v": s.odom_v,
                    "omega": s.odom_omega}
        if odom_t is not None and odom_t != s.t:
            odometry["t"] = float(odom_t)
        self._write(f"/{name}/odometry", "loomlab.Odometry", ns, {
            "timestamp": ts, "t": s.t, "vehicle": name, "odometry": odometry,
            "truth": {"x": s.x, "y": s.y, "theta": s.theta, "v": s.v, "omega": s.omega}})
        self._write(f"/{name}/wheel_command", "loomlab.WheelCommand", ns,
                    {"timestamp": ts} | wheel_command_dict(s))
        if self._schedule.mode_changed(name, str(s.mode)):
            self._write(f"/{name}/mode", "loomlab.Mode", ns,
                        {"timestamp": ts, "t": s.t, "vehicle": name, "mode": str(s.mode)})
        self._maybe_flush()
        self.busy_s += time.perf_counter() - t0

    def frame(self, sample: FrameSample) -> None:
        """Write the camera image (and overlay) and the percept computed from it."""
        t0 = time.perf_counter()
        ns = time_ns(sample.t)
        ts = foxglove_time(ns)
        name = str(sample.vehicle)
        self._write_image(f"/{name}/camera/image", ns, ts, name, self.frame_format,
                          sample_frame_bytes(self._frames, sample, self.frame_format,
                                             self.jpeg_quality, self.png_level))
        if self.record_overlay and sample.overlay is not None:
            over = check_frame(sample.overlay).copy()
            self._write_image(f"/{name}/camera/overlay", ns, ts, name, "jpeg",
                              self._frames.encode(encode_checked_frame, over, "jpeg",
                                                  self.jpeg_quality))
        self._write_percept(sample.t, name, sample.percept)
        self._maybe_flush()
        self.busy_s += time.perf_counter() - t0

    def _write_image(self, topic: str, ns: int, ts: dict[str, int], vehicle: str,
                     frame_format: str, encoded: Future[bytes]) -> None:
        """Write a ``foxglove.CompressedImage`` once its frame is encoded (in order)."""
        channel = self._channel(topic, "foxglove.CompressedImage")

        def write(data: bytes) -> None:
            self._add(channel, ns, json.dumps({
                "timestamp": ts, "frame_id": f"{vehicle}/camera",
                "data": base64.b64encode(data).decode("ascii"), "format": frame_format},
                separators=(",", ":")).encode())

        self._frames.write(write, encoded=encoded)

    def percept(self, t: float, vehicle: str, percept: Percept) -> None:
        """Write a percept without a frame (e.g. percepts of real footage without images)."""
        self._write_percept(t, str(vehicle), percept)
        self._maybe_flush()

    def odometry(self, t: float, vehicle: str, x: float, y: float, theta: float, v: float,
                 omega: float) -> None:
        """Write an odometry reading without true state or command (real footage): the
        ``/V/odometry`` message (``truth: null``) and the pose on ``/V/pose``."""
        ns = time_ns(t)
        ts = foxglove_time(ns)
        name = str(vehicle)
        self._write(f"/{name}/pose", "foxglove.PoseInFrame", ns, {
            "timestamp": ts, "frame_id": "odom",
            "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": yaw_quaternion(theta)}})
        self._write(f"/{name}/odometry", "loomlab.Odometry", ns, {
            "timestamp": ts, "t": t, "vehicle": name,
            "odometry": {"x": x, "y": y, "theta": theta, "v": v, "omega": omega}, "truth": None})
        self._maybe_flush()

    def _write_percept(self, t: float, vehicle: str, percept: Percept) -> None:
        ns = time_ns(t)
        self._write(f"/{vehicle}/percept", "loomlab.Percept", ns, {
            "timestamp": foxglove_time(ns), "t": t, "vehicle": vehicle,
            "percept": percept_to_dict(percept)})

    def switch(self, event: SwitchEvent) -> None:
        """Write one change of primitive."""
        t0 = time.perf_counter()
        ns = time_ns(event.t)
        self._write(f"/{event.vehicle}/switch", "loomlab.Switch", ns, {
            "timestamp": foxglove_time(ns), "t": event.t, "vehicle": str(event.vehicle),
            "from_primitive": str(event.from_primitive), "to_primitive": str(event.to_primitive),
            "reason": str(event.reason)})
        self._maybe_flush()
        self.busy_s += time.perf_counter() - t0

    def close(self, summary: TrialSummary | None) -> None:
        """Write the summary (when given), the index and the footer, and close the file.

        A recorder that was never started does nothing. Calling it twice is harmless."""
        if self._closed or self._writer is None:
            self._closed = True
            return
        t0 = time.perf_counter()
        try:
            if summary is not None:
                ns = time_ns(summary.t)
                self._write("/trial/summary", "loomlab.Summary", ns, {
                    "timestamp": foxglove_time(ns), "t": float(summary.t),
                    "outcome": str(summary.outcome),
                    "metrics": to_jsonable(dict(summary.metrics))})
            self._frames.drain()
            self._writer.finish()
            self.messages_flushed = self.messages_written
        finally:
            self._closed = True
            self._frames.discard()  # nothing is left after drain(), unless it failed
            if self._file is not None:
                self._file.close()
            self.busy_s += time.perf_counter() - t0
        log.info("recorded %d messages to %s", self.messages_written, self.path)

    # -- writing --------------------------------------------------------------------------------

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the operating system."""
        if self._writer is None or self._closed:
            return
        self._writer.flush()
        if self.messages_flushed != self.messages_written:
            self.chunks_flushed += 1
        self.messages_flushed = self.messages_written
        self._pending_bytes = 0
        self._last_flush = time.monotonic()

    def _maybe_flush(self) -> None:
        if (self._pending_bytes >= self.chunk_size
                or time.monotonic() - self._last_flush >= self.flush_interval_s):
            self.flush()

    def _channel(self, topic: str, schema: str) -> int:
        channel = self._channels.get(topic)
        if channel is not None:
            return channel
        assert self._writer is not None
        schema_id = self._schemas.get(schema)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema, "jsonschema", schema_text(schema))
            self._schemas[schema] = schema_id
        channel = self._writer.register_channel(topic, "json", schema_id)
        self._channels[topic] = channel
        return channel

    def _write(self, topic: str, schema: str, ns: int, message: dict[str, Any]) -> None:
        if self._writer is None or self._closed:
            raise RecorderError(f"{self.path}: the recorder is not started or already closed")
        channel = self._channel(topic, schema)
        try:
            data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
        except ValueError as exc:
            raise RecorderError(f"{self.path}: message on {topic} at t={ns / 1e9:.6f} s is not "
                                f"finite JSON ({exc})") from None
        self._frames.write(self._add, channel, ns, data)

    def _add(self, channel: int, ns: int, data: bytes) -> None:
        assert self._writer is not None
        self._writer.add_message(channel, log_time=ns, data=data, publish_time=ns)
        self.messages_written += 1
        self._pending_bytes += len(data) + 31  # message record overhead
