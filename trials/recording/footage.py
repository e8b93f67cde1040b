"""Inputs of a real rover's run: camera calibration YAML, odometry CSV, video frames.

Camera file (``CAMERA.yaml``): the ROS ``camera_info`` YAML that ``camera_calibration`` and
``camera_calibration_parsers`` write, plus optional loomlab keys for the mount::

    image_width: 320
    image_height: 240
    camera_name: front            # optional
    camera_matrix: {rows: 3, cols: 3, data: [277.1, 0, 160, 0, 277.1, 120, 0, 0, 1]}
    distortion_model: plumb_bob    # optional (plumb_bob | rational_polynomial | equidistant
                                   #   | none)
    distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}   # optional
    # loomlab additions, all optional:
    mount: forward                 # forward | left | right (default forward)
    offset_m: [0.20, 0.0, 0.15]    # camera centre in the body frame: ahead, left, up (m)
    pitch_deg: 0.0                 # optical axis tilted down by this much
    yaw_offset_deg: 0.0            # optical axis turned left of the mount's axis (|.| < 45)
    roll_deg: 0.0                  # camera turned about its axis, + lifts its left (|.| < 45)

Non-zero distortion coefficients are removed before the estimator sees a frame, with the same
camera matrix (:class:`trials.recording.undistort.Undistorter`; ``equidistant`` is the fisheye
model).

Odometry file (``ODOMETRY.csv``): comma-separated with a header row; one row per odometry
reading, times increasing:

====================  ========  =====================================================
column                required  meaning
====================  ========  =====================================================
``t``                 yes       time, s (the video's first frame is at ``t0``, default
                                the first row's ``t``)
``v``                 yes       forward speed, m/s
``omega``             yes       yaw rate, rad/s, positive turning left
``x``, ``y``          no        integrated position, m (odometry frame = world frame
                                when a world file gives remembered landmarks)
``theta``             no        integrated heading, rad, positive left
====================  ========  =====================================================

Without ``x, y, theta`` the pose is integrated from ``v`` and ``omega`` along exact arcs from
``(0, 0, 0)``, each row's ``v`` and ``omega`` held until the next row's time. Values at frame
times are linearly interpolated (``theta`` unwrapped first); frames outside the odometry's
time span are skipped with a warning.
"""

from __future__ import annotations

import csv
import logging
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robots.camera_model import MAX_MOUNT_DEVIATION_DEG, MOUNT_YAW_DEG
from trials.recording.errors import OneLineError
from trials.recording.undistort import DISTORTION_COUNTS
from trials.sim.stream import CameraInfo

log = logging.getLogger(__name__)


class FootageError(OneLineError):
    """A camera file, odometry file or video that cannot be used; names the file and why."""


@dataclass(frozen=True)
class CameraFile:
    """A camera calibration read from YAML: the pinhole camera plus its distortion."""

    info: CameraInfo
    name: str
    distortion_model: str
    distortion: tuple[float, ...]

    @property
    def camera_matrix(self) -> np.ndarray:
        i = self.info
        return np.array([[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]])

    @property
    def distorted(self) -> bool:
        return any(abs(d) > 0.0 for d in self.distortion)


#: Limits of a camera file (docs/recording.md, "Limits"): its size in bytes, the nesting depth
#: of its mappings and lists, and the largest image (width and height, and pixels).
MAX_CAMERA_FILE_BYTES = 1_000_000
MAX_YAML_DEPTH = 8
MAX_IMAGE_SIDE = 8192
MAX_IMAGE_PIXELS = 4096 * 4096
#: Limits of an odometry file: its size, and the magnitude of each column (``t`` up to about
#: the year 2286 in Unix seconds, so any clock a robot keeps fits a recording's log time).
MAX_ODOMETRY_FILE_BYTES = 200_000_000
ODOMETRY_LIMITS = {"t": 1e10, "v": 100.0, "omega": 100.0, "x": 1e6, "y": 1e6, "theta": 1e6}


