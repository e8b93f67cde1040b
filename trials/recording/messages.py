"""Encoding the trial stream as MCAP messages: JSON schemas, times, poses, camera calibrations
and frames.

The channels and their schemas are listed in :mod:`trials.recording.recorder`; the recorder
writes, and :mod:`trials.recording.reader` reads, what these functions encode.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import os
from collections.abc import Mapping
from concurrent.futures import Future
from importlib import resources
from typing import Any

import cv2
import numpy as np

from trials.recording.frame_queue import FrameQueue
from trials.sim.stream import CameraInfo, FrameSample, VehicleSample

log = logging.getLogger(__name__)

SCHEMA_NAMES = (
    "foxglove.CompressedImage", "foxglove.CameraCalibration", "foxglove.FrameTransform",
    "foxglove.PoseInFrame", "loomlab.Odometry", "loomlab.Percept", "loomlab.Mode",
    "loomlab.Switch", "loomlab.WheelCommand", "loomlab.TrialMeta", "loomlab.Summary",
)


class RecorderError(ValueError):
    """A bad recorder option or a stream the recorder cannot write."""


def schema_text(name: str) -> bytes:
    """The JSON schema of ``name`` (e.g. ``"loomlab.Percept"``) as shipped in
    trials/recording/schemas."""
    if name not in SCHEMA_NAMES:
        raise RecorderError(f"unknown schema {name!r}; known: {', '.join(SCHEMA_NAMES)}")
    return resources.files("trials.recording").joinpath("schemas", f"{name}.json").read_bytes()


def to_jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: dataclasses, mappings, sequences, numpy values, paths and
    enums are converted; non-finite floats become ``None``; anything else becomes ``str``."""
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [to_jsonable(v) for v in value]
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return str(value)


def time_ns(t: float) -> int:
    """Trial time ``t`` (s, >= 0) as MCAP log time in ns."""
    if not math.isfinite(t) or t < 0.0:
        raise RecorderError(f"message time must be a finite number >= 0 s, got {t!r}")
    ns = int(round(t * 1e9))
    if ns >= 2**64:  # an MCAP log time is an unsigned 64-bit integer
        raise RecorderError(f"message time {t:g} s is beyond an MCAP log time (about "
                            f"{2**64 / 1e9:.3g} s)")
    return ns


def foxglove_time(ns: int) -> dict[str, int]:
    """A Foxglove ``time`` object from nanoseconds."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def yaw_quaternion(theta: float) -> dict[str, float]:
    """The quaternion of a rotation by ``theta`` about world ``z``."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * theta), "w": math.cos(0.5 * theta)}


def camera_quaternion(yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0
                      ) -> dict[str, float]:
    """Rotation body -> optical camera frame (x right, y down, z forward) of a camera yawed by
    ``yaw_deg`` (left positive), pitched down by ``pitch_deg`` and rolled by ``roll_deg``
    (:func:`robots.camera_model.body_from_camera`)."""
    from robots.camera_model import body_from_camera

    r = body_from_camera(yaw_deg, pitch_deg, roll_deg)
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-6:
        x = (r[2, 1] - r[1, 2]) / (4 * w)
        y = (r[0, 2] - r[2, 0]) / (4 * w)
        z = (r[1, 0] - r[0, 1]) / (4 * w)
    else:  # 180 degree rotation: pick the largest diagonal
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(0.0, 1.0 + r[i, i] - r[j, j] - r[k, k])) * 2.0
        q = [0.0, 0.0, 0.0]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        w = (r[k, j] - r[j, k]) / s
        x, y, z = q
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def camera_info_dict(info: CameraInfo) -> dict[str, Any]:
    """A :class:`CameraInfo` as the ``camera`` object of ``loomlab.TrialMeta``."""
    return {"width": int(info.width), "height": int(info.height), "fx": float(info.fx),
            "fy": float(info.fy), "cx": float(info.cx), "cy": float(info.cy),
            "mount": str(info.mount), "rate_hz": float(info.rate_hz),
            "offset_m": [float(v) for v in info.offset_m], "yaw_deg": float(info.yaw_deg),
            "pitch_deg": float(info.pitch_deg),
            # only when rolled: recordings of square cameras stay what earlier versions read
            **({"roll_deg": float(info.roll_deg)} if info.roll_deg else {})}


def camera_info_from_dict(data: Mapping[str, Any]) -> CameraInfo:
    """Inverse of :func:`camera_info_dict`."""
    return CameraInfo(width=int(data["width"]), height=int(data["height"]),
                      fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]),
                      cy=float(data["cy"]), mount=str(data.get("mount", "forward")),
                      rate_hz=float(data.get("rate_hz", 30.0)),
                      offset_m=tuple(float(v) for v in data.get("offset_m", (0, 0, 0))),
                      yaw_deg=float(data.get("yaw_deg", 0.0)),
                      pitch_deg=float(data.get("pitch_deg", 0.0)),
                      roll_deg=float(data.get("roll_deg", 0.0)))


