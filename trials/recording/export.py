"""Export a recording: the camera stream with an overlay as mp4, and CSV tables.

:func:`export_video` writes one vehicle's camera frames as H.264 mp4 (``yuv420p``, playable in
browsers) with the recorded percepts drawn on top: a vertical line at each remembered
landmark's bearing (green: measured from the image, grey: dead-reckoned, red: invalid) labelled
with its time-to-transit, a box marker for the leader with ``α`` and the virtual loom, and a
header with the time and the active primitive. A recorded ``/V/camera/overlay`` stream is
used instead when present.

:func:`export_csv` writes three tables into a directory:

- ``trajectory.csv``: one row per vehicle per control tick: ``t, vehicle, x, y, theta, v,
  omega`` (true state; empty for real footage), ``odom_x, odom_y, odom_theta, odom_v,
  odom_omega``, ``cmd_v, cmd_u, wheel_left, wheel_right, saturated, mode``;
- ``percepts.csv``: ``vehicle`` plus :data:`trials.recording.footage_replay.PERCEPT_CSV_COLUMNS`:
  one row per
  landmark percept (``kind=landmark``) and per leader percept (``kind=leader``) per frame (one
  ``kind=none`` row for a frame with neither); when the recording's percepts have region bands
  (vision, or truth in a world with walls), followed by
  :data:`trials.recording.footage_replay.REGION_CSV_COLUMNS` (``region.<band>.tau_s``,
  ``region.<band>.valid``), the frame's bands on each of its rows;
- ``switches.csv``: ``t, vehicle, from_primitive, to_primitive, reason``.
"""

from __future__ import annotations

import contextlib
import csv
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from contract.angles import wrap_angle
from contract.checks import check_number
from contract.files import atomic_path
from contract.percept import Percept, percept_from_dict
from trials.recording.footage_replay import (
    PERCEPT_CSV_COLUMNS,
    REGION_CSV_COLUMNS,
    percept_rows,
)
from trials.recording.messages import camera_info_from_dict
from trials.recording.reader import Recording, RecordingError, open_recording
from trials.recording.ticks import decode_image, iter_ticks
from trials.sim.stream import CameraInfo

log = logging.getLogger(__name__)

#: the frame rates an exported video may be given (Hz): what players show as motion
MIN_VIDEO_FPS, MAX_VIDEO_FPS = 1.0, 1000.0

TRAJECTORY_COLUMNS = (
    "t", "vehicle", "x", "y", "theta", "v", "omega", "odom_x", "odom_y", "odom_theta",
    "odom_v", "odom_omega", "cmd_v", "cmd_u", "wheel_left", "wheel_right", "saturated", "mode",
)
SWITCH_COLUMNS = ("t", "vehicle", "from_primitive", "to_primitive", "reason")


def _column(camera: CameraInfo, bearing: float) -> float | None:
    """Image column of a body-frame bearing for a level camera, or ``None`` out of view."""
    angle = bearing - math.radians(camera.yaw_deg)
    angle = wrap_angle(angle)
    if abs(angle) >= math.radians(89.0):
        return None
    u = camera.cx - camera.fx * math.tan(angle)
    return u if -0.5 <= u <= camera.width - 0.5 else None


