"""Frame sources: the same iteration for the simulated camera, a video file, or an image folder.

Every source is an iterable of :class:`SourceFrame` ``(image, odometry, index, truth)``, so one
loop runs the estimator on any of them::

    for frame in source:
        percept = estimator.update(frame.image, frame.odometry)

- :class:`SimulatedCameraSource`: a ``robots.camera.Camera`` on a rover (``KinematicRover`` or
  the physics ``Rover``) in a PyBullet scene, driven by a fixed ``(v, u)`` command or a function
  of time; ``truth`` is the rover's true pose.
- :class:`VideoFileSource`: any file ``cv2.VideoCapture`` reads (mp4, avi, ...), frame ``k``
  paired with row ``k`` of an odometry CSV.
- :class:`ImageFolderSource`: the images of a folder (``.png``, ``.jpg``, ``.jpeg``, ``.bmp``) in
  name order, or the files named in the CSV's ``image`` column, paired with the CSV's rows.

Odometry CSV (:func:`read_odometry_csv`), one row per frame, a header line naming the columns:

    ========  ======  ============================================================
    column    unit    meaning
    ========  ======  ============================================================
    t         s       frame time, increasing
    v         m/s     speed
    omega     rad/s   yaw rate, positive turning left
    x, y      m       integrated pose (optional; all three or none)
    theta     rad     heading from world x, counter-clockwise (optional)
    image             image file name, relative to the folder (optional)
    ========  ======  ============================================================

Without ``x, y, theta`` the pose is integrated from ``v`` and ``omega`` along exact arcs,
starting at ``(0, 0, 0)``. Extra columns are ignored. Images are returned as RGB uint8.
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from robots.odometry import Odometry, Pose2D, advance_pose
from vision.errors import VisionInputError

logger = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


class SourceFrame(NamedTuple):
    """One frame of a source: RGB ``image`` (H, W, 3) uint8, its ``odometry``
    (``robots.odometry.Odometry``), running ``index``, and the true pose when known."""

    image: NDArray[np.uint8]
    odometry: Odometry
    index: int
    truth: Pose2D | None = None


@runtime_checkable
class FrameSource(Protocol):
    """Anything that yields :class:`SourceFrame` objects."""

    def __iter__(self) -> Iterator[SourceFrame]: ...


# --- odometry CSV -------------------------------------------------------------------------------

def read_odometry_csv(path: str | Path) -> tuple[list[Odometry], list[str] | None]:
    """Odometry rows of a CSV file (module docstring) and the ``image`` column (or None).

    Raises:
        VisionInputError: missing file, missing column, non-numeric or non-finite value, or
            non-increasing ``t``; the message names the file, line and column.
    """
    p = Path(path)
    if not p.is_file():
        raise VisionInputError(f"odometry CSV {str(p)!r} does not exist")
    # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            cols = [c.strip() for c in (reader.fieldnames or [])]
            reader.fieldnames = cols
            missing = [c for c in ("t", "v", "omega") if c not in cols]
            if missing:
                raise VisionInputError(
                    f"odometry CSV {str(p)!r}: missing column(s) {', '.join(missing)} "
                    f"(have {', '.join(cols) or 'none'})")
            pose_cols = [c for c in ("x", "y", "theta") if c in cols]
            if pose_cols and len(pose_cols) != 3:
                raise VisionInputError(
                    f"odometry CSV {str(p)!r}: give all of x, y, theta or none (have "
                    f"{', '.join(pose_cols)})")
            has_image = "image" in cols
            out: list[Odometry] = []
            images: list[str] = []
            pose = Pose2D(0.0, 0.0, 0.0)
            t_prev: float | None = None
            for line, row in enumerate(reader, start=2):
                vals: dict[str, float] = {}
                for c in ("t", "v", "omega", *pose_cols):
                    raw = (row.get(c) or "").strip()
                    try:
                        vals[c] = float(raw)
                    except ValueError:
                        raise VisionInputError(
                            f"odometry CSV {str(p)!r} line {line}, column {c!r}: not a number: "
                            f"{raw!r}") from None
                    if not math.isfinite(vals[c]):
                        raise VisionInputError(
                            f"odometry CSV {str(p)!r} line {line}, column {c!r}: not finite: "
                            f"{raw!r}")
                t = vals["t"]
                if t_prev is not None and not t > t_prev:
                    raise VisionInputError(
                        f"odometry CSV {str(p)!r} line {line}, column 't': times must increase "
                        f"({t} after {t_prev})")
                if pose_cols:
                    pose = Pose2D(vals["x"], vals["y"], vals["theta"])
                elif t_prev is not None:
                    dt = t - t_prev
                    pose = advance_pose(pose, vals["v"] * dt, vals["omega"] * dt)
                out.append(Odometry(t, vals["v"], vals["omega"], pose.x, pose.y, pose.theta))
                if has_image:
                    images.append((row.get("image") or "").strip())
                t_prev = t
    except UnicodeDecodeError:
        raise VisionInputError(f"odometry CSV {str(p)!r}: not UTF-8 text") from None
    except csv.Error as exc:
        raise VisionInputError(f"odometry CSV {str(p)!r}: not CSV ({exc})") from None
    if not out:
        raise VisionInputError(f"odometry CSV {str(p)!r} has no rows")
    return out, (images if has_image else None)


def write_odometry_csv(path: str | Path, odometry: Sequence[Any],
                       images: Sequence[str] | None = None) -> None:
    """Write odometry readings (objects with ``t, v, omega, x, y, theta``) as a CSV that
    :func:`read_odometry_csv` reads back, optionally with an ``image`` column."""
    p = Path(path)
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "v", "omega", "x", "y", "theta"] + (["image"] if images else []))
        for k, o in enumerate(odometry):
            row = [repr(float(getattr(o, n))) for n in ("t", "v", "omega", "x", "y", "theta")]
            w.writerow(row + ([images[k]] if images else []))


def _odometry_list(odometry: str | Path | Sequence[Any]) -> tuple[list[Any], list[str] | None]:
    if isinstance(odometry, (str, Path)):
        return read_odometry_csv(odometry)
    return list(odometry), None


# --- sources ------------------------------------------------------------------------------------

class ImageFolderSource:
    """Images of a folder paired with odometry rows (module docstring).

    Args:
        folder: the image folder.
        odometry: an odometry CSV path (default ``folder/odometry.csv``) or a sequence of
            odometry readings.
    """

    def __init__(self, folder: str | Path, odometry: str | Path | Sequence[Any] | None = None
                 ) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise VisionInputError(f"image folder {str(self.folder)!r} does not exist")
        self.odometry, names = _odometry_list(
            odometry if odometry is not None else self.folder / "odometry.csv")
        if names is not None:
            self.files = [self.folder / n for n in names]
            for f in self.files:
                if not f.is_file():
                    raise VisionInputError(f"image {str(f)!r} named in the odometry CSV is missing")
        else:
            self.files = sorted(f for f in self.folder.iterdir()
                                if f.suffix.lower() in IMAGE_SUFFIXES)
            if len(self.files) != len(self.odometry):
                raise VisionInputError(
                    f"image folder {str(self.folder)!r} has {len(self.files)} images but the "
                    f"odometry has {len(self.odometry)} rows")

    def __len__(self) -> int:
        return len(self.files)

    def __iter__(self) -> Iterator[SourceFrame]:
        import cv2

        for k, (f, o) in enumerate(zip(self.files, self.odometry, strict=True)):
            bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if bgr is None:
                raise VisionInputError(f"image {str(f)!r} cannot be read")
            yield SourceFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), o, k)


class VideoFileSource:
    """Frames of a video file paired with odometry rows (module docstring). Iteration stops at
    the shorter of the two (a warning is logged when they differ).

    Args:
        path: the video file.
        odometry: an odometry CSV path or a sequence of odometry readings.
    """

    def __init__(self, path: str | Path, odometry: str | Path | Sequence[Any]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise VisionInputError(f"video file {str(self.path)!r} does not exist")
        self.odometry, _ = _odometry_list(odometry)

    def __iter__(self) -> Iterator[SourceFrame]:
        import cv2

        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise VisionInputError(f"video file {str(self.path)!r} cannot be opened")
        k = 0
        try:
            for o in self.odometry:
                ok, bgr = cap.read()
                if not ok:
                    break
                yield SourceFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), o, k)
                k += 1
        finally:
            cap.release()
        if k != len(self.odometry):
            logger.warning("video %s has %d frames, odometry %d rows; used %d", self.path, k,
                           len(self.odometry), k)


class SimulatedCameraSource:
    """A simulated camera riding a rover (module docstring).

    Args:
        camera: a ``robots.camera.Camera``.
        client_id: the PyBullet client holding the scene.
        rover: a ``robots.kinematic_rover.KinematicRover`` or ``robots.rover.Rover`` (anything
            with ``command(v, u)``, ``step()``, ``odometry``, ``true_pose()``, ``body_pose()``
            and ``time``).
        n_frames: frames to deliver.
        command: ``(v, u)`` (m/s, 1/m) held throughout, or a function ``t -> (v, u)``.
        physics_dt: the rover's step in s (default ``rover.dt``, else 1/240).
    """

    def __init__(self, camera: Any, client_id: int, rover: Any, n_frames: int,
                 command: tuple[float, float] | Callable[[float], tuple[float, float]] = (1.0, 0.0),
                 physics_dt: float | None = None) -> None:
        if int(n_frames) < 1:
            raise VisionInputError(f"n_frames must be >= 1, got {n_frames!r}")
        self.camera, self.client_id, self.rover = camera, int(client_id), rover
        self.n_frames = int(n_frames)
        self.command = command
        dt = physics_dt if physics_dt is not None else getattr(rover, "dt", 1.0 / 240.0)
        rate = float(camera.config.rate_hz)
        self.steps_per_frame = max(1, round(1.0 / (rate * float(dt))))

    def __iter__(self) -> Iterator[SourceFrame]:
        rover = self.rover
        for k in range(self.n_frames):
            if k > 0:
                for _ in range(self.steps_per_frame):
                    cmd = self.command(rover.time) if callable(self.command) else self.command
                    rover.command(*cmd)
                    rover.step()
            frame = self.camera.render(self.client_id, rover.body_pose(), rover.time)
            yield SourceFrame(frame.rgb, rover.odometry, k, rover.true_pose())
