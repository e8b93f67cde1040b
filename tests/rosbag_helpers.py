"""Bags for the ROS interop tests, written with ``rosbags`` itself (not with loomlab's writer):
a ROS 1 ``.bag`` or a ROS 2 bag (sqlite3 or mcap storage) holding a simulated run's frames
(raw ``rgb8``/``bgr8``/``mono8`` or JPEG/PNG ``CompressedImage``), its ``CameraInfo`` and its
``nav_msgs/Odometry``, all stamped with the simulation time."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from contract.percept import Percept
from trials.recording.diff import TOLERANCE
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.sim.stream import CameraInfo, FrameSample, TrialMeta, VehicleSample
from trials.sim.task import TAU_WINDOW_S
from trials.sim.trial import Trial, TrialConfig

TS1 = get_typestore(Stores.ROS1_NOETIC)
# rosbags' Noetic store has no tf2_msgs; a ROS 1 bag carries the definition it is written with
TS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                "tf2_msgs/msg/TFMessage"))
TS2 = get_typestore(Stores.ROS2_JAZZY)
KINDS = ("ros1", "sqlite3", "mcap")

CAMERA_HZ = 40.0
#: JPEG (quality 90) frames replay with a median relative tau difference of 0.047 over these
#: 2 s at 40 Hz (0.037 at 30 Hz, 0.063 over 6 s; bench/rosbag_replay.py, 2026-12-25): the
#: estimator's tracks react to a grey level of change (raw frames with +-1 grey level of seeded
#: noise: 0.028), and most of the pairs compared are landmarks beyond 5 s, whose loom (below
#: 0.2 1/s) is a few hundredths of 1/s. The figure has moved with the camera noise's
#: realisation and the estimator (0.048 to 0.090 in earlier versions; docs/recording.md). The
#: issue's target, 1 %, holds for PNG CompressedImage frames and for the bytes of a camera that
#: streams JPEG (both exact), not for frames JPEG-compressed after the trial; this bound keeps
#: that figure from growing past the 6 s run's.
JPEG_MEDIAN_TAU = 0.07
#: Where the controller acts (exact tau in trials.sim.task.TAU_WINDOW_S) the JPEG replay is as
#: accurate as the trial itself: median relative error against the exact tau 0.058 for the
#: replay, 0.064 for the trial's own percepts (JPEG takes out part of the pixel noise); the
#: replay may be worse than the trial by at most this much.
JPEG_ERROR_MARGIN = 0.01
SECONDS = 2.0
WORLD = "bamberger-corridor"


@dataclass
class Run:
    """What a trial streamed: metadata, vehicle samples and frames (of the follower)."""

    meta: TrialMeta | None = None
    samples: list[VehicleSample] = field(default_factory=list)
    frames: list[FrameSample] = field(default_factory=list)
    switches: list[Any] = field(default_factory=list)
    summary: Any = None
    truth: list[Any] = field(default_factory=list)  # the exact percepts, one per frame


class Collector:
    """A trial sink that keeps the stream (:class:`Run`)."""

    def __init__(self) -> None:
        self.run = Run()

    def start(self, meta: TrialMeta) -> None:
        self.run.meta = meta

    def vehicle(self, sample: VehicleSample) -> None:
        self.run.samples.append(sample)

    def frame(self, sample: FrameSample) -> None:
        self.run.frames.append(sample)

    def switch(self, event: Any) -> None:
        self.run.switches.append(event)

    def close(self, summary: Any) -> None:
        self.run.summary = summary


def ns_of(t: float) -> int:
    return int(round(t * 1e9))


def simulate(bag: Path, camera_mount: Any = None, jpeg_quality: int = 0) -> tuple[Run, Path]:
    """A short vision trial (SECONDS at CAMERA_HZ; the camera at ``camera_mount``, a
    ``robots.camera.CameraMount``, default the trial's; a camera streaming JPEG at
    ``jpeg_quality``, 0: raw pixels), its stream, and the ROS 2 bag loomlab's recorder wrote of
    it at ``bag`` (the ``sim`` fixture of tests/conftest.py; JPEG frames for a JPEG camera)."""
    collector = Collector()
    recorder = Ros2BagRecorder(bag, frame_format="jpeg") if jpeg_quality else Ros2BagRecorder(bag)
    result = Trial(TrialConfig(timeout_s=SECONDS, render_frames=True, camera_hz=CAMERA_HZ,
                               camera_mount=camera_mount, jpeg_quality=jpeg_quality),
                   sinks=[collector, recorder]).run()
    run = collector.run
    assert len(run.frames) == len(run.samples) == int(SECONDS * CAMERA_HZ) + 1
    run.truth = list(result.truth_percepts)
    assert [ns_of(q.t) for q in run.truth] == [ns_of(f.t) for f in run.frames]
    return run, bag


# -- replayed percepts against the trial's ----------------------------------------------------

def measured(p: Percept) -> dict[str, tuple[float, int]]:
    """Landmarks the images measured: id -> (time-to-transit, support)."""
    return {k: (lm.time_to_transit, lm.support) for k, lm in p.landmarks.items()
            if lm.valid and lm.support > 0}


def tau_differences(run: Run, percepts: list[Percept]) -> tuple[list[float], int, int]:
    """Relative tau differences over landmarks measured in both, and the number measured by
    the trial and by the replay."""
    assert [ns_of(p.t) for p in percepts] == [ns_of(f.t) for f in run.frames]
    rel, n_trial, n_replay = [], 0, 0
    for f, p in zip(run.frames, percepts, strict=True):
        a, b = measured(f.percept), measured(p)
        n_trial += len(a)
        n_replay += len(b)
        rel += [abs(b[k][0] - a[k][0]) / abs(a[k][0]) for k in a.keys() & b.keys()]
    return rel, n_trial, n_replay


def errors_in_window(run: Run, percepts: list[Percept]) -> tuple[list[float], list[float]]:
    """Relative errors against the exact tau, of the trial's percepts and of ``percepts``,
    over the landmarks both measured whose exact tau lies in TAU_WINDOW_S."""
    lo, hi = TAU_WINDOW_S
    trial, replay = [], []
    for f, p, q in zip(run.frames, percepts, run.truth, strict=True):
        a, b = measured(f.percept), measured(p)
        for k in a.keys() & b.keys():
            tau = q.landmarks[k].time_to_transit
            if lo < tau < hi:
                trial.append(abs(a[k][0] - tau) / tau)
                replay.append(abs(b[k][0] - tau) / tau)
    return trial, replay


def assert_exact(run: Run, percepts: list[Percept]) -> None:
    n = 0
    for f, p in zip(run.frames, percepts, strict=True):
        a, b = measured(f.percept), measured(p)
        assert a.keys() == b.keys(), f.t
        for k in a:
            assert a[k][1] == b[k][1]
            assert abs(a[k][0] - b[k][0]) <= TOLERANCE, (f.t, k, a[k], b[k])
            n += 1
    assert n > 100  # the comparison covers many image measurements


def assert_jpeg_close(run: Run, percepts: list[Percept]) -> None:
    """The JPEG replay's bounds: most landmarks measured by both, a median relative tau
    difference of at most JPEG_MEDIAN_TAU, and where the controller acts an error against the
    exact tau at most JPEG_ERROR_MARGIN above the trial's own."""
    rel, n_trial, n_replay = tau_differences(run, percepts)
    assert len(rel) >= 0.8 * n_trial and n_replay >= 0.8 * n_trial
    assert float(np.median(rel)) <= JPEG_MEDIAN_TAU
    err_trial, err_replay = errors_in_window(run, percepts)
    assert len(err_trial) > 40
    assert float(np.median(err_replay)) <= float(np.median(err_trial)) + JPEG_ERROR_MARGIN