def draw_percept_overlay(rgb: np.ndarray, percept: Percept, camera: CameraInfo,
                         mode: str = "") -> np.ndarray:
    """A copy of ``rgb`` with ``percept`` drawn on it (see the module docstring)."""
    img = np.ascontiguousarray(rgb.copy())
    h, w = img.shape[:2]
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, max(0.28, 0.32 * w / 320)
    shown = sorted(((u, lm) for lm in percept.landmarks.values()
                    if (u := _column(camera, lm.bearing)) is not None), key=lambda p: p[0])
    top = 18
    for row, (u, lm) in enumerate(shown):
        colour = (220, 40, 40) if not lm.valid else (
            (40, 220, 60) if lm.support > 0 else (170, 170, 170))
        x = int(round(u))
        y = top + 11 * (row % 4) + 9  # labels on four staggered rows
        cv2.line(img, (x, y + 2), (x, h - 1), colour, 1, cv2.LINE_AA)
        label = f"{lm.id} {lm.time_to_transit:.1f}s" if lm.valid else f"{lm.id} -"
        cv2.putText(img, label, (min(max(0, x - 8), w - 48), y), font, scale, colour, 1,
                    cv2.LINE_AA)
    ld = percept.leader
    if ld is not None and ld.valid:
        u = _column(camera, ld.bearing)
        if u is not None:
            x, y = int(round(u)), h // 2
            cv2.rectangle(img, (x - 8, y - 8), (x + 8, y + 8), (255, 140, 0), 1, cv2.LINE_AA)
            text = f"a={math.degrees(ld.alpha):+.0f}d"
            if ld.virtual_loom_valid:
                text += f" l={ld.virtual_loom:.2f}"
            cv2.putText(img, text, (max(0, x - 30), y + 20), font, scale, (255, 140, 0), 1,
                        cv2.LINE_AA)
    cv2.rectangle(img, (0, 0), (w - 1, 14), (0, 0, 0), -1)
    cv2.putText(img, f"t={percept.t:6.2f}s {mode}", (3, 11), font, scale, (255, 255, 255), 1,
                cv2.LINE_AA)
    return img


def _pick_vehicle(rec: Recording, vehicle: str | None) -> str:
    framed = [t.split("/")[1] for t in rec.topics("foxglove.CompressedImage")
              if t.endswith("/camera/image")]
    if vehicle is None:
        if not framed:
            raise RecordingError(f"{rec.path}: has no camera frames to export")
        return framed[0]
    if vehicle not in framed:
        raise RecordingError(f"{rec.path}: no camera frames of vehicle {vehicle!r} (vehicles "
                             f"with frames: {', '.join(framed) or 'none'})")
    return vehicle


@dataclass(frozen=True)
class VideoExport:
    """What :func:`export_video` wrote."""

    path: Path
    frames: int
    fps: float
    vehicle: str


def export_video(recording: str | os.PathLike | Recording, out: str | os.PathLike, *,
                 vehicle: str | None = None, overlay: bool = True, fps: float | None = None
                 ) -> VideoExport:
    """Write ``vehicle``'s camera stream (default: the first with frames) to an mp4.

    Raises:
        RecordingError: the recording is unreadable or has no frames of ``vehicle``.
    """
    from trials.recording.video import Mp4Writer

    if fps is not None:
        check_number("fps", fps, ge=MIN_VIDEO_FPS, le=MAX_VIDEO_FPS)
    rec = recording if isinstance(recording, Recording) else open_recording(recording)
    meta = rec.meta or {}
    name = _pick_vehicle(rec, vehicle)
    camera_d = meta.get("cameras", {}).get(name)
    camera = camera_info_from_dict(camera_d) if camera_d else None
    rate = float(fps) if fps is not None else (
        camera.rate_hz if camera is not None else rec.channels[f"/{name}/camera/image"].rate_hz
        or 30.0)
    writer: Any = None
    frames = 0
    mode = ""
    try:
        for tick in iter_ticks(rec):
            if tick.vehicle != name:
                continue
            if tick.mode is not None:
                mode = tick.mode
            if tick.image is None:
                continue
            where = f"of {name} at t={tick.t:.3f} s"
            if overlay and tick.overlay is not None:
                img = decode_image(tick.overlay, where)
            else:
                img = decode_image(tick.image, where)
                if overlay and tick.percept is not None:
                    cam = camera or _default_camera(img)
                    img = draw_percept_overlay(img, percept_from_dict(tick.percept), cam, mode)
            if writer is None:
                writer = Mp4Writer(out, rate)
            writer.write(img)
            frames += 1
    except BaseException:
        if writer is not None:  # a recording that fails part-way leaves no video
            writer.abort()
        raise
    if writer is not None:
        writer.close()
    if frames == 0:
        raise RecordingError(f"{rec.path}: no complete frame of {name} to export")
    return VideoExport(Path(out), frames, rate, name)


