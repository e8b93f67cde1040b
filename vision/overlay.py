"""Debug overlay in the style of the paper's Fig. 12a-c: one RGB image per frame.

:func:`draw_overlay` takes the camera image and the estimator's :class:`~vision.estimator.
VisionFrame` (``estimator.last``) and returns an RGB uint8 image ``scale`` times the camera size
plus two chart strips below it:

- on the image (Fig. 12a/b): every track's keypoint, its flow vector over the last
  ``flow_frames`` frames coloured by its loom (turbo colour map over ``[0, loom_display_max]``;
  tracks that do not vote are grey), the remembered landmarks' labels at their predicted bearing
  (``id τ`` in green when valid, red with the reason's first word when not, supporting tracks
  ringed) and the leader's box with ``α`` and ``r_x``;
- strip 1 (Fig. 12c): the voted ("binned") loom of each vertical image region as a bar under
  its region;
- strip 2: the histogram of all voting tracks' loom values, the winning bins highlighted.

A recorder can call it per frame (``draw_overlay(frame.image, estimator.last)``); it never
raises on an empty frame.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vision.errors import VisionInputError

if TYPE_CHECKING:  # pragma: no cover
    from vision.estimator import VisionFrame
    from vision.view import CameraView

_GREY = (150, 150, 150)
_GREEN = (40, 220, 60)
_RED = (235, 50, 40)
_WHITE = (255, 255, 255)
_ORANGE = (255, 150, 0)


@functools.cache
def _turbo() -> NDArray[np.uint8]:
    """OpenCV's turbo map as a read-only RGB table (256, 3), made on first use."""
    import cv2

    bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(-1, 1), cv2.COLORMAP_TURBO)
    table = bgr.reshape(-1, 3)[:, ::-1].copy()
    table.flags.writeable = False
    return table


def loom_colours(loom: NDArray[np.float64], loom_max: float) -> NDArray[np.uint8]:
    """RGB colours (N, 3) of loom values on the turbo map over ``[0, loom_max]`` (OpenCV's
    ``COLORMAP_TURBO``, looked up in a table made once)."""
    if len(loom) == 0:
        return np.empty((0, 3), np.uint8)
    level = np.clip(np.asarray(loom, float) / loom_max, 0.0, 1.0) * 255.0
    return _turbo()[level.astype(np.uint8)]


