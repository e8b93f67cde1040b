"""CSV files as spreadsheets save them: a UTF-8 byte-order mark before the header reads as if
it were not there, and bytes that are not UTF-8 get the reader's own error naming the file.

The three CSV readers a user feeds: trajectories (``pathstats.tracks.read_tracks``, ``loomlab
stats``), footage odometry (``trials.recording.footage.read_odometry_csv``, ``loomlab replay
--video``) and the vision package's odometry (``vision.sources.read_odometry_csv``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pathstats.tracks import TrackError, read_tracks
from trials.recording.footage import FootageError
from trials.recording.footage import read_odometry_csv as read_footage_odometry
from vision.errors import VisionInputError
from vision.sources import read_odometry_csv as read_vision_odometry

BOM = "\ufeff"
TRACKS = "id,t,x,y\na,0,0,0\na,1,1,0.5\nb,0.5,0,0.1\nb,1.5,1,0.2\n"
ODOMETRY = "t,v,omega,x,y,theta\n0,1,0,0,0,0\n0.1,1,0.2,0.1,0,0.02\n0.2,1,0.2,0.2,0.0,0.04\n"


def _tracks(path: Path) -> list[tuple[str, list[float]]]:
    return [(tr.id, np.concatenate([tr.t, tr.xy.ravel()]).tolist()) for tr in read_tracks(path)]


def _footage(path: Path) -> list[list[float]]:
    table = read_footage_odometry(path)
    return [table.t.tolist(), *(table.at(float(t))["theta"] for t in table.t)]


def _vision(path: Path) -> list[tuple[float, ...]]:
    rows, _ = read_vision_odometry(path)
    return [(o.t, o.v, o.omega, o.x, o.y, o.theta) for o in rows]


READERS: list[tuple[str, str, Callable[[Path], object], type[Exception]]] = [
    ("tracks", TRACKS, _tracks, TrackError),
    ("footage odometry", ODOMETRY, _footage, FootageError),
    ("vision odometry", ODOMETRY, _vision, VisionInputError),
]


@pytest.mark.parametrize(("name", "text", "read", "error"), READERS, ids=[r[0] for r in READERS])
def test_a_byte_order_mark_reads_as_the_same_file(tmp_path: Path, name: str, text: str,
                                                  read: Callable[[Path], object],
                                                  error: type[Exception]) -> None:
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    plain.write_text(text, encoding="utf-8")
    marked.write_bytes((BOM + text).encode("utf-8"))
    assert marked.read_bytes()[:3] == b"\xef\xbb\xbf"
    assert read(marked) == read(plain)


@pytest.mark.parametrize(("name", "text", "read", "error"), READERS, ids=[r[0] for r in READERS])
def test_bytes_that_are_not_utf8_name_the_file(tmp_path: Path, name: str, text: str,
                                               read: Callable[[Path], object],
                                               error: type[Exception]) -> None:
    bad = tmp_path / "latin1.csv"
    # a header and a row in Latin-1, as an old spreadsheet exports "°" in a column name
    bad.write_bytes(text.replace("t,", "t\xb0,", 1).encode("latin-1"))
    with pytest.raises(error, match="latin1.csv.*not UTF-8"):
        read(bad)
