"""FREAK re-association of lost tracks (the tracker's step 4, :mod:`vision.tracks`).

- :func:`nearest`: the keypoint nearest to each lost track's predicted position;
- :func:`gated`: which new points lie inside a lost track's search radius;
- :func:`match_lost`: mutual best FREAK matches among the gated pairs;
- :func:`verify`: the Lucas-Kanade confirmation of each match from the frame where the lost
  track was last seen.

OpenCV's Python binding of ``calcOpticalFlowPyrLK`` takes images, not prebuilt pyramids, and
builds both pyramids on every call, which costs more than tracking a handful of points. The
matches of one detection were last seen in up to ``lost_frames`` different frames; rather than
one pair of calls per such frame over whole images, :func:`verify` by default cuts a tile
around each match out of its old frame and the same tile out of the current one, lays the tiles
side by side in two mosaics (origins on multiples of ``2**levels`` px, so every pyramid level
samples the tiles as it samples the frames) and makes one forward and one backward call for
all of them. Within ``margin_px`` of its points a tile's pyramid is the frame's; further out
it sees its neighbours or the mosaic's border instead of the frame, which the coarsest levels'
windows may reach: results can differ from whole-frame calls in the last bits, which the
confirmation's thresholds absorb.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vision.features import DESCRIPTOR_BYTES, hamming


def nearest(pts: NDArray[np.float32], query: NDArray[np.float32], reach: float
            ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """For each ``query`` point, the index in ``pts`` of the nearest point within ``reach`` in
    ``u`` (the first of equally near ones, as an argmin over all of ``pts`` would pick) and its
    squared distance; -1 and infinity where none is. Within any distance ``<= reach`` the
    answer is the nearest point overall. Only the pairs within ``reach`` in ``u`` are compared
    (the points sorted by ``u``, each query's range found by bisection)."""
    nq = len(query)
    best = np.full(nq, -1, np.int64)
    dmin = np.full(nq, np.inf)
    order = np.argsort(pts[:, 0], kind="stable")
    u = pts[order, 0]
    lo = np.searchsorted(u, query[:, 0] - reach, side="left")
    hi = np.searchsorted(u, query[:, 0] + reach, side="right")
    n = hi - lo
    if not n.sum():
        return best, dmin
    q = np.repeat(np.arange(nq), n)  # the query of each pair, grouped by query
    first = np.cumsum(n) - n
    j = order[np.arange(len(q)) - np.repeat(first - lo, n)]  # the point of each pair
    d2 = (np.square(query[q, 0].astype(np.float64) - pts[j, 0])
          + np.square(query[q, 1].astype(np.float64) - pts[j, 1]))
    has = n > 0
    starts = first[has]
    gmin = np.minimum.reduceat(d2, starts)
    at_min = d2 == np.repeat(gmin, n[has])
    gbest = np.minimum.reduceat(np.where(at_min, j, len(pts)), starts)
    best[has], dmin[has] = gbest, gmin
    return best, dmin


def gated(pts: NDArray[np.float32], pred: NDArray[np.float32], radius: NDArray[np.float32]
          ) -> NDArray[np.bool_]:
    """(len(pts), len(pred)): point i lies within ``radius[j]`` of prediction j."""
    dx = pts[:, None, 0] - pred[None, :, 0]
    dy = pts[:, None, 1] - pred[None, :, 1]
    return dx * dx + dy * dy <= (radius ** 2)[None, :]


def match_lost(near: NDArray[np.bool_], desc: NDArray[np.uint8], lost_desc: NDArray[np.uint8],
               max_hamming: int) -> NDArray[np.int64]:
    """Row of the lost track each new point continues, or -1: the mutual best Hamming distance
    (at most ``max_hamming``) among the pairs ``near`` (new points x lost tracks) allows."""
    i, j = np.nonzero(near)
    rows = np.full(near.shape[0], -1, np.int64)
    if not len(i):
        return rows
    ham = hamming(desc[i], lost_desc[j]).astype(np.float64)
    # Mutual best among the gated pairs (Lucas-Kanade confirms the match afterwards).
    big = 8.0 * DESCRIPTOR_BYTES + 1.0
    table = np.full(near.shape, big)
    table[i, j] = ham
    good = ((ham <= max_hamming) & (ham == table.min(axis=1)[i])
            & (ham == table.min(axis=0)[j]))
    # Ties: keep one pair per new point and per lost track.
    i, j = i[good], j[good]
    _, first_i = np.unique(i, return_index=True)
    i, j = i[first_i], j[first_i]
    _, first_j = np.unique(j, return_index=True)
    rows[i[first_j]] = j[first_j]
    return rows


def _boxes(a: NDArray[np.float32], b: NDArray[np.float32], margin: int, align: int,
           shape: tuple[int, int], min_size: int) -> NDArray[np.int64]:
    """(N, 4) tiles ``x0, y0, x1, y1`` (px, ``x1, y1`` exclusive) around each pair of points
    ``a[i], b[i]``: their bounding box grown by ``margin``, the origin rounded down to a
    multiple of ``align``, at least ``min_size`` wide and high where the frame allows, clipped
    to the frame of ``shape``."""
    h, w = shape
    lo = np.floor(np.minimum(a, b)).astype(np.int64) - margin
    hi = np.ceil(np.maximum(a, b)).astype(np.int64) + margin + 1
    lo = (np.maximum(lo, 0) // align) * align
    hi = np.minimum(np.maximum(hi, lo + min_size), [w, h])
    return np.concatenate([lo, hi], axis=1)


def _mosaics(boxes: NDArray[np.int64], sources: list[NDArray[np.uint8]],
             gray: NDArray[np.uint8], align: int
             ) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.int64]]:
    """Two mosaics of the tiles ``boxes``, side by side: tile i cut from ``sources[i]`` and the
    same tile cut from ``gray``; each tile's column in the mosaics starts on a multiple of
    ``align``. Returns both and each tile's shift (mosaic position minus frame position)."""
    widths = boxes[:, 2] - boxes[:, 0]
    slots = -(-widths // align) * align
    x = np.cumsum(slots) - slots
    height = int((boxes[:, 3] - boxes[:, 1]).max())
    old = np.zeros((height, int(slots.sum())), np.uint8)
    new = np.zeros_like(old)
    for k, (x0, y0, x1, y1) in enumerate(boxes.tolist()):
        xk = int(x[k])
        old[: y1 - y0, xk: xk + x1 - x0] = sources[k][y0:y1, x0:x1]
        new[: y1 - y0, xk: xk + x1 - x0] = gray[y0:y1, x0:x1]
    shift = np.stack([x - boxes[:, 0], -boxes[:, 1]], axis=1)
    return old, new, shift


def verify(cv2: Any, frames: Mapping[int, NDArray[np.uint8]], gray: NDArray[np.uint8],
           seen: NDArray[np.int64], p_old: NDArray[np.float32], start: NDArray[np.float32],
           radius: NDArray[np.float32], lk_refine: dict, lk: dict, fb_max_px: float,
           margin_px: int) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
    """Lucas-Kanade confirmation of matches: track ``i`` was last seen in frame ``seen[i]``
    (``frames``) at ``p_old[i]`` and matched to the keypoint ``start[i]`` of ``gray``. Forward
    from the old frame, started at the keypoint (``lk_refine``, one pyramid level), it must
    land within ``radius[i]`` of the keypoint; then an honest pyramidal pass back (``lk``),
    without an initial guess, must return within ``fb_max_px`` of ``p_old``. The backward
    pass only for the tracks whose forward pass landed. ``margin_px > 0``: one call each way
    over mosaics of tiles (the module docstring); ``0``: one pair of calls per old frame over
    whole frames. Returns the confirmed mask and the refined positions."""
    p1 = start.copy()
    ok = np.zeros(len(seen), bool)
    have = np.array([int(f) in frames for f in seen], bool)
    idx = np.nonzero(have)[0]
    if not len(idx):
        return ok, p1
    if margin_px <= 0:
        for f in np.unique(seen[idx]):
            grp = idx[seen[idx] == f]
            old = frames[int(f)]
            landed, q1 = _forward(cv2, old, gray, p_old[grp], start[grp], radius[grp],
                                  lk_refine)
            p1[grp] = q1
            if landed.any():
                ok[grp[landed]] = _backward(cv2, gray, old, q1[landed], p_old[grp[landed]],
                                            lk, fb_max_px)
        return ok, p1
    shape = gray.shape
    sources = [frames[int(f)] for f in seen[idx]]
    # Forward, one level: a tile around the old position and the keypoint.
    boxes = _boxes(p_old[idx], start[idx], margin_px // 4 + 8, 1, shape, 1)
    old, new, shift = _mosaics(boxes, sources, gray, 1)
    s = shift.astype(np.float32)
    landed, q1 = _forward(cv2, old, new, p_old[idx] + s, start[idx] + s, radius[idx], lk_refine)
    q1 -= s
    p1[idx] = q1
    if not landed.any():
        return ok, p1
    # Backward, every level: tiles aligned to the coarsest level's pixels.
    keep = idx[landed]
    align = 2 ** int(lk.get("maxLevel", 0))
    win = int(lk["winSize"][0])
    boxes = _boxes(q1[landed], p_old[keep], margin_px, align, shape, align * (win + 1))
    kept_sources = [src for src, m in zip(sources, landed, strict=True) if m]
    old, new, shift = _mosaics(boxes, kept_sources, gray, align)
    s = shift.astype(np.float32)
    ok[keep] = _backward(cv2, new, old, q1[landed] + s, p_old[keep] + s, lk, fb_max_px)
    return ok, p1


def _forward(cv2: Any, old: NDArray[np.uint8], new: NDArray[np.uint8],
             p_old: NDArray[np.float32], start: NDArray[np.float32],
             radius: NDArray[np.float32], lk: dict
             ) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
    q1, st, _ = cv2.calcOpticalFlowPyrLK(old, new, p_old.reshape(-1, 1, 2),
                                         start.reshape(-1, 1, 2).copy(),
                                         flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
    q1 = q1.reshape(-1, 2)
    landed = (st.ravel() == 1) & (np.linalg.norm(q1 - start, axis=1) <= radius)
    return landed, q1


def _backward(cv2: Any, new: NDArray[np.uint8], old: NDArray[np.uint8],
              q1: NDArray[np.float32], p_old: NDArray[np.float32], lk: dict,
              fb_max_px: float) -> NDArray[np.bool_]:
    q2, st, _ = cv2.calcOpticalFlowPyrLK(new, old, np.ascontiguousarray(q1).reshape(-1, 1, 2),
                                         None, **lk)
    fb = np.linalg.norm(q2.reshape(-1, 2) - p_old, axis=1)
    return (st.ravel() == 1) & (fb < fb_max_px)