def assert_replayed(run: Run, res: Any, images: str) -> None:
    """A replay (:class:`~trials.recording.rosbag_replay.BagReplayResult`) of a bag of ``run``
    with ``/odom`` and ``/camera/camera_info``: every frame at the trial's rate, raw and PNG
    frames (``images``) and a JPEG camera's own bytes (``camera_jpeg``) to the trial's
    percepts (:func:`assert_exact`), JPEG within :func:`assert_jpeg_close`'s bounds."""
    assert res.frames == len(run.frames) and res.skipped == 0
    assert res.odometry_topic == "/odom" and res.camera_source == "/camera/camera_info"
    assert abs(res.fps - CAMERA_HZ) < 1e-6
    if images == "jpeg":
        assert_jpeg_close(run, res.percepts)
    else:
        assert_exact(run, res.percepts)


def mosaic(rgb: np.ndarray, pattern: str) -> np.ndarray:
    """The Bayer mosaic a colour sensor of ``pattern`` (``rggb``, ``bggr``, ``gbrg``, ``grbg``:
    the colours of the 2x2 cell, row by row) records of ``rgb``."""
    out = np.empty(rgb.shape[:2], np.uint8)
    for k, colour in enumerate(pattern):
        r, c = divmod(k, 2)
        out[r::2, c::2] = rgb[r::2, c::2, "rgb".index(colour)]
    return out


