"""Decoding a recording into control ticks: everything recorded for one vehicle at one tick.

:func:`iter_ticks` groups a :class:`~trials.recording.reader.Recording`'s messages by vehicle
and tick (odometry, true pose, command, mode, camera image, percept, switches);
:func:`decode_image` decodes a recorded ``foxglove.CompressedImage``; :func:`meta_from_dict`
rebuilds the trial metadata; :class:`OdometryClock` pairs frames with the odometry of their
tick.
"""

from __future__ import annotations

import base64
import logging
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np

from trials.recording.messages import camera_info_from_dict
from trials.recording.reader import Recording, RecordingError
from trials.sim.stream import (
    TrialMeta,
    VehicleSample,
)

log = logging.getLogger(__name__)


@dataclass
class _Tick:
    """Everything recorded for one vehicle at one control tick."""

    t: float
    vehicle: str
    ns: int = 0
    odometry: dict[str, Any] | None = None
    truth: dict[str, Any] | None = None
    command: dict[str, Any] | None = None
    mode: str | None = None  # the active mode: recorded at this tick or at an earlier one
    image: dict[str, Any] | None = None
    overlay: dict[str, Any] | None = None
    percept: dict[str, Any] | None = None
    switches: list[dict[str, Any]] = field(default_factory=list)


#: The largest frame a recording may hold (a camera file's limit too), checked in the image's
#: header before it is decoded.
MAX_FRAME_PIXELS = 4096 * 4096


def image_size(raw: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG or JPEG header, ``None`` when it is neither (or the
    header is cut); read without decoding the image."""
    if raw[:8] == b"\x89PNG\r\n\x1a\n" and len(raw) >= 24:
        return int.from_bytes(raw[16:20], "big"), int.from_bytes(raw[20:24], "big")
    if raw[:2] != b"\xff\xd8":
        return None
    i = 2
    while i + 9 <= len(raw):  # JPEG markers up to the first start-of-frame
        if raw[i] != 0xFF:
            return None
        marker = raw[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        length = int.from_bytes(raw[i + 2:i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(raw[i + 7:i + 9], "big"), int.from_bytes(raw[i + 5:i + 7],
                                                                             "big")
        i += 2 + length
    return None


def decode_image(message: Mapping[str, Any], where: str = "") -> np.ndarray:
    """The RGB image of a ``foxglove.CompressedImage`` message (JSON, base64 data).

    Raises RecordingError when the data is not a decodable JPEG/PNG."""
    try:
        raw = base64.b64decode(message["data"], validate=True)
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"image {where} has no valid base64 data ({exc})") from None
    size = image_size(raw)
    if size is not None and size[0] * size[1] > MAX_FRAME_PIXELS:
        raise RecordingError(f"image {where} is {size[0]}x{size[1]} px, over the limit of "
                             f"{MAX_FRAME_PIXELS} pixels")
    bgr = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RecordingError(f"image {where} ({message.get('format', '?')}, {len(raw)} bytes) "
                             "cannot be decoded")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def iter_ticks(recording: Recording) -> Iterator[_Tick]:
    """The recording's control ticks, vehicle by vehicle, in time order (streamed: one tick
    per vehicle is held in memory)."""
    open_ticks: dict[str, _Tick] = {}
    modes: dict[str, str | None] = {}  # mode messages come only on change: carry them on
    for msg in recording.messages():
        parts = msg.topic.strip("/").split("/")
        if len(parts) < 2 or parts[0] == "trial":
            continue
        vehicle, kind = parts[0], "/".join(parts[1:])
        if kind not in ("odometry", "wheel_command", "mode", "switch", "camera/image",
                        "camera/overlay", "percept"):
            continue
        ns = msg.log_time_ns
        tick = open_ticks.get(vehicle)
        if tick is None or ns != tick.ns:
            if tick is not None:
                yield tick
            tick = open_ticks[vehicle] = _Tick(msg.t, vehicle, ns, mode=modes.get(vehicle))
        d = msg.data
        if isinstance(d, dict) and isinstance(d.get("t"), int | float):
            tick.t = float(d["t"])  # the exact time (the log time is rounded to 1 ns)
        if kind == "odometry":
            tick.odometry, tick.truth = d.get("odometry"), d.get("truth")
        elif kind == "wheel_command":
            tick.command = d
        elif kind == "mode":
            tick.mode = modes[vehicle] = d.get("mode")
        elif kind == "switch":
            tick.switches.append(d)
        elif kind == "camera/image":
            tick.image = d
        elif kind == "camera/overlay":
            tick.overlay = d
        else:
            tick.percept = d.get("percept")
    yield from open_ticks.values()


def sample_from_tick(tick: _Tick, cmd_u: float | None = None, mode: str | None = None
                      ) -> VehicleSample | None:
    if tick.odometry is None or tick.command is None:
        return None
    o, tr, c = tick.odometry, tick.truth or tick.odometry, tick.command
    return VehicleSample(
        tick.t, tick.vehicle, tr["x"], tr["y"], tr["theta"], tr["v"], tr["omega"],
        o["x"], o["y"], o["theta"], o["v"], o["omega"], c["cmd_v"],
        c["cmd_u"] if cmd_u is None else cmd_u, c["wheel_left"], c["wheel_right"],
        bool(c["saturated"]), mode or tick.mode or "")


def _meta_time(stamp: Any) -> float:
    """The start time (s) of a ``/trial/meta`` message's Foxglove ``timestamp`` (0 without one,
    as recordings made before it was the start's)."""
    if stamp is None:
        return 0.0
    sec, nsec = int(stamp["sec"]), int(stamp["nsec"])
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise ValueError(f"timestamp {stamp!r} is not a time >= 0")
    return sec + nsec / 1e9


