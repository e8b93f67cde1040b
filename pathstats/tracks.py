"""Trajectories and their CSV format: one row per sample, columns ``id, t, x, y``.

``id`` is any label (a bat, a vehicle), ``t`` the time in s, ``x`` and ``y`` the position in m
(the paper's frame: ``x`` along the corridor in the direction of flight, ``y`` toward the woods).
Rows of one id must have strictly increasing ``t``; ids may interleave. Extra columns are
ignored. Errors name the file, the row (1-based, the header is row 1) and the field.

A track lasts at most :data:`MAX_TRACK_S` (3600 s): pairs are compared on a 131.5 Hz grid over
the time two tracks share (:func:`pathstats.pairs.find_pairs`), so a longer one, or times in
ns (ROS stamps), is refused naming the file, the id and its rows (:func:`check_duration`)
instead of exhausting memory.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.files import atomic_write_text

COLUMNS = ("id", "t", "x", "y")
#: the longest track (s): 473,400 frames of the 131.5 Hz pair grid
MAX_TRACK_S = 3600.0
#: the largest coordinate of a track (m), the limit of a world file's numbers
MAX_COORD_M = 1e5


class TrackError(ValueError):
    """A trajectory file or array that cannot be used; the message names where and why."""


@dataclass(frozen=True)
class Track:
    """One trajectory: times ``t`` (n,) in s and positions ``xy`` (n, 2) in m."""

    id: str
    t: np.ndarray
    xy: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, float).reshape(-1)
        xy = np.asarray(self.xy, float).reshape(-1, 2)
        if len(t) != len(xy):
            raise TrackError(f"track {self.id!r}: {len(t)} times for {len(xy)} positions")
        if len(t) == 0:
            raise TrackError(f"track {self.id!r}: no samples")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
            raise TrackError(f"track {self.id!r}: t, x and y must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise TrackError(f"track {self.id!r}: time not increasing at sample {k} "
                             f"(t = {t[k]:g} after {t[k - 1]:g})")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)

    @property
    def emergence(self) -> float:
        """The first time the trajectory is seen (the paper's emergence time)."""
        return float(self.t[0])

    def __len__(self) -> int:
        return len(self.t)


def check_duration(track: Track, where: str = "") -> None:
    """Raise :class:`TrackError` when ``track`` lasts longer than :data:`MAX_TRACK_S`
    (``where``: the file and rows, for the message)."""
    span = float(track.t[-1] - track.t[0])
    if span > MAX_TRACK_S:
        raise TrackError(f"{where}track {track.id!r} lasts {span:g} s (t {track.t[0]:g} to "
                         f"{track.t[-1]:g}), longer than the {MAX_TRACK_S:g} s limit of a "
                         "trajectory; t must be in seconds (ROS stamps in ns: divide by 1e9)")


def read_tracks(path: str | Path) -> list[Track]:
    """The trajectories of a CSV file, in order of first appearance of their ids.

    Raises:
        TrackError: naming the file, row and field (missing column, empty or non-numeric or
            NaN value, time not increasing within an id), or the file, id and rows of a track
            longer than :data:`MAX_TRACK_S`.
    """
    path = Path(path)
    try:
        # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name
        handle = path.open(newline="", encoding="utf-8-sig")
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such trajectory file") from None
    rows: dict[str, list[tuple[float, float, float]]] = {}
    last_t: dict[str, tuple[float, int]] = {}
    first_row: dict[str, int] = {}
    try:
        with handle:
            reader = csv.DictReader(handle)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise TrackError(f"{path}: row 1: missing column(s) {', '.join(missing)} "
                                 f"(need {', '.join(COLUMNS)})")
            twice = sorted({c for c in COLUMNS if header.count(c) > 1})
            if twice:
                raise TrackError(f"{path}: row 1: column(s) {', '.join(twice)} given twice")
            reader.fieldnames = header
            for row_no, row in enumerate(reader, start=2):
                tid = (row.get("id") or "").strip()
                if not tid:
                    raise TrackError(f"{path}: row {row_no}: field 'id' is empty")
                values = []
                for name in ("t", "x", "y"):
                    raw = (row.get(name) or "").strip()
                    try:
                        v = float(raw)
                    except ValueError:
                        raise TrackError(f"{path}: row {row_no}: field {name!r} is not a number "
                                         f"({raw!r})") from None
                    if not math.isfinite(v):
                        raise TrackError(f"{path}: row {row_no}: field {name!r} is {raw} "
                                         "(must be finite)")
                    if name != "t" and abs(v) > MAX_COORD_M:
                        raise TrackError(f"{path}: row {row_no}: field {name!r} is {raw} "
                                         f"(must be within ±{MAX_COORD_M:g} m)")
                    values.append(v)
                t = values[0]
                if tid in last_t and t <= last_t[tid][0]:
                    raise TrackError(f"{path}: row {row_no}: field 't' = {t:g} of id {tid!r} "
                                     f"is not after row {last_t[tid][1]} (t = {last_t[tid][0]:g}); "
                                     "time must increase within an id")
                last_t[tid] = (t, row_no)
                first_row.setdefault(tid, row_no)
                rows.setdefault(tid, []).append((t, values[1], values[2]))
    except UnicodeDecodeError:
        raise TrackError(f"{path}: not UTF-8 text") from None
    except csv.Error as exc:
        raise TrackError(f"{path}: row {reader.line_num}: not CSV ({exc})") from None
    if not rows:
        raise TrackError(f"{path}: no data rows")
    out = []
    for tid, samples in rows.items():
        a = np.asarray(samples, float)
        track = Track(tid, a[:, 0], a[:, 1:3])
        check_duration(track, f"{path}: rows {first_row[tid]}-{last_t[tid][1]}: ")
        out.append(track)
    return out


def tracks_to_csv(tracks: Iterable[Track]) -> str:
    """The CSV text of ``tracks`` (header ``id,t,x,y``; 6 decimals: micrometres, microseconds)."""
    lines = [",".join(COLUMNS)]
    for tr in tracks:
        lines += [f"{tr.id},{t:.6f},{x:.6f},{y:.6f}" for t, (x, y) in zip(tr.t, tr.xy,
                                                                           strict=True)]
    return "\n".join(lines) + "\n"


def write_tracks(path: str | Path, tracks: Sequence[Track]) -> Path:
    """Write ``tracks`` as CSV to ``path`` atomically."""
    return atomic_write_text(path, tracks_to_csv(tracks))
