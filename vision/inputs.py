"""The estimator's input boundary: a camera frame and an odometry reading, validated and read
into the forms :class:`vision.estimator.LoomEstimator` works with (its docstring lists what is
accepted). A bad input raises :class:`~vision.errors.VisionInputError` naming the field."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.angles import wrap_angle
from vision.errors import VisionInputError


class OdometrySample(NamedTuple):
    """The odometry fields the estimator uses (parsed from a duck-typed reading)."""

    t: float
    v: float
    omega: float
    x: float
    y: float
    theta: float


def read_field(obj: Any, names: tuple[str, ...], what: str, required: bool = True
               ) -> float | None:
    """The first of ``names`` that ``obj`` has (an attribute, or a key of a mapping), as a
    finite float (``None`` when it has none and the field is not ``required``)."""
    mapping = isinstance(obj, Mapping)
    for n in names:
        if (n in obj) if mapping else hasattr(obj, n):
            value = obj[n] if mapping else getattr(obj, n)
            try:
                out = float(value)
            except (TypeError, ValueError) as exc:
                raise VisionInputError(f"odometry {n} must be a number, got {value!r}") from exc
            if not math.isfinite(out):
                raise VisionInputError(f"odometry {n} must be finite, got {value!r}")
            return out
    if required:
        raise VisionInputError(f"odometry has no {what} (looked for {', '.join(names)})")
    return None


def read_image(frame: Any, width: int, height: int
               ) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    """``(gray, rgb)`` of a frame of ``width`` x ``height`` pixels: an RGB(A) or gray array, or
    an object with an ``rgb`` attribute; float images in [0, 1] or [0, 255] are converted.
    ``rgb`` is ``None`` for a gray frame."""
    img = getattr(frame, "rgb", frame)
    if not isinstance(img, np.ndarray):
        raise VisionInputError(f"frame must be a numpy image, got {type(img).__name__}")
    if img.shape[:2] != (height, width):
        raise VisionInputError(
            f"frame is {img.shape[1] if img.ndim > 1 else '?'}x{img.shape[0]} px, the "
            f"intrinsics say {width}x{height}")
    if img.dtype != np.uint8:
        if np.issubdtype(img.dtype, np.floating):
            if not np.all(np.isfinite(img)):
                raise VisionInputError("frame contains NaN or infinite pixel values")
            scale = 255.0 if float(img.max(initial=0.0)) <= 1.0 else 1.0
            img = np.clip(img * scale, 0, 255).astype(np.uint8)
        else:
            raise VisionInputError(f"frame dtype must be uint8 or float, got {img.dtype}")
    if img.ndim == 2:
        return np.ascontiguousarray(img), None
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise VisionInputError(f"frame must be HxW, HxWx3 or HxWx4, got shape {img.shape}")
    import cv2  # imported here so that `import vision` does no OpenCV work

    rgb = np.ascontiguousarray(img[:, :, :3])
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), rgb


def read_odometry(odometry: Any, last_pose: tuple[float, float, float] | None,
                  t_last: float | None) -> OdometrySample:
    """The reading's time, rates and pose, given the previous frame's pose and time (``None``
    before the first frame). Without a pose in the reading, one is integrated from ``v`` and
    ``ω`` along the exact arc (from the origin at the first frame); with one, ``v`` and ``ω``
    are those of the pose increment over the frame interval."""
    t = read_field(odometry, ("t",), "time t")
    v = read_field(odometry, ("v", "speed"), "speed v")
    w = read_field(odometry, ("omega", "yaw_rate"), "yaw rate omega")
    x = read_field(odometry, ("x",), "x", required=False)
    y = read_field(odometry, ("y",), "y", required=False)
    th = read_field(odometry, ("theta",), "theta", required=False)
    if t_last is not None and not t > t_last:
        raise VisionInputError(
            f"odometry t must increase from frame to frame, got {t} after {t_last}")
    if x is None or y is None or th is None:
        if last_pose is None or t_last is None:
            x, y, th = 0.0, 0.0, 0.0
        else:
            from robots.odometry import Pose2D, advance_pose

            dt = t - t_last
            p = advance_pose(Pose2D(*last_pose), v * dt, w * dt)
            x, y, th = p.x, p.y, p.theta
    elif last_pose is not None and t_last is not None:
        # The rates over the frame interval, from the pose increments: an encoder reading's
        # instantaneous v and ω carry the white noise of one encoder step.
        dt = t - t_last
        x0, y0, th0 = last_pose
        ds = math.hypot(x - x0, y - y0)
        if (x - x0) * math.cos(th0) + (y - y0) * math.sin(th0) < 0.0:
            ds = -ds
        v, w = ds / dt, wrap_angle(th - th0) / dt
    return OdometrySample(t, v, w, x, y, th)  # type: ignore[arg-type]
