"""Remembered landmarks of a real rover's run as a CSV file (``replay --landmarks FILE``).

A replay of real footage needs the landmarks the rover remembers, in the odometry's frame (the
frame the bag's ``nav_msgs/Odometry`` or odometry CSV poses are in: usually the robot's start
pose). A world file carries them (``--world``), but also a start, a goal and a plan that a
replay does not use; this file carries only the landmarks::

    id,x,y,radius
    pole,9.0,0.0,0.15
    b,4.2,-1.1,0.2

``id`` (letters, digits, ``-`` and ``_``, unique), ``x`` and ``y`` (m) are required; ``radius``
(m, the trunk's, default 0: a point) is optional. Blank lines and lines starting with ``#``
are skipped. A bad file gives one line naming the file, the row and the column
(:class:`~trials.recording.footage.FootageError`).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

from trials.recording.footage import FootageError, read_csv_rows

#: limits of a landmarks file: its size in bytes and its number of landmarks
MAX_LANDMARKS_FILE_BYTES = 1_000_000
MAX_LANDMARKS = 10_000
#: largest coordinate magnitude (m) and radius (m)
MAX_COORDINATE_M = 1e6
MAX_RADIUS_M = 5.0
_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


def read_landmarks_csv(path: str | os.PathLike) -> dict[str, tuple[float, float, float]]:
    """The landmarks of a landmarks file: id -> (x, y, radius), in the file's order.

    Raises:
        FootageError: naming the file, the row and the column of a bad value.
        FileNotFoundError: no such file.
    """
    p = Path(path)
    rows = [(n, r) for n, r in read_csv_rows(p, "landmarks", MAX_LANDMARKS_FILE_BYTES)
            if not r[0].lstrip().startswith("#")]
    if not rows:
        raise FootageError(f"{p}: empty; need a header row (id,x,y[,radius]) and a landmark")
    header = [c.strip() for c in rows[0][1]]
    missing = [c for c in ("id", "x", "y") if c not in header]
    if missing:
        raise FootageError(f"{p}: row {rows[0][0]}: the header lacks the column(s) "
                           f"{', '.join(missing)} (have: {', '.join(header) or 'none'})")
    unknown = [c for c in header if c not in ("id", "x", "y", "radius")]
    if unknown:
        raise FootageError(f"{p}: row {rows[0][0]}: unknown column(s) {', '.join(unknown)} "
                           "(allowed: id, x, y, radius)")
    if len(set(header)) != len(header):
        raise FootageError(f"{p}: row {rows[0][0]}: a column appears twice")
    if len(rows) < 2:
        raise FootageError(f"{p}: no landmark after the header")
    if len(rows) - 1 > MAX_LANDMARKS:
        raise FootageError(f"{p}: {len(rows) - 1} landmarks; at most {MAX_LANDMARKS}")
    col = {c: i for i, c in enumerate(header)}
    out: dict[str, tuple[float, float, float]] = {}
    for n, r in rows[1:]:
        if len(r) != len(header):
            raise FootageError(f"{p}: row {n}: {len(r)} fields, the header has {len(header)}")
        ident = r[col["id"]].strip()
        if not _ID.fullmatch(ident):
            raise FootageError(f"{p}: row {n}: id: {ident[:40]!r} is not 1-64 letters, digits, "
                               "- or _")
        if ident == "leader":
            raise FootageError(f"{p}: row {n}: id: 'leader' is reserved for the leader percept")
        if ident in out:
            raise FootageError(f"{p}: row {n}: id: {ident!r} appears twice")
        vals = []
        for name in ("x", "y", "radius"):
            if name not in col:
                vals.append(0.0)
                continue
            text = r[col[name]].strip()
            try:
                v = float(text)
            except ValueError:
                raise FootageError(f"{p}: row {n}: {name}: not a number: {text[:40]!r}") from None
            limit = MAX_RADIUS_M if name == "radius" else MAX_COORDINATE_M
            if not math.isfinite(v) or abs(v) > limit or (name == "radius" and v < 0):
                where = "in [0, 5] m" if name == "radius" else "within 1e6 m"
                raise FootageError(f"{p}: row {n}: {name}: {text[:40]!r} is not a finite "
                                   f"number {where}")
            vals.append(v)
        out[ident] = (vals[0], vals[1], vals[2])
    return out