def _matrix(path: Path, data: dict, key: str, n: int | None) -> list[float]:
    value = data.get(key)
    shape = None
    if isinstance(value, dict):
        rows, cols = value.get("rows"), value.get("cols")
        if _is_int(rows) and _is_int(cols):
            shape = (rows, cols)
        value = value.get("data")
    if not isinstance(value, list):
        raise FootageError(f"{path}: {key} must be a list of numbers or a mapping with 'data', "
                           f"got {_short(value)}")
    if len(value) > 64:
        raise FootageError(f"{path}: {key} has {len(value)} entries; at most 64")
    out = []
    for v in value:
        f = _number(v)
        if f is None:
            raise FootageError(f"{path}: {key} has a non-number entry: {_short(v)}")
        out.append(f)
    if n is not None and len(out) != n:
        raise FootageError(f"{path}: {key} must have {n} numbers, got {len(out)}")
    if shape is not None and shape[0] * shape[1] != len(out):
        raise FootageError(f"{path}: {key} says rows {shape[0]} x cols {shape[1]} but has "
                           f"{len(out)} numbers")
    if not all(math.isfinite(v) for v in out):
        raise FootageError(f"{path}: {key} has a non-finite entry: {_short(value)}")
    return out


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> float | None:
    """``v`` as a float when it is a number (not a boolean) or a numeric string, else None."""
    if isinstance(v, bool):
        return None
    if isinstance(v, int | float | str):
        try:
            return float(v)
        except (ValueError, OverflowError):
            return None
    return None


def _short(v: Any) -> str:
    try:
        s = repr(v)
    except (RecursionError, ValueError):
        return f"<{type(v).__name__}>"
    return s if len(s) <= 60 else s[:57] + "..."


def _integer(path: Path, data: dict, key: str) -> int:
    v = data[key]
    f = _number(v)
    if f is None or not math.isfinite(f) or f != int(f):
        raise FootageError(f"{path}: {key} must be an integer, got {_short(v)}")
    return int(f)


def _load_yaml(p: Path) -> Any:
    """The file's YAML, read with PyYAML's safe loader after a scan of its events that
    refuses aliases (so no billion-laughs expansion) and nesting over :data:`MAX_YAML_DEPTH`
    (so no recursion on hostile input)."""
    import yaml

    try:
        size = p.stat().st_size
        if p.is_dir():
            raise FootageError(f"{p}: is a directory, not a camera file")
        if size > MAX_CAMERA_FILE_BYTES:
            raise FootageError(f"{p}: is {size} bytes; a camera file may have at most "
                               f"{MAX_CAMERA_FILE_BYTES}")
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"no such camera file: {p}") from None
    except UnicodeDecodeError:
        raise FootageError(f"{p}: not UTF-8 text") from None
    except OSError as exc:
        raise FootageError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise FootageError(f"{p}: line {event.start_mark.line + 1}: YAML aliases "
                                   f"(*{event.anchor}) are not allowed in a camera file")
            if isinstance(event, yaml.MappingStartEvent | yaml.SequenceStartEvent):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise FootageError(f"{p}: line {event.start_mark.line + 1}: nested more "
                                       f"than {MAX_YAML_DEPTH} levels deep")
            elif isinstance(event, yaml.MappingEndEvent | yaml.SequenceEndEvent):
                depth -= 1
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = " ".join(str(x) for x in (exc.context, exc.problem) if x)
        raise FootageError(f"{p}: not valid YAML: {where}{what}") from None
    except (yaml.YAMLError, RecursionError, ValueError) as exc:
        if isinstance(exc, FootageError):
            raise
        raise FootageError(f"{p}: not valid YAML ({type(exc).__name__}: {exc})") from None