def meta_from_dict(meta: Mapping[str, Any], **changes: Any) -> TrialMeta:
    """The :class:`TrialMeta` of a recording's ``/trial/meta`` message, with ``changes`` (field
    values) applied.

    Raises:
        ValueError: the message is malformed (a field of the wrong type, a camera without its
            intrinsics).
    """
    try:
        base = TrialMeta(
            world_name=str(meta.get("world_name", "")), world_text=str(meta.get("world_text", "")),
            seed=int(meta.get("seed", 0)), perception=str(meta.get("perception", "")),
            physics_hz=float(meta.get("physics_hz", 0.0)),
            control_hz=float(meta.get("control_hz", 0.0)),
            vehicles=[str(v) for v in meta.get("vehicles", [])],
            cameras={str(k): camera_info_from_dict(v)
                     for k, v in (meta.get("cameras") or {}).items()},
            versions=dict(meta.get("versions") or {}), settings=dict(meta.get("settings") or {}),
            t0=_meta_time(meta.get("timestamp")))
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"the recording's /trial/meta message is malformed ({exc})") from None
    return replace(base, **changes)


class OdometryClock:
    """The time stamp of a simulated rover's odometry reading at a control tick.

    A recording without the odometry's own time (``odometry.t``) gets it reconstructed: the
    simulated rover's odometry (``robots.odometry.WheelOdometry``) adds ``dt = 1/physics_hz``
    per physics step, so after ``k = round(t * physics_hz)`` steps its clock is that float sum,
    which differs from the tick time ``k / physics_hz`` in the last bits. Time-to-transit
    divides by time differences, so the estimator is given the same clock as in the trial.
    With ``physics_hz = 0`` (real footage) the tick time is used as it is.
    """

    def __init__(self, physics_hz: float) -> None:
        self.dt = 1.0 / physics_hz if physics_hz > 0 else 0.0
        self.hz = physics_hz
        self.k = 0
        self.t = 0.0

    def __call__(self, tick_t: float) -> float:
        if self.dt == 0.0:
            return tick_t
        target = int(round(tick_t * self.hz))
        if target < self.k:  # time went backwards: start again
            self.k, self.t = 0, 0.0
        while self.k < target:
            self.t += self.dt
            self.k += 1
        return self.t