def yuv422(rgb: np.ndarray, yuyv: bool = False) -> np.ndarray:
    """``rgb`` as packed YUV 4:2:2 (ITU-R BT.601, video range; U and V averaged over pixel
    pairs): UYVY (ROS ``yuv422``), or YUYV (``yuv422_yuy2``), two bytes per pixel."""
    r, g, b = (rgb[:, :, i].astype(float) for i in range(3))
    y = 16 + 0.257 * r + 0.504 * g + 0.098 * b
    u = 128 - 0.148 * r - 0.291 * g + 0.439 * b
    v = 128 + 0.439 * r - 0.368 * g - 0.071 * b
    out = np.empty(rgb.shape[:2] + (2,))
    luma, chroma = (0, 1) if yuyv else (1, 0)
    out[:, :, luma] = y
    out[:, 0::2, chroma] = (u[:, 0::2] + u[:, 1::2]) / 2
    out[:, 1::2, chroma] = (v[:, 0::2] + v[:, 1::2]) / 2
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def distorted_point(x: np.ndarray, y: np.ndarray, model: str, d: Sequence[float]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Where a lens of ``model`` (``plumb_bob``: k1, k2, p1, p2, k3; ``equidistant``: k1..k4)
    images the normalised pinhole point ``(x, y)``: the textbook forward models, written out
    here so that OpenCV's inverse is checked against them."""
    r2 = x * x + y * y
    if model == "equidistant":
        r = np.sqrt(r2)
        th = np.arctan(r)
        th_d = th * (1 + d[0] * th**2 + d[1] * th**4 + d[2] * th**6 + d[3] * th**8)
        scale = np.where(r > 1e-12, th_d / np.maximum(r, 1e-12), 1.0)
        return x * scale, y * scale
    k1, k2, p1, p2, k3 = d
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def distort(rgb: np.ndarray, cam: CameraInfo, model: str, d: Sequence[float]) -> np.ndarray:
    """The frame a camera with ``cam``'s matrix and this lens records of the pinhole frame
    ``rgb``: each recorded pixel's pinhole point found by inverting :func:`distorted_point`
    (Gauss-Newton with a numerical Jacobian), the pinhole frame sampled there bilinearly
    (``scipy.ndimage.map_coordinates``), black where it sees outside the pinhole frame."""
    from scipy.ndimage import map_coordinates

    rows, cols, inside = _lens_map(cam, model, tuple(d))
    out = np.stack([map_coordinates(rgb[:, :, c].astype(float), [rows, cols], order=1,
                                    mode="constant", cval=0.0) for c in range(rgb.shape[2])], 2)
    return np.where(inside[:, :, None], np.clip(np.round(out), 0, 255), 0).astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _lens_map(cam: CameraInfo, model: str, d: tuple[float, ...]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each pixel a lens records, the pinhole pixel (row, column) it sees, and whether that
    lies inside the pinhole frame (see :func:`distort`)."""
    h, w = cam.height, cam.width
    v, u = np.mgrid[0:h, 0:w].astype(float)
    xd, yd = (u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy
    x, y = xd.copy(), yd.copy()
    eps = 1e-7
    for _ in range(30):
        fx_, fy_ = distorted_point(x, y, model, d)
        ex, ey = fx_ - xd, fy_ - yd
        ax, ay = distorted_point(x + eps, y, model, d)
        bx, by = distorted_point(x, y + eps, model, d)
        j11, j21, j12, j22 = (ax - fx_) / eps, (ay - fy_) / eps, (bx - fx_) / eps, (by - fy_) / eps
        det = j11 * j22 - j12 * j21
        x -= (j22 * ex - j12 * ey) / det
        y -= (-j21 * ex + j11 * ey) / det
    rows, cols = y * cam.fy + cam.cy, x * cam.fx + cam.cx
    return rows, cols, (rows >= 0) & (rows <= h - 1) & (cols >= 0) & (cols <= w - 1)


def encode(rgb: np.ndarray, fmt: str = "jpeg", quality: int = 90) -> np.ndarray:
    """The bytes of ``rgb`` as a JPEG at ``quality`` or as a PNG (``fmt``: ``jpeg``, ``png``),
    encoded with OpenCV."""
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    ext, params = ((".jpg", [cv2.IMWRITE_JPEG_QUALITY, quality]) if fmt == "jpeg"
                   else (".png", [cv2.IMWRITE_PNG_COMPRESSION, 1]))
    ok, enc = cv2.imencode(ext, bgr, params)
    assert ok
    return enc.ravel()


class BagOut:
    """A bag being written with rosbags: ``kind`` is ``ros1``, ``sqlite3`` or ``mcap``."""

    def __init__(self, kind: str, path: Path) -> None:
        self.kind = kind
        self.ts = TS1 if kind == "ros1" else TS2
        if kind == "ros1":
            self.w: Any = Writer1(path)
        else:
            plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
            self.w = Writer2(path, version=8, storage_plugin=plugin)
        self.w.open()
        self.cons: dict[str, Any] = {}
        self.path = path

    @property
    def T(self) -> Any:
        return self.ts.types

    def header(self, ns: int, frame_id: str) -> Any:
        stamp = self.T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if self.kind == "ros1":
            return self.T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def put(self, topic: str, msgtype: str, ns: int, msg: Any) -> None:
        con = self.cons.get(topic)
        if con is None:
            con = self.cons[topic] = self.w.add_connection(topic, msgtype, typestore=self.ts)
        data = (self.ts.serialize_ros1(msg, msgtype) if self.kind == "ros1"
                else self.ts.serialize_cdr(msg, msgtype))
        self.w.write(con, ns, data)

    def close(self) -> None:
        self.w.close()

    # -- messages -------------------------------------------------------------------------------

    def static(self, transforms: Sequence[tuple[str, str, Sequence[float], Sequence[float]]]
               ) -> None:
        """One ``/tf_static`` message at time 0: (parent, child, xyz, quaternion xyzw) each."""
        T = self.T
        self.put("/tf_static", "tf2_msgs/msg/TFMessage", 1, T["tf2_msgs/msg/TFMessage"](
            transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=self.header(1, parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2],
                                                               w=q[3])))
                for parent, child, xyz, q in transforms]))

    def image(self, topic: str, ns: int, rgb: np.ndarray, encoding: str = "rgb8",
              pad: int = 0, frame_id: str = "camera") -> None:
        """A raw ``sensor_msgs/Image`` of ``rgb`` in ``encoding`` (rows padded by ``pad``):
        the Bayer mosaics and YUV 4:2:2 made here (:func:`mosaic`, :func:`yuv422`)."""
        if encoding in ("bgr8", "8UC3"):
            data = rgb[:, :, ::-1]
        elif encoding == "mono8":
            data = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        elif encoding.startswith("bayer_"):
            data = mosaic(rgb, encoding[6:10])
        elif encoding.startswith("yuv422"):
            data = yuv422(rgb, yuyv=encoding == "yuv422_yuy2")
        else:
            data = rgb
        h, w = rgb.shape[:2]
        rows = np.ascontiguousarray(data).reshape(h, -1)
        step = rows.shape[1] + pad
        buf = np.zeros((h, step), np.uint8)
        buf[:, :rows.shape[1]] = rows
        self.put(topic, "sensor_msgs/msg/Image", ns, self.T["sensor_msgs/msg/Image"](
            header=self.header(ns, frame_id), height=h, width=w, encoding=encoding,
            is_bigendian=0, step=step, data=buf.ravel()))

    def compressed(self, topic: str, ns: int, rgb: np.ndarray | bytes, fmt: str = "jpeg",
                   quality: int = 90, format_field: str | None = None,
                   frame_id: str = "camera") -> None:
        """A ``sensor_msgs/CompressedImage`` (``jpeg`` at ``quality``, or ``png``); ``rgb``
        may instead be the bytes to write as they are (a JPEG camera's own)."""
        enc = (np.frombuffer(rgb, np.uint8) if isinstance(rgb, bytes)
               else encode(rgb, fmt, quality))
        self.put(topic, "sensor_msgs/msg/CompressedImage", ns,
                 self.T["sensor_msgs/msg/CompressedImage"](
                     header=self.header(ns, frame_id),
                     format=format_field if format_field is not None else fmt,
                     data=enc.ravel()))

    def camera_info(self, topic: str, ns: int, cam: CameraInfo, frame_id: str = "camera",
                    distortion: tuple[str, Sequence[float]] = ("plumb_bob", (0.0,) * 5),
                    raw: CameraInfo | None = None, binning: tuple[int, int] = (0, 0),
                    roi: tuple[int, int, int, int] = (0, 0, 0, 0)) -> None:
        """A ``CameraInfo``: ``P`` from ``cam``, ``K`` and the image size from ``raw`` (default
        ``cam``), the ``distortion`` (model, coefficients), ``binning`` (x, y) and ``roi``
        (x_offset, y_offset, width, height)."""
        kc = raw or cam
        k = np.array([kc.fx, 0.0, kc.cx, 0.0, kc.fy, kc.cy, 0.0, 0.0, 1.0])
        p = np.array([cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
        names = ("D", "K", "R", "P") if self.kind == "ros1" else ("d", "k", "r", "p")
        arrays = dict(zip(names, (np.array(distortion[1], float), k, np.eye(3).ravel(), p),
                          strict=True))
        region = self.T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=roi[0], y_offset=roi[1], width=roi[2], height=roi[3], do_rectify=False)
        self.put(topic, "sensor_msgs/msg/CameraInfo", ns, self.T["sensor_msgs/msg/CameraInfo"](
            header=self.header(ns, frame_id), height=kc.height, width=kc.width,
            distortion_model=distortion[0], binning_x=binning[0], binning_y=binning[1],
            roi=region, **arrays))

    def odometry(self, topic: str, ns: int, x: float, y: float, theta: float, v: float,
                 omega: float, stamp_ns: int | None = None) -> None:
        """A ``nav_msgs/Odometry`` received at ``ns`` and stamped ``stamp_ns`` (default
        ``ns``)."""
        T = self.T
        vec = T["geometry_msgs/msg/Vector3"]
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(theta / 2),
                                                          w=np.cos(theta / 2)))
        twist = T["geometry_msgs/msg/Twist"](linear=vec(x=v, y=0.0, z=0.0),
                                             angular=vec(x=0.0, y=0.0, z=omega))
        self.put(topic, "nav_msgs/msg/Odometry", ns, T["nav_msgs/msg/Odometry"](
            header=self.header(ns if stamp_ns is None else stamp_ns, "odom"),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                            covariance=np.zeros(36))))

    def transform(self, topic: str, ns: int, parent: str, child: str, x: float, y: float,
                  theta: float) -> None:
        T = self.T
        tf = T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(theta / 2),
                                                           w=np.cos(theta / 2))))
        self.put(topic, "tf2_msgs/msg/TFMessage", ns, T["tf2_msgs/msg/TFMessage"](transforms=[tf]))


