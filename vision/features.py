"""Keypoints: a FAST, AGAST or ORB detector and FREAK descriptors (``cv2.xfeatures2d.FREAK``).

:class:`FeatureExtractor` creates its OpenCV detector and its FREAK extractor once, in its
constructor, and reuses them for every frame. Detection spreads the keypoints over the image with
a grid (at most ``per_cell`` per cell, strongest first) and skips places already covered by
tracks (a boolean occupancy mask). FREAK is computed only for the points passed to
:meth:`FeatureExtractor.describe` (the newly detected ones); points too close to the border for
the FREAK pattern get no descriptor.

Descriptors are 64-byte (512-bit) binary strings compared by Hamming distance
(:func:`hamming`).
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from vision.errors import VisionConfigError

DetectorName = Literal["fast", "agast", "orb"]
DESCRIPTOR_BYTES = 64

# popcount of every byte value (a constant, read-only table).
_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1)
_POPCOUNT = _POPCOUNT.astype(np.int32)
_POPCOUNT.flags.writeable = False


_RESPONSE = attrgetter("response")


def _as_keys(pts: NDArray[np.float32]) -> NDArray[np.int64]:
    """One int64 per float32 point ``(u, v)`` (its two bit patterns), for exact matching."""
    return np.ascontiguousarray(pts, np.float32).view(np.int64).ravel()


def hamming(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> NDArray[np.int32]:
    """Row-wise Hamming distances (bits) of two equally shaped ``(N, 64)`` descriptor arrays."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=-1)


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of the keypoint detector and of FREAK.

    Attributes:
        detector: ``"fast"`` (default), ``"agast"`` or ``"orb"``.
        threshold: corner threshold (FAST/AGAST intensity difference; ORB's FAST threshold).
        grid: ``(columns, rows)`` of the spreading grid.
        per_cell: most keypoints kept per grid cell per detection.
        min_distance_px: new keypoints keep at least about this distance from existing tracks.
        border_px: no keypoints closer than this to the image border.
        freak_pattern_scale: FREAK ``patternScale`` (smaller keeps points nearer the border).
        fill_cells_to: when the tracker has room for fewer new points than there are
            candidates, the grid cells holding fewer than this many points (live tracks and
            the candidates chosen before) are served first, the emptiest first; the rest of
            the room goes to the strongest corners anywhere. 0 serves the strongest corners
            alone, which lets one textured part of the scene take every track while another
            keeps none.
    """

    detector: DetectorName = "fast"
    threshold: int = 12
    grid: tuple[int, int] = (8, 6)
    per_cell: int = 6
    min_distance_px: float = 6.0
    border_px: int = 6
    freak_pattern_scale: float = 11.0
    fill_cells_to: int = 2

    def __post_init__(self) -> None:
        if self.detector not in ("fast", "agast", "orb"):
            raise VisionConfigError(
                f"detector must be 'fast', 'agast' or 'orb', got {self.detector!r}")
        if not 1 <= int(self.threshold) <= 255:
            raise VisionConfigError(f"threshold must be in [1, 255], got {self.threshold!r}")
        if len(self.grid) != 2 or min(self.grid) < 1:
            raise VisionConfigError(f"grid must be two integers >= 1, got {self.grid!r}")
        if self.per_cell < 1:
            raise VisionConfigError(f"per_cell must be >= 1, got {self.per_cell!r}")
        if not (isinstance(self.fill_cells_to, int) and self.fill_cells_to >= 0):
            raise VisionConfigError(
                f"fill_cells_to must be an integer >= 0, got {self.fill_cells_to!r}")
        if not self.min_distance_px >= 1.0:
            raise VisionConfigError(
                f"min_distance_px must be >= 1, got {self.min_distance_px!r}")
        if self.border_px < 0:
            raise VisionConfigError(f"border_px must be >= 0, got {self.border_px!r}")
        if not self.freak_pattern_scale > 0.0:
            raise VisionConfigError(
                f"freak_pattern_scale must be > 0, got {self.freak_pattern_scale!r}")


class FeatureExtractor:
    """Detector and FREAK extractor, created once and reused (see the module docstring)."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        import cv2  # imported here so that `import vision` does no OpenCV work

        self.config = config if config is not None else DetectorConfig()
        c = self.config
        if c.detector == "fast":
            self._detector = cv2.FastFeatureDetector_create(int(c.threshold), True)
        elif c.detector == "agast":
            # OpenCV 4 has AGAST in the main module, OpenCV 5 in xfeatures2d.
            agast = (getattr(cv2, "AgastFeatureDetector_create", None)
                     or cv2.xfeatures2d.AgastFeatureDetector_create)
            self._detector = agast(int(c.threshold), True)
        else:
            self._detector = cv2.ORB_create(nfeatures=1000, nlevels=1, edgeThreshold=c.border_px,
                                            fastThreshold=int(c.threshold))
        self._freak = cv2.xfeatures2d.FREAK_create(True, True, float(c.freak_pattern_scale), 4)
        self._cv2 = cv2
        self._keypoint = cv2.KeyPoint

    def occupancy(self, shape: tuple[int, int], occupied: NDArray[np.float32] | None
                  ) -> NDArray[np.bool_]:
        """Grid of ``min_distance_px`` cells (rows, columns), True within about one cell of the
        ``occupied`` points ``(K, 2)``."""
        h, w = shape
        cell = float(self.config.min_distance_px)
        gw, gh = int(w // cell) + 2, int(h // cell) + 2
        occ = np.zeros((gh, gw), bool)
        if occupied is not None and len(occupied):
            oc = np.minimum(np.maximum((occupied / cell).astype(np.int64), 0),
                            [gw - 1, gh - 1])  # (np.clip)
            occ[oc[:, 1], oc[:, 0]] = True
            dil = occ.copy()
            dil[1:] |= occ[:-1]
            dil[:-1] |= occ[1:]
            dil[:, 1:] |= dil[:, :-1].copy()
            dil[:, :-1] |= dil[:, 1:].copy()
            occ = dil
        return occ

    def mask(self, shape: tuple[int, int], blocked: NDArray[np.bool_]) -> NDArray[np.uint8]:
        """Detection mask (255 = detect) of an image of ``shape`` from a cell grid ``blocked``."""
        cell = int(self.config.min_distance_px)
        free = (~blocked).astype(np.uint8) * 255
        up = np.repeat(np.repeat(free, cell, axis=0), cell, axis=1)
        return np.ascontiguousarray(up[: shape[0], : shape[1]])

    def raw(self, gray: NDArray[np.uint8], mask: NDArray[np.uint8] | None = None
            ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Every keypoint ``(M, 2)`` (``u, v`` px) inside the border (and where ``mask`` is
        non-zero) and its response."""
        kps = self._detector.detect(gray, mask)
        if not kps:
            return np.empty((0, 2), np.float32), np.empty(0, np.float32)
        h, w = gray.shape
        b = self.config.border_px
        pts = self._cv2.KeyPoint_convert(kps).astype(np.float32).reshape(-1, 2)
        resp = np.fromiter(map(_RESPONSE, kps), np.float32, len(kps))
        keep = (pts[:, 0] >= b) & (pts[:, 0] <= w - 1 - b) & (pts[:, 1] >= b) & (
            pts[:, 1] <= h - 1 - b)
        return pts[keep], resp[keep]

    def candidates(self, gray: NDArray[np.uint8], occupied: NDArray[np.float32] | None,
                   raw: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
                   occupancy: NDArray[np.bool_] | None = None
                   ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Keypoints ``(M, 2)`` and responses, strongest first: the :meth:`raw` ones (or those
        given) at least about ``min_distance_px`` from the ``occupied`` points ``(K, 2)``
        (existing tracks; None for none) and from each other. ``occupancy``: their
        :meth:`occupancy` grid, when the caller has it already."""
        occ = self.occupancy(gray.shape, occupied) if occupancy is None else occupancy
        if raw is None:
            raw = self.raw(gray, self.mask(gray.shape, occ) if occ.any() else None)
        pts, resp = raw
        if not len(pts):
            return np.empty((0, 2), np.float32), np.empty(0, np.float32)
        cell = float(self.config.min_distance_px)
        gw = occ.shape[1]
        pc = (pts / cell).astype(np.int64)
        free = ~occ[pc[:, 1], pc[:, 0]]
        pts, resp, pc = pts[free], resp[free], pc[free]
        if not len(pts):
            return np.empty((0, 2), np.float32), np.empty(0, np.float32)
        # Non-maximum suppression among the candidates at the same cell size.
        order = np.argsort(-resp, kind="stable")
        pts, resp, pc = pts[order], resp[order], pc[order]
        _, first = np.unique(pc[:, 1] * gw + pc[:, 0], return_index=True)
        first = np.sort(first)
        return pts[first], resp[first]

    def _cells(self, pts: NDArray[np.float32], shape: tuple[int, int]) -> NDArray[np.int64]:
        """The spreading grid's cell of each point ``(M, 2)``."""
        h, w = shape
        gx, gy = self.config.grid
        return (np.minimum(np.maximum((pts[:, 1] * gy / h).astype(np.int64), 0), gy - 1) * gx
                + np.minimum(np.maximum((pts[:, 0] * gx / w).astype(np.int64), 0), gx - 1))

    def spread(self, pts: NDArray[np.float32], resp: NDArray[np.float32], shape: tuple[int, int],
               max_points: int, live: NDArray[np.float32] | None = None) -> NDArray[np.int64]:
        """Indices of up to ``max_points`` of the candidates, at most ``per_cell`` per cell of
        the spreading grid: first, in the cells that hold fewer than ``fill_cells_to`` points
        (the ``live`` track positions ``(K, 2)`` and the candidates chosen before), the
        emptiest cells first and the strongest candidate first among equals; then the
        strongest candidates anywhere."""
        if max_points <= 0 or not len(pts):
            return np.empty(0, np.int64)
        gx, gy = self.config.grid
        cid = self._cells(pts, shape)
        order = np.lexsort((-resp, cid))
        cid_s = cid[order]
        starts = np.searchsorted(cid_s, cid_s, side="left")
        rank = np.arange(len(cid_s)) - starts
        keep = rank < self.config.per_cell
        chosen = order[keep]
        to = self.config.fill_cells_to
        if to == 0:
            return chosen[np.argsort(-resp[chosen], kind="stable")][:max_points]
        held = np.zeros(gx * gy, np.int64)
        if live is not None and len(live):
            held = np.bincount(self._cells(np.asarray(live, np.float32), shape),
                               minlength=gx * gy)
        # a candidate's place in the queue: the points its cell holds before it, counted up
        # to fill_cells_to (all candidates of the cells that are full enough queue as equals)
        fill = np.minimum(held[cid_s[keep]] + rank[keep], to)
        return chosen[np.lexsort((-resp[chosen], fill))][:max_points]

    def detect(self, gray: NDArray[np.uint8], occupied: NDArray[np.float32] | None,
               max_points: int) -> NDArray[np.float32]:
        """Up to ``max_points`` new keypoints ``(M, 2)``: :meth:`candidates` thinned by
        :meth:`spread`."""
        pts, resp = self.candidates(gray, occupied)
        return pts[self.spread(pts, resp, gray.shape, max_points, occupied)]

    def describe(self, gray: NDArray[np.uint8], pts: NDArray[np.float32]
                 ) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """FREAK descriptors ``(M, 64)`` of the points ``(M, 2)`` and a mask of the points that got
        one (points near the border do not; their rows are zero)."""
        m = len(pts)
        desc = np.zeros((m, DESCRIPTOR_BYTES), np.uint8)
        ok = np.zeros(m, bool)
        if m == 0:
            return desc, ok
        pts = np.ascontiguousarray(pts, np.float32).reshape(-1, 2)
        kps = self._cv2.KeyPoint_convert(pts, 7.0, 0.0, 0, 0)  # size 7 px, angle -1
        out_kps, d = self._freak.compute(gray, kps)
        if d is None or not len(out_kps):
            return desc, ok
        # FREAK drops the keypoints too near the border for its pattern and keeps the others
        # in order, positions unchanged: the survivors are the points whose position it
        # returned (a point's fate depends on its position alone, so equal points share it).
        out = self._cv2.KeyPoint_convert(out_kps).reshape(-1, 2)
        kept = set(_as_keys(out).tolist())  # (np.isin, without its sorting)
        ok = np.fromiter((k in kept for k in _as_keys(pts).tolist()), bool, m)
        if int(ok.sum()) != len(d):  # not so after all: number the keypoints to tell
            kps = [self._keypoint(float(x), float(y), 7.0, -1.0, 0.0, 0, i)
                   for i, (x, y) in enumerate(pts)]
            out_kps, d = self._freak.compute(gray, kps)
            ok = np.zeros(m, bool)
            ok[np.array([k.class_id for k in out_kps], dtype=np.int64)] = True
        desc[ok] = d
        return desc, ok