def calibration_message(ns: int, frame_id: str, info: CameraInfo,
                        distortion: tuple[str, list[float]] = ("", [])) -> dict[str, Any]:
    """The ``foxglove.CameraCalibration`` message of a pinhole camera."""
    k = [info.fx, 0.0, info.cx, 0.0, info.fy, info.cy, 0.0, 0.0, 1.0]
    p = [info.fx, 0.0, info.cx, 0.0, 0.0, info.fy, info.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return {"timestamp": foxglove_time(ns), "frame_id": frame_id, "width": int(info.width),
            "height": int(info.height), "distortion_model": distortion[0],
            "D": [float(v) for v in distortion[1]], "K": [float(v) for v in k],
            "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "P": [float(v) for v in p]}


#: the PNG row filter option, where this OpenCV has it (4.10 and later)
_PNG_FILTER = ([cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]
               if hasattr(cv2, "IMWRITE_PNG_FILTER") else [])


def check_frame(rgb: np.ndarray) -> np.ndarray:
    """``rgb`` as an array :func:`encode_checked_frame` takes; a
    :class:`RecorderError` unless it is an ``(H, W, 3)`` uint8 RGB or ``(H, W)`` grey image."""
    image = np.asarray(rgb)
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or (
            image.ndim == 3 and image.shape[2] != 3):
        raise RecorderError(f"frame must be an (H, W, 3) uint8 RGB image, got dtype "
                            f"{image.dtype} shape {image.shape}")
    return image


def encode_checked_frame(image: np.ndarray, frame_format: str, jpeg_quality: int = 90,
                         png_level: int = 1) -> bytes:
    """Encode an image :func:`check_frame` passed as PNG or JPEG bytes: OpenCV calls alone,
    which release the GIL, so a worker thread can run it beside the loop
    (:mod:`trials.recording.frame_queue`).

    PNG rows are filtered with the ``Sub`` filter alone and deflated with Huffman coding only:
    on the camera's noisy frames string matching finds little, and trying every filter on every
    row (libpng's default) costs more than it saves. On a 3 s trial's frames (320x240): 1.87 ms
    and 134 KB per frame, against 3.4-3.9 ms and 131 KB with every filter tried, 2.2-2.3 ms
    and 135 KB with OpenCV's defaults; still lossless. (OpenCV before 4.10 has no filter
    option and tries every filter.)"""
    bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if frame_format == "png":
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, int(png_level),
                                             cv2.IMWRITE_PNG_STRATEGY,
                                             cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
                                             *_PNG_FILTER])
    else:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise RecorderError(f"OpenCV could not encode a {image.shape} frame as {frame_format}")
    return buf.tobytes()


def sample_frame_bytes(frames: FrameQueue, sample: FrameSample, frame_format: str,
                       jpeg_quality: int, png_level: int) -> Future[bytes]:
    """The bytes a recorder writes for a frame sample, as a future of ``frames``: the
    camera's own JPEG bytes (``sample.jpeg``) unchanged when it streams JPEG and the recorder
    writes JPEG frames (a replay then decodes the very pixels the trial's perception saw),
    else ``sample.rgb`` encoded beside the caller (:func:`encode_checked_frame`). A
    :class:`RecorderError` for a frame :func:`check_frame` refuses."""
    image = check_frame(sample.rgb)
    if frame_format == "jpeg" and sample.jpeg is not None:
        return frames.ready(sample.jpeg)
    return frames.encode(encode_checked_frame, image.copy(), frame_format, jpeg_quality,
                         png_level)


class SampleSchedule:
    """Which per-tick messages a recorder writes for each vehicle: the ``/tf`` transform at
    most every ``tf_period_s`` seconds of trial time (0: every tick), the mode on the first
    tick and at every change. Shared by the MCAP and the ROS 2 recorders."""

    def __init__(self, tf_period_s: float) -> None:
        self.tf_period_s = tf_period_s
        self._last_tf: dict[str, float] = {}
        self._last_mode: dict[str, str] = {}

    def tf_due(self, vehicle: str, t: float) -> bool:
        """Whether ``vehicle``'s transform is due at ``t`` (and, if so, note it written)."""
        last = self._last_tf.get(vehicle)
        if last is not None and t - last < self.tf_period_s - 1e-9:
            return False
        self._last_tf[vehicle] = t
        return True

    def mode_changed(self, vehicle: str, mode: str) -> bool:
        """Whether ``mode`` is new for ``vehicle`` (and, if so, note it written)."""
        if self._last_mode.get(vehicle) == mode:
            return False
        self._last_mode[vehicle] = mode
        return True


def wheel_command_dict(s: VehicleSample) -> dict[str, Any]:
    """The ``loomlab.WheelCommand`` content of a vehicle sample (without its timestamp)."""
    return {"t": s.t, "vehicle": str(s.vehicle), "cmd_v": s.cmd_v, "cmd_u": s.cmd_u,
            "wheel_left": s.wheel_left, "wheel_right": s.wheel_right,
            "saturated": bool(s.saturated)}