def read_camera_yaml(path: str | os.PathLike, rate_hz: float = 30.0) -> CameraFile:
    """Read a camera file (see the module docstring).

    Raises:
        FootageError: naming the file and the missing or bad key.
    """
    p = Path(path)
    data = _load_yaml(p)
    if not isinstance(data, dict):
        raise FootageError(f"{p}: expected a mapping of camera_info keys, got "
                           f"{type(data).__name__}")
    for key in ("image_width", "image_height", "camera_matrix"):
        if key not in data:
            raise FootageError(f"{p}: missing key {key!r}")
    width, height = _integer(p, data, "image_width"), _integer(p, data, "image_height")
    if not (16 <= width <= MAX_IMAGE_SIDE and 16 <= height <= MAX_IMAGE_SIDE):
        raise FootageError(f"{p}: image size {width}x{height} is out of range "
                           f"16..{MAX_IMAGE_SIDE}")
    if width * height > MAX_IMAGE_PIXELS:
        raise FootageError(f"{p}: image size {width}x{height} is over the limit of "
                           f"{MAX_IMAGE_PIXELS} pixels")
    k = _matrix(p, data, "camera_matrix", 9)
    fx, fy, cx, cy = k[0], k[4], k[2], k[5]
    if not (fx > 0 and fy > 0):
        raise FootageError(f"{p}: camera_matrix focal lengths must be > 0, got fx={fx}, fy={fy}")
    if not (0 <= cx <= width and 0 <= cy <= height):
        raise FootageError(f"{p}: camera_matrix principal point ({cx:g}, {cy:g}) is outside "
                           f"the {width}x{height} image")
    dist: list[float] = []
    if "distortion_coefficients" in data:
        dist = _matrix(p, data, "distortion_coefficients", None)
    raw_model = data.get("distortion_model", "plumb_bob" if dist else "")
    if not isinstance(raw_model, str | type(None)):
        raise FootageError(f"{p}: distortion_model must be a string, got {_short(raw_model)}")
    model = raw_model or ""
    if model == "none":
        model, dist = "", []
    if model not in ("", *DISTORTION_COUNTS):
        raise FootageError(f"{p}: distortion_model must be "
                           f"{', '.join(DISTORTION_COUNTS)} or none, got {model!r}")
    if dist and any(d != 0.0 for d in dist):
        counts = DISTORTION_COUNTS.get(model or "plumb_bob", ())
        if len(dist) not in counts:
            raise FootageError(f"{p}: distortion_coefficients: {model or 'plumb_bob'} takes "
                               f"{' or '.join(map(str, counts))} coefficients, got {len(dist)}")
    mount = data.get("mount", "forward")
    if mount not in ("forward", "left", "right"):
        raise FootageError(f"{p}: mount must be forward, left or right, got {_short(mount)}")
    default_offset = {"forward": (0.20, 0.0, 0.15), "left": (0.05, 0.12, 0.15),
                      "right": (0.05, -0.12, 0.15)}[mount]
    offset = tuple(_matrix(p, data, "offset_m", 3)) if "offset_m" in data else default_offset
    if not all(abs(v) <= 10.0 for v in offset):
        raise FootageError(f"{p}: offset_m must be within 10 m of the body origin, got "
                           f"{list(offset)}")
    pitch = _number(data.get("pitch_deg", 0.0))
    if pitch is None or not -90.0 < pitch < 90.0:  # the camera mount's range: +-90 is degenerate
        raise FootageError(f"{p}: pitch_deg must be a number in (-90, 90), got "
                           f"{_short(data.get('pitch_deg'))}")
    turns = []
    for key in ("yaw_offset_deg", "roll_deg"):
        value = _number(data.get(key, 0.0))
        if value is None or not abs(value) < MAX_MOUNT_DEVIATION_DEG:
            raise FootageError(f"{p}: {key} must be a number in (-{MAX_MOUNT_DEVIATION_DEG:g}, "
                               f"{MAX_MOUNT_DEVIATION_DEG:g}), got {_short(data.get(key))}")
        turns.append(value)
    name = data.get("camera_name", "camera")
    if not isinstance(name, str | int | float) or isinstance(name, bool):
        raise FootageError(f"{p}: camera_name must be a string, got {_short(name)}")
    info = CameraInfo(width, height, fx, fy, cx, cy, mount, float(rate_hz), offset,  # type: ignore[arg-type]
                      MOUNT_YAW_DEG[mount] + turns[0], pitch, turns[1])
    return CameraFile(info, str(name)[:200], model, tuple(dist))


@dataclass(frozen=True)
class OdometryTable:
    """Odometry readings as arrays (see the module docstring)."""

    t: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    has_pose: bool

    def at(self, t: float) -> dict[str, float] | None:
        """Values interpolated at ``t``; ``None`` outside the table's time span."""
        if not (self.t[0] <= t <= self.t[-1]):
            return None
        return {"t": float(t), "v": float(np.interp(t, self.t, self.v)),
                "omega": float(np.interp(t, self.t, self.omega)),
                "x": float(np.interp(t, self.t, self.x)),
                "y": float(np.interp(t, self.t, self.y)),
                "theta": float(np.interp(t, self.t, self.theta))}