def bag_path(kind: str, directory: Path, name: str) -> Path:
    return directory / (f"{name}.bag" if kind == "ros1" else name)


def write_run(kind: str, path: Path, run: Run, images: str = "rgb8", *,
              image_topics: Sequence[str] = ("/camera/image_raw",), odometry: bool = True,
              camera_info: bool = True, quality: int = 90, frame_id: str = "camera",
              static: Sequence[tuple[str, str, Sequence[float], Sequence[float]]] = (),
              distortion: tuple[str, Sequence[float]] | None = None,
              frames_through: Any = None, raw_camera: CameraInfo | None = None,
              image_delay_ns: int = 0, epoch_ns: int = 0) -> Path:
    """The run as a bag: frames on ``image_topics`` (``images``: a raw encoding, ``jpeg`` or
    ``png``, or ``camera_jpeg``, the JPEG bytes of a camera that streams JPEG, unchanged) and
    ``/camera/camera_info`` with each frame, both in ``frame_id``, ``/odom`` every tick, and
    the ``static`` transforms (:meth:`BagOut.static`) on ``/tf_static``.
    ``frames_through`` (a function of the RGB frame) changes each frame before it is written,
    e.g. :func:`distort`; ``distortion`` (model, coefficients) goes into the CameraInfo, and
    ``raw_camera`` into its ``K`` (``P`` is the trial's camera). Frames and calibration are
    stamped and received ``image_delay_ns`` after their time (a camera's latency). Every stamp
    is ``epoch_ns`` after the trial's time (a real bag's clock: Unix time)."""
    out = BagOut(kind, path)
    if static:
        out.static(static)
    cam = next(iter(run.meta.cameras.values()))
    frames = {ns_of(f.t): f for f in run.frames if f.vehicle == "follower"}
    for s in run.samples:
        if s.vehicle != "follower":
            continue
        ns = ns_of(s.t) + epoch_ns
        if odometry:
            out.odometry("/odom", ns, s.odom_x, s.odom_y, s.odom_theta, s.odom_v, s.odom_omega)
        f = frames.get(ns - epoch_ns)
        if f is None:
            continue
        rgb = f.rgb if frames_through is None else frames_through(f.rgb)
        ns += image_delay_ns
        for topic in image_topics:
            if images == "camera_jpeg":
                assert f.jpeg is not None, "the run's camera does not stream JPEG"
                out.compressed(topic + "/compressed", ns, f.jpeg, "jpeg", frame_id=frame_id)
            elif images in ("jpeg", "png"):
                out.compressed(topic + "/compressed", ns, rgb, images, quality,
                               frame_id=frame_id)
            else:
                out.image(topic, ns, rgb, images, frame_id=frame_id)
        if camera_info:
            out.camera_info("/camera/camera_info", ns, cam, frame_id,
                            *(() if distortion is None else (distortion,)), raw=raw_camera)
    out.close()
    return path
