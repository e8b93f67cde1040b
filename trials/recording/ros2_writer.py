"""Record the trial stream as a ROS 2 bag that ``ros2 bag play`` accepts.

:class:`Ros2BagRecorder` is a :class:`~trials.sim.stream.TrialSink` (like
:class:`~trials.recording.recorder.McapRecorder`): attach it to a trial and it writes a ROS 2
bag directory (``metadata.yaml`` and one storage file, MCAP by default, sqlite3 by option)
with standard messages in CDR, serialized by ``rosbags`` (no ROS install needed). ``V`` is a
vehicle (``follower``, ``leader``):

=============================  ==================================  ==========================
topic                          type                                when
=============================  ==================================  ==========================
``/V/camera/image_raw/         ``sensor_msgs/msg/CompressedImage``  every frame (``png``, or
compressed``                                                       ``jpeg`` by option)
``/V/camera/camera_info``      ``sensor_msgs/msg/CameraInfo``      with every frame
``/V/odom``                    ``nav_msgs/msg/Odometry``           every control tick: the
                                                                   rover's (drifting)
                                                                   odometry, ``V/odom`` ->
                                                                   ``V/base_link``
``/V/pose``                    ``geometry_msgs/msg/PoseStamped``   every tick: the true pose
                                                                   in ``world``
``/tf``                        ``tf2_msgs/msg/TFMessage``          ``world -> V/base_link``
                                                                   (true pose) at
                                                                   ``tf_rate_hz``
``/tf_static``                 ``tf2_msgs/msg/TFMessage``          once: ``V/base_link ->
                                                                   V/camera`` (optical frame,
                                                                   transient local)
``/V/cmd_vel``                 ``geometry_msgs/msg/Twist``         every tick: ``linear.x =
                                                                   cmd_v``, ``angular.z =
                                                                   cmd_v * cmd_u``
``/V/wheel_command``           ``std_msgs/msg/String``             every tick: JSON
                                                                   ``loomlab.WheelCommand``
``/V/percept``                 ``std_msgs/msg/String``             every frame: JSON
                                                                   ``loomlab.Percept``
``/V/mode``                    ``std_msgs/msg/String``             first tick and every
                                                                   change: JSON
                                                                   ``loomlab.Mode``
``/V/switch``                  ``std_msgs/msg/String``             every switch: JSON
                                                                   ``loomlab.Switch``
``/trial/meta``                ``std_msgs/msg/String``             once: JSON
                                                                   ``loomlab.TrialMeta``
``/trial/summary``             ``std_msgs/msg/String``             once at the end: JSON
                                                                   ``loomlab.Summary``
=============================  ==================================  ==========================

Header stamps and the bag's receive times are the simulation time (``round(t * 1e9)`` ns,
starting at 0; play with ``ros2 bag play --clock`` for nodes with ``use_sim_time``). The JSON
strings are the loomlab MCAP messages of the same name (schemas in
``trials/recording/schemas/``). The bag is written into a hidden ``.NAME.partial`` folder beside
``path`` and moved to ``path`` by :meth:`close`, so a bag at ``path`` is always complete; a bag
already at ``path`` (a directory with ``metadata.yaml`` and nothing but the bag's own files) is
replaced then; a folder that holds anything else is refused.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shutil
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np

from contract.percept import Percept, percept_to_dict
from trials.recording.frame_queue import FrameQueue
from trials.recording.messages import (
    RecorderError,
    SampleSchedule,
    camera_info_dict,
    camera_quaternion,
    sample_frame_bytes,
    time_ns,
    to_jsonable,
    wheel_command_dict,
)
from trials.recording.ros2_messages import (
    BAG_VERSION,
    FORMAT_VERSION,
    FRAME_FORMATS,
    STORAGES,
    STRING,
    TYPES,
    qos,
    topics_of,
    yaw_q,
)
from trials.sim.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSummary,
    VehicleSample,
)

log = logging.getLogger(__name__)

#: the largest ``metadata.yaml`` read when deciding whether a folder is a bag (bytes)
_MAX_METADATA_BYTES = 1 << 20


def _bag_files(path: Path) -> set[str] | None:
    """The names of a ROS 2 bag's own files in the folder ``path`` (``metadata.yaml``, the
    storage files it lists and SQLite's ``-wal``/``-shm`` beside them); None when ``path``
    is no bag."""
    import yaml

    meta = path / "metadata.yaml"
    try:
        if not meta.is_file() or meta.stat().st_size > _MAX_METADATA_BYTES:
            return None
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        listed = [str(f) for f in info.get("relative_file_paths") or []]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return None
    if not all(f and f not in (".", "..") and Path(f).name == f and "\\" not in f
               for f in listed):
        return None  # a storage file outside the folder is no bag loomlab replaces
    return {"metadata.yaml", *listed, *(f + "-wal" for f in listed),
            *(f + "-shm" for f in listed)}


def replace_problem(path: str | os.PathLike) -> str | None:
    """Why a new bag may not replace what is at ``path``: it is not a ROS 2 bag, or the
    folder holds more than the bag's own files (which alone are replaced); None when nothing
    is there or it may be replaced."""
    p = Path(path)
    if p.is_symlink():
        return "is a symbolic link; give the bag's folder itself"
    if not p.exists():
        return None
    own = _bag_files(p) if p.is_dir() else None
    if own is None:
        return "exists and is not a ROS 2 bag; not overwriting it"
    other = sorted(e.name for e in p.iterdir() if e.name not in own or not e.is_file())
    if other:
        shown = ", ".join(other[:4]) + (f" and {len(other) - 4} more" if len(other) > 4 else "")
        return (f"is a ROS 2 bag's folder that also holds {shown}; not replacing it (move "
                "those, or write the bag elsewhere)")
    return None


def _remove_bag(path: Path) -> None:
    """Remove the bag at ``path``: its own files, then the folder, which must then be empty."""
    for name in _bag_files(path) or ():
        (path / name).unlink(missing_ok=True)
    try:
        path.rmdir()
    except OSError:
        raise RecorderError(f"{path}: the old bag's folder holds other files now; not "
                            "replacing it") from None


class Ros2BagRecorder:
    """A trial sink that writes the stream as a ROS 2 bag (see the module docstring).

    Args:
        path: the bag directory to write.
        frame_format: ``"png"`` (lossless, a replay of the bag is exact) or ``"jpeg"``.
        jpeg_quality: 1..100, for ``"jpeg"``.
        png_level: zlib level 0..9 for ``"png"``.
        storage: ``"mcap"`` (default) or ``"sqlite3"``.
        tf_rate_hz: rate of the ``world -> V/base_link`` transforms on ``/tf`` (0, the
            default: every control tick).
        encode_thread: encode the frames on a worker thread beside the caller
            (:mod:`trials.recording.frame_queue`; the messages keep their order); False
            encodes each in :meth:`frame`.
    """

    def __init__(self, path: str | os.PathLike, *, frame_format: str = "png",
                 jpeg_quality: int = 90, png_level: int = 1, storage: str = "mcap",
                 tf_rate_hz: float = 0.0, encode_thread: bool = True) -> None:
        if frame_format not in FRAME_FORMATS:
            raise RecorderError(f"frame_format must be one of {FRAME_FORMATS}, got "
                                f"{frame_format!r}")
        if storage not in STORAGES:
            raise RecorderError(f"storage must be one of {STORAGES}, got {storage!r}")
        if not (isinstance(jpeg_quality, int) and 1 <= jpeg_quality <= 100):
            raise RecorderError(f"jpeg_quality must be an int in 1..100, got {jpeg_quality!r}")
        if not (isinstance(png_level, int) and 0 <= png_level <= 9):
            raise RecorderError(f"png_level must be an int in 0..9, got {png_level!r}")
        if not (isinstance(tf_rate_hz, int | float) and math.isfinite(tf_rate_hz)
                and tf_rate_hz >= 0):
            raise RecorderError(f"tf_rate_hz must be a number >= 0, got {tf_rate_hz!r}")
        self.path = Path(path)
        self.frame_format = frame_format
        self.jpeg_quality = jpeg_quality
        self.png_level = png_level
        self.storage = storage
        self.tf_period_s = 0.0 if tf_rate_hz == 0 else 1.0 / float(tf_rate_hz)
        self.messages_written = 0
        #: wall time spent inside the sink's methods, s (for the overhead benchmark)
        self.busy_s = 0.0
        self._partial = self.path.parent / f".{self.path.name}.partial"
        self._writer: Any = None
        self._typestore: Any = None
        self._connections: dict[str, Any] = {}
        self._cameras: dict[str, CameraInfo] = {}
        self._schedule = SampleSchedule(self.tf_period_s)
        self._frames = FrameQueue(threaded=encode_thread)
        self._closed = False

    def __enter__(self) -> Ros2BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed:
            self.close(None)

    # -- sink protocol ------------------------------------------------------------------------

    def start(self, meta: TrialMeta) -> None:
        """Open the bag under its temporary name; write the metadata and static transforms."""
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        t0 = time.perf_counter()
        if self._writer is not None:
            raise RecorderError(f"{self.path}: start() called twice")
        why = replace_problem(self.path)
        if why is not None:
            raise RecorderError(f"{self.path}: {why}")
        if self._partial.exists():  # left by a recorder that was killed
            shutil.rmtree(self._partial)
        self._partial.mkdir(parents=True)
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self._partial / self.path.name, version=BAG_VERSION,
                              storage_plugin=plugin)
        self._writer.open()
        self._writer.set_custom_data("loomlab.format_version", str(FORMAT_VERSION))
        self._cameras = {str(k): v for k, v in meta.cameras.items()}
        ns0 = time_ns(meta.t0)
        self._string("/trial/meta", ns0, {
            "format_version": FORMAT_VERSION, "world_name": str(meta.world_name),
            "world_text": str(meta.world_text), "seed": int(meta.seed),
            "perception": str(meta.perception), "physics_hz": float(meta.physics_hz),
            "control_hz": float(meta.control_hz), "vehicles": [str(v) for v in meta.vehicles],
            "cameras": {k: camera_info_dict(v) for k, v in self._cameras.items()},
            "versions": {str(k): str(v) for k, v in meta.versions.items()},
            "settings": to_jsonable(dict(meta.settings)),
            "recording": {"format": "ros2", "storage": self.storage,
                          "frame_format": self.frame_format}})
        transforms = [self._transform(ns0, f"{v}/base_link", f"{v}/camera", info.offset_m,
                                      camera_quaternion(info.yaw_deg, info.pitch_deg,
                                                        info.roll_deg))
                      for v, info in self._cameras.items()]
        if transforms:
            self._put("/tf_static", TYPES["tf"], ns0, self._types["tf2_msgs/msg/TFMessage"](
                transforms=transforms), latched=True)
        self.busy_s += time.perf_counter() - t0

    def vehicle(self, sample: VehicleSample) -> None:
        """Write the odometry, true pose, transform, command (and mode, on change) of a tick."""
        t0 = time.perf_counter()
        s = sample
        ns = time_ns(s.t)
        name = str(s.vehicle)
        tp = topics_of(name)
        T = self._types
        true_q = yaw_q(s.theta)
        self._put(*tp["odom"], ns, self._odometry(ns, name, s.odom_x, s.odom_y, s.odom_theta,
                                                  s.odom_v, s.odom_omega))
        self._put(*tp["pose"], ns, T["geometry_msgs/msg/PoseStamped"](
            header=self._header(ns, "world"), pose=self._pose(s.x, s.y, true_q)))
        if self._schedule.tf_due(name, s.t):
            self._put("/tf", TYPES["tf"], ns, T["tf2_msgs/msg/TFMessage"](transforms=[
                self._transform(ns, "world", f"{name}/base_link", (s.x, s.y, 0.0), true_q)]))
        self._put(*tp["cmd_vel"], ns, self._twist(s.cmd_v, s.cmd_v * s.cmd_u))
        self._string(tp["wheel_command"][0], ns, wheel_command_dict(s))
        if self._schedule.mode_changed(name, str(s.mode)):
            self._string(tp["mode"][0], ns, {"t": s.t, "vehicle": name, "mode": str(s.mode)})
        self.busy_s += time.perf_counter() - t0

    def odometry(self, t: float, vehicle: str, x: float, y: float, theta: float, v: float,
                 omega: float) -> None:
        """Write an odometry reading alone (real footage: no true pose, no command)."""
        ns = time_ns(t)
        self._put(*topics_of(str(vehicle))["odom"], ns, self._odometry(ns, str(vehicle), x, y,
                                                                         theta, v, omega))

    def frame(self, sample: FrameSample) -> None:
        """Write the camera image, its calibration and the percept computed from it."""
        t0 = time.perf_counter()
        self._frame(sample.t, str(sample.vehicle), sample_frame_bytes(
            self._frames, sample, self.frame_format, self.jpeg_quality, self.png_level),
            self.frame_format, sample.percept)
        self.busy_s += time.perf_counter() - t0

    def encoded_frame(self, t: float, vehicle: str, data: bytes, frame_format: str,
                      percept: Percept | None) -> None:
        """Write an already encoded (``png`` or ``jpeg``) frame, its calibration and percept
        (``loomlab export --ros2`` passes a recording's frames through unchanged)."""
        self._frame(t, vehicle, data, frame_format, percept)

    def _frame(self, t: float, vehicle: str, data: bytes | Future[bytes], frame_format: str,
               percept: Percept | None) -> None:
        ns = time_ns(t)
        tp = topics_of(vehicle)
        con = self._connection(*tp["image"])
        if isinstance(data, Future):  # written once encoded, in order
            self._frames.write(self._write_image, con, ns, vehicle, frame_format, encoded=data)
        else:  # behind any frame still being encoded
            self._frames.write(self._write_image, data, con, ns, vehicle, frame_format)
        info = self._cameras.get(vehicle)
        if info is not None:
            self._put(*tp["camera_info"], ns, self._camera_info(ns, vehicle, info))
        if percept is not None:
            self._string(tp["percept"][0], ns, {"t": t, "vehicle": vehicle,
                                                "percept": percept_to_dict(percept)})

    def _write_image(self, data: bytes, con: Any, ns: int, vehicle: str,
                     frame_format: str) -> None:
        message = self._types[TYPES["image"]](
            header=self._header(ns, f"{vehicle}/camera"),
            format=f"rgb8; {frame_format} compressed bgr8", data=np.frombuffer(data, np.uint8))
        self._write(con, ns, self._typestore.serialize_cdr(message, TYPES["image"]))

    def switch(self, event: SwitchEvent) -> None:
        """Write one change of primitive."""
        t0 = time.perf_counter()
        self._string(topics_of(str(event.vehicle))["switch"][0], time_ns(event.t), {
            "t": event.t, "vehicle": str(event.vehicle),
            "from_primitive": str(event.from_primitive), "to_primitive": str(event.to_primitive),
            "reason": str(event.reason)})
        self.busy_s += time.perf_counter() - t0

    def close(self, summary: TrialSummary | None) -> None:
        """Write the summary (when given), close the bag and move it to :attr:`path`.

        A recorder that was never started does nothing; calling it twice is harmless."""
        if self._closed or self._writer is None:
            self._closed = True
            return
        t0 = time.perf_counter()
        try:
            if summary is not None:
                self._string("/trial/summary", time_ns(summary.t), {
                    "t": float(summary.t), "outcome": str(summary.outcome),
                    "metrics": to_jsonable(dict(summary.metrics))})
            self._frames.drain()
            self._frames.shutdown()
            self._closed = True
            self._writer.close()
        except BaseException:
            self._closed = True
            self._frames.discard()
            with contextlib.suppress(Exception):  # the bag is dropped either way
                self._writer.abort()
            shutil.rmtree(self._partial, ignore_errors=True)
            raise
        if self.path.exists():
            why = replace_problem(self.path)  # checked at the start: files may have come since
            if why is not None:
                raise RecorderError(f"{self.path}: {why}; the new bag is in {self._partial}")
            _remove_bag(self.path)
        os.replace(self._partial / self.path.name, self.path)
        self._partial.rmdir()
        self.busy_s += time.perf_counter() - t0
        log.info("recorded %d messages to the ROS 2 bag %s", self.messages_written, self.path)

    def abort(self) -> None:
        """Drop the bag in progress (nothing is left at :attr:`path` or beside it)."""
        self._closed = True
        self._frames.discard()
        if self._writer is not None:
            try:
                self._writer.abort()
            finally:
                shutil.rmtree(self._partial, ignore_errors=True)

    # -- messages -----------------------------------------------------------------------------

    @property
    def _types(self) -> dict[str, Any]:
        if self._typestore is None:
            raise RecorderError(f"{self.path}: the recorder is not started")
        return self._typestore.types

    def _header(self, ns: int, frame_id: str) -> Any:
        T = self._types
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000,
                                                   nanosec=ns % 1_000_000_000),
            frame_id=frame_id)

    def _odometry(self, ns: int, vehicle: str, x: float, y: float, theta: float, v: float,
                  omega: float) -> Any:
        T = self._types
        return T["nav_msgs/msg/Odometry"](
            header=self._header(ns, f"{vehicle}/odom"), child_frame_id=f"{vehicle}/base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._pose(x, y, yaw_q(theta)), covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=self._twist(v, omega), covariance=np.zeros(36)))

    def _pose(self, x: float, y: float, q: tuple[float, float, float, float]) -> Any:
        T = self._types
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def _twist(self, v: float, w: float) -> Any:
        T = self._types
        vec = T["geometry_msgs/msg/Vector3"]
        return T["geometry_msgs/msg/Twist"](linear=vec(x=float(v), y=0.0, z=0.0),
                                            angular=vec(x=0.0, y=0.0, z=float(w)))

    def _transform(self, ns: int, parent: str, child: str, xyz: Any, q: Any) -> Any:
        T = self._types
        if isinstance(q, dict):
            q = (q["x"], q["y"], q["z"], q["w"])
        x, y, z = (float(c) for c in xyz)
        return T["geometry_msgs/msg/TransformStamped"](
            header=self._header(ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]),
                                                           z=float(q[2]), w=float(q[3]))))

    def _camera_info(self, ns: int, vehicle: str, info: CameraInfo) -> Any:
        T = self._types
        return T["sensor_msgs/msg/CameraInfo"](
            header=self._header(ns, f"{vehicle}/camera"), height=int(info.height),
            width=int(info.width), distortion_model="plumb_bob", d=np.zeros(5),
            k=np.array([info.fx, 0.0, info.cx, 0.0, info.fy, info.cy, 0.0, 0.0, 1.0]),
            r=np.eye(3).ravel(),
            p=np.array([info.fx, 0.0, info.cx, 0.0, 0.0, info.fy, info.cy, 0.0,
                        0.0, 0.0, 1.0, 0.0]),
            binning_x=0, binning_y=0,
            roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0,
                                                      width=0, do_rectify=False))

    def _string(self, topic: str, ns: int, message: dict[str, Any]) -> None:
        try:
            text = json.dumps(to_jsonable(message), separators=(",", ":"), allow_nan=False)
        except ValueError as exc:
            raise RecorderError(f"{self.path}: message on {topic} at t={ns / 1e9:.6f} s is not "
                                f"finite JSON ({exc})") from None
        self._put(topic, STRING, ns, self._types[STRING](data=text))

    def _connection(self, topic: str, msgtype: str, latched: bool = False) -> Any:
        """The bag's connection of ``topic``, added on its first message (so the topics are
        in the order of the calls that brought them)."""
        if self._writer is None or self._closed:
            raise RecorderError(f"{self.path}: the recorder is not started or already closed")
        con = self._connections.get(topic)
        if con is None:
            con = self._writer.add_connection(topic, msgtype, typestore=self._typestore,
                                              offered_qos_profiles=[qos(latched)])
            self._connections[topic] = con
        return con

    def _put(self, topic: str, msgtype: str, ns: int, message: Any,
             latched: bool = False) -> None:
        """Serialize ``message`` now; write it after any frame still being encoded."""
        con = self._connection(topic, msgtype, latched)
        self._frames.write(self._write, con, ns, self._typestore.serialize_cdr(message, msgtype))

    def _write(self, con: Any, ns: int, data: bytes) -> None:
        self._writer.write(con, ns, data)
        self.messages_written += 1
