"""Feature tracks: pyramidal Lucas-Kanade with a forward-backward check, re-detection and FREAK
re-association.

:class:`Tracker` keeps every live track in numpy arrays (:class:`TrackTable`): an id, the pixel
history of the last ``history`` frames (row ``-1`` is the current frame, NaN where the track was
not observed), the age and the FREAK descriptor taken when the feature was detected.

One :meth:`Tracker.update` per frame:

1. Lucas-Kanade (``cv2.calcOpticalFlowPyrLK``) tracks every live point from the previous frame,
   then back again (:mod:`vision.flow`); a track survives only if both passes converge, it
   stays inside the image, and the forward-backward error is below ``fb_max_px``.
2. Tracks older than ``max_age`` frames are retired (LK drift grows with age).
3. When fewer than ``min_tracks`` remain, or a track was retired, or every ``redetect_every``
   frames while below ``max_tracks``, new keypoints are detected away from the live tracks,
   together with the keypoint nearest to each lost track's predicted position; FREAK describes
   them all when one lies within a lost track's search radius, else the fresh points kept
   (once the matches are known). Revived tracks (step 4) come first, then fresh tracks up to
   ``max_tracks`` (with ``reserve_for_lost`` they leave room for the lost tracks still
   waiting, unless that would keep the count below ``min_tracks``).
4. With ``lost_frames > 0`` (8 by default; ``0`` turns it off: docs/benchmarks.md, "FREAK
   re-association off: an option"), a new keypoint whose descriptor matches (Hamming distance
   <= ``max_hamming``, mutual best) a track lost in the last ``lost_frames`` frames (after at
   least ``reassoc_min_age`` frames observed) near where that track was predicted to be
   continues that track (same id, history with a gap) once Lucas-Kanade from the frame where
   the track was last seen (the tracker keeps the last ``lost_frames`` frames), started at the
   keypoint, confirms it and refines its position; the others start new tracks. The
   confirmation runs on tiles of the frames, all matches in one pair of calls
   (:mod:`vision.reassociation`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contract.checks import check_int
from vision.errors import VisionConfigError
from vision.features import DESCRIPTOR_BYTES, DetectorConfig, FeatureExtractor
from vision.flow import forward_backward
from vision.reassociation import gated, match_lost, nearest, verify

logger = logging.getLogger(__name__)

# A grid cell's 8 neighbours and itself, as (dx, dy).
_NEIGHBOURS = np.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], np.int64)


def shifted(a: NDArray, new: float) -> NDArray:
    """A new array: ``a`` moved one column back along its axis 1 (axis 0 when 1-D), the first
    column dropped and ``new`` in the last (``np.roll`` then the last column set, without the
    roll's generality)."""
    out = np.empty_like(a)
    if a.ndim == 1:
        out[:-1] = a[1:]
        out[-1] = new
    else:
        out[:, :-1] = a[:, 1:]
        out[:, -1] = new
    return out


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of the tracker (see the module docstring).

    Attributes:
        max_tracks: cap on live tracks.
        min_tracks: re-detect whenever fewer are alive.
        redetect_every: also top up every this many frames while below ``max_tracks``.
        history: frames of pixel history kept per track. It must span the loom fit window
            (``vision.loom.LoomConfig.fit_window_s``), else the fits are cut to the history
            and the estimator warns once: 24 frames hold every frame of the default 0.27 s
            below 88.9 Hz (``floor(fit_window_s * rate) + 1`` frames).
        max_age: tracks observed in more frames than this are retired.
        win_px: Lucas-Kanade window (odd, px).
        levels: pyramid levels above the base image.
        lk_iterations: Lucas-Kanade iteration cap per level.
        fb_max_px: largest forward-backward error of a surviving track (px).
        lost_frames: how long a lost track stays available for re-association (frames); 0
            re-associates nothing, and FREAK is then not computed at all.
        reassoc_radius_px: search radius around a lost track's predicted position (px), plus
            1 px for each frame it has been lost.
        max_hamming: largest FREAK Hamming distance (of 512 bits) of a re-association.
        verify_radius_px: Lucas-Kanade from the frame where the lost track was last seen must
            land this close to the matched keypoint (px), plus 0.5 px per frame lost.
            Tracking back must return within ``fb_max_px`` of the old position.
        reserve_for_lost: fresh tracks leave room under ``max_tracks`` for the lost tracks
            still waiting for re-association (the tracker then stays near ``min_tracks`` and
            re-detects almost every frame); False (the default) fills up to ``max_tracks``, and
            the waiting tracks are re-associated into the room that frees.
        verify_margin_px: the Lucas-Kanade confirmation of re-associations runs on tiles of
            the frames with this margin around the points, all in one pair of calls
            (:mod:`vision.reassociation`); 0 runs it on whole frames, one pair of calls per
            frame in which the matched tracks were last seen.
        reassoc_min_age: a lost track is kept for re-association only if it was observed in
            at least this many frames (one lost right after its detection has no motion to
            continue; on the default corridor such tracks are a third of the lost ones and
            came back a third as often as the others).
        detector: keypoint detector and FREAK settings.
    """

    max_tracks: int = 180
    min_tracks: int = 120
    redetect_every: int = 3
    history: int = 24
    max_age: int = 240
    win_px: int = 9
    levels: int = 3
    lk_iterations: int = 15
    fb_max_px: float = 0.5
    smooth_sigma_px: float = 0.0
    lost_frames: int = 8
    reassoc_radius_px: float = 3.0
    max_hamming: int = 80
    verify_radius_px: float = 2.0
    reserve_for_lost: bool = False
    verify_margin_px: int = 48
    reassoc_min_age: int = 2
    detector: DetectorConfig = DetectorConfig()

    def __post_init__(self) -> None:
        if not 1 <= self.min_tracks <= self.max_tracks:
            raise VisionConfigError(
                f"need 1 <= min_tracks <= max_tracks, got {self.min_tracks}, {self.max_tracks}")
        if self.history < 3:
            raise VisionConfigError(f"history must be >= 3 frames, got {self.history!r}")
        if self.max_age < 2:
            raise VisionConfigError(f"max_age must be >= 2, got {self.max_age!r}")
        if self.win_px < 3 or self.win_px % 2 == 0:
            raise VisionConfigError(f"win_px must be an odd integer >= 3, got {self.win_px!r}")
        if not 0 <= self.levels <= 6:
            raise VisionConfigError(f"levels must be in [0, 6], got {self.levels!r}")
        if self.lk_iterations < 1:
            raise VisionConfigError(f"lk_iterations must be >= 1, got {self.lk_iterations!r}")
        if not self.fb_max_px > 0.0:
            raise VisionConfigError(f"fb_max_px must be > 0, got {self.fb_max_px!r}")
        if self.redetect_every < 1 or self.lost_frames < 0:
            raise VisionConfigError("redetect_every must be >= 1 and lost_frames >= 0")
        if not 0 <= self.max_hamming <= 8 * DESCRIPTOR_BYTES:
            raise VisionConfigError(f"max_hamming must be in [0, 512], got {self.max_hamming!r}")
        check_int("verify_margin_px", self.verify_margin_px, error=VisionConfigError, ge=0)
        check_int("reassoc_min_age", self.reassoc_min_age, error=VisionConfigError, ge=1)
        if not isinstance(self.reserve_for_lost, bool):
            raise VisionConfigError(
                f"reserve_for_lost must be True or False, got {self.reserve_for_lost!r}")


@dataclass(frozen=True, eq=False)
class TrackTable:
    """Live tracks after a frame; every array has one row per track.

    Attributes:
        ids: (N,) int64 track ids (unique over the tracker's life).
        history: (N, H, 2) float32 pixel positions ``(u, v)``; ``history[:, -1]`` is the current
            frame, NaN where the track was not observed.
        age: (N,) int32 frames in which the track was observed.
        reassociated: (N,) bool, True for tracks continued by FREAK matching in this frame.
        times: (H,) float64 frame times aligned with ``history``'s second axis (NaN before the
            first frame).
    """

    ids: NDArray[np.int64]
    history: NDArray[np.float32]
    age: NDArray[np.int32]
    reassociated: NDArray[np.bool_]
    times: NDArray[np.float64]

    @property
    def points(self) -> NDArray[np.float32]:
        """(N, 2) current pixel positions."""
        return self.history[:, -1]

    def __len__(self) -> int:
        return len(self.ids)


class Tracker:
    """Lucas-Kanade tracker with FREAK re-association (see the module docstring)."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        import cv2

        self.config = config if config is not None else TrackerConfig()
        c = self.config
        self._cv2 = cv2
        self._features = FeatureExtractor(c.detector)
        self._lk = dict(winSize=(c.win_px, c.win_px), maxLevel=c.levels,
                        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                  c.lk_iterations, 0.03))
        # Re-association starts from a matched keypoint a few px away: one pyramid level does.
        self._lk_refine = dict(self._lk, maxLevel=0)
        self.reset()

    def reset(self) -> None:
        """Forget every track and the previous frame."""
        h = self.config.history
        self._prev: NDArray[np.uint8] | None = None
        self._next_id = 0
        self._frame = 0
        self._since_detect = 0
        self._ids = np.empty(0, np.int64)
        self._hist = np.empty((0, h, 2), np.float32)
        self._age = np.empty(0, np.int32)
        self._desc = np.empty((0, DESCRIPTOR_BYTES), np.uint8)
        self._has_desc = np.empty(0, bool)
        self._reassoc = np.empty(0, bool)
        self._times = np.full(h, np.nan)
        self._frames: dict[int, NDArray[np.uint8]] = {}  # recent frames, for re-association
        # Lost tracks kept for re-association.
        self._lost_ids = np.empty(0, np.int64)
        self._lost_hist = np.empty((0, h, 2), np.float32)
        self._lost_age = np.empty(0, np.int32)
        self._lost_desc = np.empty((0, DESCRIPTOR_BYTES), np.uint8)
        self._lost_frame = np.empty(0, np.int64)
        self._lost_vel = np.empty((0, 2), np.float32)

    @property
    def table(self) -> TrackTable:
        """The live tracks (copies)."""
        return TrackTable(self._ids.copy(), self._hist.copy(), self._age.copy(),
                          self._reassoc.copy(), self._times.copy())

    def update(self, gray: NDArray[np.uint8], t: float,
               exclude: NDArray[np.bool_] | None = None) -> TrackTable:
        """Track into a new grayscale frame taken at time ``t``; detect where ``exclude`` (an
        optional boolean image) is False. Returns the live tracks."""
        c = self.config
        if c.smooth_sigma_px > 0.0:
            gray = self._cv2.GaussianBlur(gray, (0, 0), c.smooth_sigma_px)
        self._times = shifted(self._times, t)
        self._hist = shifted(self._hist, np.nan)
        self._lost_hist = shifted(self._lost_hist, np.nan)
        self._reassoc = np.zeros(len(self._ids), bool)
        retired = False
        if self._prev is not None and len(self._ids):
            p1, ok, inside = forward_backward(self._cv2, self._prev, gray, self._hist[:, -2],
                                              self._lk, c.fb_max_px)
            self._hist[ok, -1] = p1[ok]
            self._age[ok] += 1
            # Tracks that left the image will not come back: no re-association for them.
            self._lose(~ok, buffer=~ok & inside)
            old = self._age > c.max_age
            if old.any():
                retired = True
                self._keep(~old)
        self._expire_lost()
        self._since_detect += 1
        n = len(self._ids)
        if n < c.min_tracks or retired or (
                n < c.max_tracks and self._since_detect >= c.redetect_every):
            self._detect(gray, exclude)
        self._prev = gray.copy()
        if self.config.lost_frames > 0:
            self._frames[self._frame] = self._prev
            for f in [f for f in self._frames if f < self._frame - self.config.lost_frames]:
                del self._frames[f]
        self._frame += 1
        return self.table

    # --- internals ----------------------------------------------------------------------------

    def _keep(self, mask: NDArray[np.bool_]) -> None:
        rows = np.flatnonzero(mask)  # (found once for the six arrays)
        self._ids, self._hist, self._age = self._ids[rows], self._hist[rows], self._age[rows]
        self._desc, self._has_desc = self._desc[rows], self._has_desc[rows]
        self._reassoc = self._reassoc[rows]

    def _lose(self, lost: NDArray[np.bool_], buffer: NDArray[np.bool_]) -> None:
        """Drop the ``lost`` tracks; those in ``buffer`` with a descriptor are kept for
        re-association."""
        cand = np.flatnonzero(buffer & self._has_desc & (self._age >= self.config.reassoc_min_age))
        n_cand = len(cand)
        if n_cand and self.config.lost_frames > 0:
            prev = self._hist[cand, -2]
            prev2 = self._hist[cand, -3]
            vel = np.where(np.isnan(prev2), 0.0, prev - prev2).astype(np.float32)
            self._lost_ids = np.concatenate([self._lost_ids, self._ids[cand]])
            self._lost_hist = np.concatenate([self._lost_hist, self._hist[cand]])
            self._lost_age = np.concatenate([self._lost_age, self._age[cand]])
            self._lost_desc = np.concatenate([self._lost_desc, self._desc[cand]])
            self._lost_frame = np.concatenate([self._lost_frame, np.full(n_cand, self._frame - 1)])
            self._lost_vel = np.concatenate([self._lost_vel, vel])
        self._keep(~lost)

    def _expire_lost(self) -> None:
        keep = np.flatnonzero(self._frame - self._lost_frame <= self.config.lost_frames)
        if len(keep) < len(self._lost_frame):
            self._lost_ids, self._lost_hist = self._lost_ids[keep], self._lost_hist[keep]
            self._lost_age, self._lost_desc = self._lost_age[keep], self._lost_desc[keep]
            self._lost_frame, self._lost_vel = self._lost_frame[keep], self._lost_vel[keep]

    def _detect(self, gray: NDArray[np.uint8], exclude: NDArray[np.bool_] | None) -> None:
        c = self.config
        self._since_detect = 0
        room = c.max_tracks - len(self._ids)
        if room <= 0:
            return
        pending = len(self._lost_ids)
        feats = self._features
        live = self._hist[:, -1] if len(self._ids) else None
        occ = feats.occupancy(gray.shape, live)
        blocked = occ.copy()
        if pending:
            # Where the lost tracks are expected (computed once: the lost arrays do not change
            # until the new tracks are stored at the end).
            pred_all, gap_all = self._predicted(np.arange(pending))
            # Keep the places where lost tracks are expected open for detection: the cell of
            # each prediction and its 8 neighbours.
            cell = float(feats.config.min_distance_px)
            pc = (pred_all / cell).astype(np.int64)
            q = np.minimum(np.maximum(pc[:, None, :] + _NEIGHBOURS[None], 0),
                           [blocked.shape[1] - 1, blocked.shape[0] - 1])  # (np.clip)
            blocked[q[..., 1], q[..., 0]] = False
        mask = feats.mask(gray.shape, blocked)
        if exclude is not None:
            mask[exclude] = 0
        raw, raw_resp = feats.raw(gray, mask)
        cand, resp = feats.candidates(gray, live, (raw, raw_resp), occ)
        # Fresh candidates spread over the grid, plus every raw keypoint near a lost track's
        # predicted position (the spreading and spacing rules would hide some of those).
        fresh_pts = cand[feats.spread(cand, resp, gray.shape, room, live)]
        if pending and len(raw):
            # The raw keypoint nearest to each lost track's predicted position, if close.
            pred, gap = pred_all, gap_all
            reach = c.reassoc_radius_px + float(gap.max())
            lo, hi = pred.min(axis=0) - reach, pred.max(axis=0) + reach
            in_box = (raw >= lo) & (raw <= hi)
            box = in_box[:, 0] & in_box[:, 1]
            sub = raw[box]
            if len(sub):
                # Nearest raw keypoint to each prediction, the first of equally near ones (as
                # an argmin picks: keypoints sit on whole pixels, so ties are common); kept if
                # within the search radius (only the pairs within reach in u are compared).
                best, d2 = nearest(sub, pred, reach)
                close = d2 <= (c.reassoc_radius_px + gap) ** 2
                near = sub[np.unique(best[close])]
                fresh_pts = np.concatenate([fresh_pts, near]) if len(near) else fresh_pts
        if not len(fresh_pts):
            return
        pts = fresh_pts
        desc = np.zeros((len(pts), DESCRIPTOR_BYTES), np.uint8)
        has = np.zeros(len(pts), bool)
        described = np.zeros(len(pts), bool)
        rows = np.full(len(pts), -1, np.int64)
        if pending and c.lost_frames > 0:
            # FREAK first when a point could continue a lost track (lies inside a search
            # radius): FREAK describes each point on its own, so describing all of them now
            # (one call, two thirds of them gated) gives the descriptors of those kept later.
            in_gate = self._gated(pts, pred_all, gap_all)
            if in_gate.any():
                desc, has = self._features.describe(gray, pts)
                described[:] = True
                near = in_gate & has[:, None]
                rows = match_lost(near, desc, self._lost_desc, c.max_hamming)
        matched = rows >= 0
        if matched.any():
            # Confirm and refine each match with Lucas-Kanade from the frame where the lost
            # track was last seen, starting at the matched keypoint; a failed or distant
            # refinement means a different corner, which starts a new track instead.
            pts = pts.copy()
            idx = np.nonzero(matched)[0]
            ok, p1 = self._verify(gray, rows[idx], pts[idx], gap_all[rows[idx]])
            pts[idx[ok]] = p1[ok]
            rows[idx[~ok]] = -1
            matched = rows >= 0
        # Budget: revived tracks first; with reserve_for_lost, fresh ones leave room for the
        # tracks still pending re-association, unless that would keep the tracker below
        # min_tracks.
        revived = matched & (np.cumsum(matched) <= room)
        n_rev = int(revived.sum())
        still_pending = pending - n_rev if c.reserve_for_lost else 0
        fresh_cap = max(room - n_rev - still_pending, c.min_tracks - len(self._ids) - n_rev, 0)
        fresh_cap = min(fresh_cap, room - n_rev)
        fresh = ~matched & (np.cumsum(~matched) <= fresh_cap)
        keep = revived | fresh
        if c.lost_frames > 0:  # else the descriptors would never be compared
            todo = keep & ~described
            if todo.any():
                desc[todo], has[todo] = self._features.describe(gray, pts[todo])
        pts, desc, has, rows = pts[keep], desc[keep], has[keep], rows[keep]
        matched = rows >= 0
        m = len(pts)
        if m == 0:
            return
        new_ids = np.full(m, -1, np.int64)
        hist = np.full((m, c.history, 2), np.nan, np.float32)
        age = np.ones(m, np.int32)
        if matched.any():
            r = rows[matched]
            new_ids[matched] = self._lost_ids[r]
            hist[matched] = self._lost_hist[r]
            age[matched] = self._lost_age[r] + 1
            drop = np.ones(len(self._lost_ids), bool)
            drop[r] = False
            self._lost_ids, self._lost_hist = self._lost_ids[drop], self._lost_hist[drop]
            self._lost_age, self._lost_desc = self._lost_age[drop], self._lost_desc[drop]
            self._lost_frame, self._lost_vel = self._lost_frame[drop], self._lost_vel[drop]
        hist[:, -1] = pts
        fresh = ~matched
        new_ids[fresh] = np.arange(self._next_id, self._next_id + int(fresh.sum()))
        self._next_id += int(fresh.sum())
        self._ids = np.concatenate([self._ids, new_ids])
        self._hist = np.concatenate([self._hist, hist])
        self._age = np.concatenate([self._age, age])
        self._desc = np.concatenate([self._desc, desc])
        self._has_desc = np.concatenate([self._has_desc, has])
        self._reassoc = np.concatenate([self._reassoc, matched])

    def _verify(self, gray: NDArray[np.uint8], r: NDArray[np.int64], start: NDArray[np.float32],
                gap: NDArray[np.float32]) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
        """Lucas-Kanade confirmation of lost tracks ``r`` matched to keypoints ``start`` after
        ``gap`` frames lost (:func:`vision.reassociation.verify`): the confirmed mask and the
        refined positions."""
        c = self.config
        p_old = self._lost_hist[r, np.maximum(c.history - 1 - gap.astype(np.int64), 0)]
        p_old = np.where(np.isnan(p_old), np.float32(0.0), p_old)
        return verify(self._cv2, self._frames, gray, self._lost_frame[r], p_old, start,
                      c.verify_radius_px + 0.5 * gap, self._lk_refine, self._lk, c.fb_max_px,
                      c.verify_margin_px)

    def _predicted(self, rows: NDArray[np.int64]) -> tuple[NDArray[np.float32],
                                                           NDArray[np.float32]]:
        """Predicted current positions of lost tracks ``rows`` (constant image velocity) and
        the frames since each was last seen."""
        gap = self._frame - self._lost_frame[rows]  # >= 1
        idx = np.maximum(self.config.history - 1 - gap, 0)
        last = np.nan_to_num(self._lost_hist[rows, idx])
        gap = gap.astype(np.float32)
        return last + self._lost_vel[rows] * gap[:, None], gap

    def _gated(self, pts: NDArray[np.float32], pred: NDArray[np.float32],
               gap: NDArray[np.float32]) -> NDArray[np.bool_]:
        """(len(pts), len(pred)): point i lies within lost track j's search radius."""
        return gated(pts, pred, self.config.reassoc_radius_px + gap)