def draw_overlay(image: NDArray[np.uint8], result: VisionFrame | None, view: CameraView,
                 scale: int = 2, flow_frames: int = 8, loom_display_max: float = 2.0,
                 chart_height: int = 90) -> NDArray[np.uint8]:
    """The overlay image (module docstring) of ``image`` with the estimator's ``result``."""
    import cv2

    from vision.loom import TrackStatus

    if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
        raise VisionInputError("overlay image must be an HxW or HxWx3 numpy array")
    if scale < 1 or flow_frames < 1 or not loom_display_max > 0 or chart_height < 20:
        raise VisionInputError("overlay scale, flow_frames, loom_display_max, chart_height "
                               "must be positive (chart_height >= 20)")
    img = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
    img = np.ascontiguousarray(img[:, :, :3]).astype(np.uint8)
    h, w = img.shape[:2]
    canvas = np.empty((h * scale + 2 * chart_height, w * scale, 3), np.uint8)
    cv2.resize(img, (w * scale, h * scale), dst=canvas[: h * scale],
               interpolation=cv2.INTER_NEAREST)
    canvas[h * scale:] = 0
    font = cv2.FONT_HERSHEY_SIMPLEX
    if result is None:
        cv2.putText(canvas, "no estimate", (8, 20), font, 0.5, _WHITE, 1, cv2.LINE_AA)
        return canvas
    tl = result.tracks
    hist = result.history

    # Tracks: every pixel position, colour and radius at once (rounded half to even, as
    # Python's round), then one line and one dot per track in track order.
    def pixels(p: NDArray) -> list[tuple[int, int]]:
        q = np.rint(np.where(np.isfinite(p), p, 0.0).astype(np.float64) * scale)
        return list(map(tuple, q.astype(np.int64).tolist()))

    n = len(tl.ids)
    colours = np.where(tl.voting[:, None], loom_colours(tl.loom, loom_display_max)
                       if n else np.empty((0, 3), np.uint8), np.array(_GREY, np.uint8))
    k = min(flow_frames, hist.shape[1] - 1)
    old = hist[:n, -1 - k]
    has_old = np.all(np.isfinite(old), axis=1).tolist()
    radii = np.where(tl.status == int(TrackStatus.INCONSISTENT), 1, 2).tolist()
    line, circle, aa = cv2.line, cv2.circle, cv2.LINE_AA
    points = pixels(tl.points)
    for cur, prev, flow, col, radius in zip(points, pixels(old), has_old,
                                            map(tuple, colours.tolist()), radii, strict=True):
        if flow:
            line(canvas, prev, cur, col, 1, aa)
        circle(canvas, cur, radius, col, -1, aa)
    # Landmarks.
    shown = [lv for lv in result.landmarks if lv.in_view and lv.vote is not None]
    columns = view.bearing_to_column(np.array([lv.predicted_bearing for lv in shown], float))
    for lv, u in zip(shown, columns.tolist(), strict=True):
        lp = result.percept.landmarks.get(lv.id)
        if not math.isfinite(u):
            continue
        x = int(round(u * scale))
        ok = lp is not None and lp.valid
        col = _GREEN if ok else _RED
        cv2.line(canvas, (x, 0), (x, 10), col, 2)
        for i in np.nonzero(lv.members)[0].tolist():
            cv2.circle(canvas, points[i], 4, col, 1, cv2.LINE_AA)
        if lp is None:
            continue
        text = f"{lv.id} {lp.time_to_transit:.2f}s" if ok else f"{lv.id} {lp.reason.split()[0]}"
        cv2.putText(canvas, text, (max(0, x - 20), 22), font, 0.38, col, 1, cv2.LINE_AA)
    # Leader.
    if result.leader_blob is not None:
        x, y, bw, bh = result.leader_blob.bbox
        cv2.rectangle(canvas, (x * scale, y * scale), ((x + bw) * scale, (y + bh) * scale),
                      _ORANGE, 1)
        ld = result.percept.leader
        if ld is not None:
            text = (f"alpha {math.degrees(ld.alpha):.1f}deg r_x {ld.r_x:.2f}m" if ld.valid
                    else ld.reason)
            cv2.putText(canvas, text, (x * scale, max(12, y * scale - 4)), font, 0.4, _ORANGE,
                        1, cv2.LINE_AA)
    # Strip 1: voted loom per region (Fig. 12c).
    y0 = h * scale
    base = y0 + chart_height - 14
    n_reg = len(result.regions)
    rw = w * scale / max(n_reg, 1)
    region_colours = loom_colours(np.array([v.loom for v in result.regions], float),
                                  loom_display_max).tolist()
    for k, vote in enumerate(result.regions):
        x0, x1 = int(k * rw) + 3, int((k + 1) * rw) - 3
        if vote.valid:
            level = min(max(vote.loom / loom_display_max, 0.0), 1.0)
            top = int(base - level * (chart_height - 30))
            col = tuple(region_colours[k])
            cv2.rectangle(canvas, (x0, top), (x1, base), col, -1)
            cv2.putText(canvas, f"{vote.loom:.2f}", (x0, top - 3), font, 0.35, _WHITE, 1,
                        cv2.LINE_AA)
        else:
            cv2.putText(canvas, "-", ((x0 + x1) // 2, base - 4), font, 0.4, _GREY, 1)
    cv2.putText(canvas, "binned loom per region (1/s)", (4, base + 11), font, 0.35, _GREY, 1,
                cv2.LINE_AA)
    # Strip 2: histogram of all voting tracks.
    y1 = y0 + chart_height
    counts = result.overall.counts
    nb = len(counts)
    if nb:
        bw_px = w * scale / nb
        peak = max(int(counts.max()), 1)
        base2 = y1 + chart_height - 14
        win = result.overall.winner
        for b in range(nb):
            if counts[b] == 0:
                continue
            top = int(base2 - counts[b] / peak * (chart_height - 24))
            col = _GREEN if win >= 0 and abs(b - win) <= 1 else _GREY
            cv2.rectangle(canvas, (int(b * bw_px), top), (int((b + 1) * bw_px) - 1, base2), col,
                          -1)
        text = "loom histogram, all tracks"
        if result.overall.valid:
            text += f": winner {result.overall.loom:.2f} 1/s ({result.overall.support} tracks)"
        cv2.putText(canvas, text, (4, base2 + 11), font, 0.35, _GREY, 1, cv2.LINE_AA)
    return canvas