def read_csv_rows(path: str | os.PathLike, what: str, max_bytes: int
                  ) -> list[tuple[int, list[str]]]:
    """The rows of the CSV file ``path`` (a ``what`` file: "odometry", "landmarks"), each with
    the line it ends on, blank rows left out.

    Raises:
        FootageError: a directory, a file over ``max_bytes``, not UTF-8, not CSV, unreadable.
        FileNotFoundError: no such file.
    """
    p = Path(path)
    a_what = f"{'an' if what[:1] in 'aeiou' else 'a'} {what}"
    try:
        if p.is_dir():
            raise FootageError(f"{p}: is a directory, not {a_what} file")
        size = p.stat().st_size
        if size > max_bytes:
            raise FootageError(f"{p}: is {size} bytes; {a_what} file may have at most "
                               f"{max_bytes}")
        # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name
        with open(p, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            try:
                rows = [(reader.line_num, r) for r in reader]
            except csv.Error as exc:
                raise FootageError(f"{p}: row {reader.line_num}: not CSV ({exc})") from None
    except FileNotFoundError:
        raise FileNotFoundError(f"no such {what} file: {p}") from None
    except UnicodeDecodeError:
        raise FootageError(f"{p}: not UTF-8 text") from None
    except OSError as exc:
        raise FootageError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    return [(n, r) for n, r in rows if r and any(c.strip() for c in r)]


def read_odometry_csv(path: str | os.PathLike) -> OdometryTable:
    """Read an odometry file (see the module docstring).

    Raises:
        FootageError: naming the file, the row and the column of a bad value.
    """
    p = Path(path)
    rows = [r for _, r in read_csv_rows(p, "odometry", MAX_ODOMETRY_FILE_BYTES)]
    if len(rows) < 3:
        raise FootageError(f"{p}: need a header row and at least 2 readings, got {len(rows)} rows")
    header = [c.strip() for c in rows[0]]
    for col in ("t", "v", "omega"):
        if col not in header:
            raise FootageError(f"{p}: missing column {col!r} (header: "
                               f"{_short(', '.join(header))})")
    pose_cols = [c for c in ("x", "y", "theta") if c in header]
    if pose_cols and len(pose_cols) != 3:
        raise FootageError(f"{p}: give all of x, y, theta or none (found {', '.join(pose_cols)})")
    cols = ["t", "v", "omega", *pose_cols]
    idx = {c: header.index(c) for c in cols}
    values = {c: np.empty(len(rows) - 1) for c in cols}
    for i, row in enumerate(rows[1:]):
        for c in cols:
            try:
                value = float(row[idx[c]])
            except (IndexError, ValueError):
                cell = row[idx[c]] if idx[c] < len(row) else "<missing>"
                raise FootageError(f"{p}: row {i + 2}, column {c!r}: not a number: "
                                   f"{_short(cell)}") from None
            if not math.isfinite(value):
                raise FootageError(f"{p}: row {i + 2}, column {c!r}: not finite: {value!r}")
            if abs(value) > ODOMETRY_LIMITS[c]:
                raise FootageError(f"{p}: row {i + 2}, column {c!r}: {value:g} is beyond "
                                   f"±{ODOMETRY_LIMITS[c]:g}")
            values[c][i] = value
    t = values["t"]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise FootageError(f"{p}: row {int(bad[0]) + 3}: t must increase ({t[bad[0] + 1]} after "
                           f"{t[bad[0]]})")
    if pose_cols:
        x, y, theta = values["x"], values["y"], np.unwrap(values["theta"])
    else:
        x, y, theta = _integrate(t, values["v"], values["omega"])
    return OdometryTable(t, values["v"], values["omega"], x, y, theta, bool(pose_cols))


def _integrate(t: np.ndarray, v: np.ndarray, w: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from robots.odometry import Pose2D, advance_pose

    x, y, th = np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t))
    pose = Pose2D(0.0, 0.0, 0.0)
    unwrapped = 0.0
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        dth = float(w[i - 1] * dt)
        pose = advance_pose(pose, float(v[i - 1] * dt), dth)
        unwrapped += dth
        x[i], y[i], th[i] = pose.x, pose.y, unwrapped
    return x, y, th


def video_frames(path: str | os.PathLike, fps: float | None = None
                 ) -> tuple[float, Iterator[tuple[int, np.ndarray]]]:
    """The frame rate and an iterator of ``(index, rgb)`` of a video file (any format ffmpeg
    reads). ``fps`` overrides the rate stored in the file.

    Raises:
        FootageError: the file cannot be opened as a video or has no frame rate.
    """
    import imageio.v2 as imageio

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such video: {p}")
    if p.is_dir():
        raise FootageError(f"{p}: is a folder, not a video file")
    try:
        reader = imageio.get_reader(str(p), format="FFMPEG")
        meta: dict[str, Any] = reader.get_meta_data()
    except Exception as exc:  # noqa: BLE001 - imageio/ffmpeg raise many types
        raise FootageError(f"{p}: cannot be read as a video ({type(exc).__name__}: {exc})"
                           ) from None
    rate = float(fps) if fps is not None else float(meta.get("fps") or 0.0)
    if not (math.isfinite(rate) and rate > 0):
        reader.close()
        raise FootageError(f"{p}: the video has no frame rate; pass fps")

    def frames() -> Iterator[tuple[int, np.ndarray]]:
        try:
            for i, image in enumerate(reader):
                rgb = np.asarray(image)
                if rgb.ndim == 3 and rgb.shape[2] == 4:
                    rgb = rgb[:, :, :3]
                yield i, np.ascontiguousarray(rgb, dtype=np.uint8)
        finally:
            reader.close()

    return rate, frames()