def _default_camera(img: np.ndarray) -> CameraInfo:
    h, w = img.shape[:2]
    f = w / 2.0  # 90 degree field of view
    return CameraInfo(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0)


@dataclass(frozen=True)
class CsvExport:
    """What :func:`export_csv` wrote: the files and their row counts."""

    trajectory: Path
    percepts: Path
    switches: Path
    rows: dict[str, int]


def has_regions(rec: Recording) -> bool:
    """Whether any recorded percept has region bands (read up to the first that has)."""
    topics = [t for t in rec.topics() if t.endswith("/percept")]
    for msg in rec.messages(topics):
        percept = msg.data.get("percept") if isinstance(msg.data, dict) else None
        if isinstance(percept, dict) and percept.get("regions"):
            return True
    return False


def export_csv(recording: str | os.PathLike | Recording, out_dir: str | os.PathLike
               ) -> CsvExport:
    """Write ``trajectory.csv``, ``percepts.csv`` and ``switches.csv`` into ``out_dir``."""
    rec = recording if isinstance(recording, Recording) else open_recording(recording)
    regions = has_regions(rec)
    d = Path(out_dir)
    if d.exists() and not d.is_dir():
        raise ValueError(f"--csv {d}: exists and is not a directory")
    d.mkdir(parents=True, exist_ok=True)
    paths = {k: d / f"{k}.csv" for k in ("trajectory", "percepts", "switches")}
    rows = dict.fromkeys(paths, 0)
    modes: dict[str, str] = {}
    # each table under a temporary name, renamed into place only when every one is complete
    # (a recording that fails part-way leaves the folder as it was)
    with contextlib.ExitStack() as files:
        tmp = {k: files.enter_context(atomic_path(p)) for k, p in paths.items()}
        ft, fp, fs = (files.enter_context(open(tmp[k], "w", newline="", encoding="utf-8"))
                      for k in ("trajectory", "percepts", "switches"))
        wt = csv.DictWriter(ft, fieldnames=TRAJECTORY_COLUMNS)
        wp = csv.DictWriter(fp, fieldnames=("vehicle", *PERCEPT_CSV_COLUMNS,
                                            *(REGION_CSV_COLUMNS if regions else ())))
        ws = csv.DictWriter(fs, fieldnames=SWITCH_COLUMNS)
        for w in (wt, wp, ws):
            w.writeheader()
        frame_no: dict[str, int] = {}
        for tick in iter_ticks(rec):
            v = tick.vehicle
            if tick.mode is not None:
                modes[v] = tick.mode
            for sw in tick.switches:
                ws.writerow({k: sw.get(k, "") for k in SWITCH_COLUMNS})
                rows["switches"] += 1
            if tick.odometry is not None:
                o, tr, c = tick.odometry, tick.truth or {}, tick.command or {}
                wt.writerow({
                    "t": tick.t, "vehicle": v,
                    **{k: tr.get(k, "") for k in ("x", "y", "theta", "v", "omega")},
                    **{f"odom_{k}": o.get(k, "") for k in ("x", "y", "theta", "v", "omega")},
                    **{k: c.get(k, "") for k in ("cmd_v", "cmd_u", "wheel_left",
                                                 "wheel_right")},
                    "saturated": "" if "saturated" not in c else int(bool(c["saturated"])),
                    "mode": modes.get(v, "")})
                rows["trajectory"] += 1
            if tick.percept is not None:
                n = frame_no.get(v, 0)
                frame_no[v] = n + 1
                for row in percept_rows(percept_from_dict(tick.percept), n, regions):
                    wp.writerow({"vehicle": v, **row})
                    rows["percepts"] += 1
    return CsvExport(paths["trajectory"], paths["percepts"], paths["switches"], rows)
