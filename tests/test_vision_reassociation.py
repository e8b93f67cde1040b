"""Re-association's fast paths (vision.reassociation) against plain references, and the
tracker's budget with and without room left for lost tracks."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.features import DESCRIPTOR_BYTES
from vision.reassociation import gated, match_lost, nearest, verify
from vision.tracks import Tracker, TrackerConfig
from vision.voting import LazyRegionVotes, vote_regions


def _textured(seed: int, shape: tuple[int, int] = (240, 320), pad: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.integers(0, 256, ((shape[0] + pad) // 4, (shape[1] + pad) // 4),
                                  np.uint8), (shape[1] + pad, shape[0] + pad),
                     interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(img, (5, 5), 0).astype(np.float32)


def _view(img: np.ndarray, dx: float, dy: float, shape: tuple[int, int] = (240, 320)
          ) -> np.ndarray:
    """The 320x240 window of ``img`` with its content moved by ``(dx, dy)`` px."""
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    out = cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), flags=cv2.INTER_CUBIC)
    return np.clip(out[20:20 + shape[0], 20:20 + shape[1]], 0, 255).astype(np.uint8)


@given(st.integers(0, 10_000), st.integers(1, 80), st.integers(1, 20),
       st.floats(0.5, 15.0))
@settings(max_examples=60, deadline=None)
def test_nearest_is_the_argmin_within_reach(seed: int, m: int, nq: int, reach: float) -> None:
    """Whole-pixel points (ties common) against queries: wherever the nearest point overall is
    within ``reach``, the same index (the first of equal ones) and distance as a brute-force
    argmin; elsewhere nothing within reach is reported."""
    rng = np.random.default_rng(seed)
    pts = rng.integers(0, 30, (m, 2)).astype(np.float32)
    q = (rng.integers(0, 30, (nq, 2)) + rng.choice([0.0, 0.5, 0.3], (nq, 2))).astype(np.float32)
    best, d2 = nearest(pts, q, reach)
    ref_d2 = ((q[:, None, :].astype(np.float64) - pts[None]) ** 2).sum(-1)
    ref = ref_d2.argmin(axis=1)
    ref_min = ref_d2[np.arange(nq), ref]
    inside = ref_min <= reach ** 2
    np.testing.assert_array_equal(best[inside], ref[inside])
    np.testing.assert_array_equal(d2[inside], ref_min[inside])
    assert np.all(d2[~inside] > reach ** 2)


def test_verify_on_tiles_agrees_with_whole_frames() -> None:
    """Lost tracks last seen 1 to 4 frames back, matched to whole-pixel keypoints near their
    true positions: the tiled confirmation confirms the same tracks as whole-frame calls, at
    positions within 0.02 px of theirs and within 0.1 px of the true motion (2.3, -1.2) px per
    frame; a wrong match (a keypoint 6 px off) is rejected by both."""
    base = _textured(5)
    step = np.array([2.3, -1.2], np.float32)
    frames = {k: _view(base, *(step * k)) for k in range(5)}
    gray = frames.pop(4)
    rng = np.random.default_rng(2)
    seen = rng.integers(0, 4, 24)
    p_old = rng.uniform([40, 40], [280, 200], (24, 2)).astype(np.float32)
    truth = p_old + step * (4 - seen)[:, None]
    start = np.round(truth).astype(np.float32)
    start[-1] += (6.0, 0.0)  # not the same corner
    radius = (2.0 + 0.5 * (4 - seen)).astype(np.float32)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 15, 0.03)
    lk = dict(winSize=(11, 11), maxLevel=3, criteria=crit)
    refine = dict(lk, maxLevel=0)
    ok0, p0 = verify(cv2, frames, gray, seen, p_old, start, radius, refine, lk, 0.5, 0)
    ok1, p1 = verify(cv2, frames, gray, seen, p_old, start, radius, refine, lk, 0.5, 48)
    np.testing.assert_array_equal(ok1, ok0)
    assert ok0[:-1].mean() > 0.9 and not ok0[-1]
    both = ok0 & ok1
    assert np.abs(p1[both] - p0[both]).max() < 0.02
    assert np.abs(p1[both] - truth[both]).max() < 0.1


def test_fresh_tracks_fill_to_the_cap_unless_room_is_reserved() -> None:
    """After an occlusion loses tracks, re-detection fills the tracker up to ``max_tracks``
    by default; with ``reserve_for_lost`` it leaves room for the lost tracks still waiting."""
    base = _textured(7)
    counts = {}
    for reserve in (False, True):
        tr = Tracker(TrackerConfig(max_tracks=150, min_tracks=100, reserve_for_lost=reserve))
        for k in range(3):
            tr.update(_view(base, 0.4 * k, 0.0), k / 30)
        occluded = _view(base, 1.2, 0.0)
        occluded[:, 60:240] = 0
        tr.update(occluded, 3 / 30)
        tab = tr.update(occluded, 4 / 30)
        counts[reserve] = (len(tab), len(tr._lost_ids))
    assert counts[False][0] == 150
    waiting = counts[True][1]
    assert waiting > 0 and counts[True][0] <= max(150 - waiting, 100)


def test_lazy_region_votes_are_the_votes() -> None:
    rng = np.random.default_rng(3)
    u, lam = rng.uniform(0, 320, 90), rng.normal(0.8, 0.3, 90)
    lazy = LazyRegionVotes(u, lam, 320, 8)
    ref = vote_regions(u, lam, 320, 8)
    assert len(lazy) == 8
    for a, b in zip(lazy, ref, strict=True):
        assert (a.loom, a.support, a.valid, a.winner) == (b.loom, b.support, b.valid, b.winner)
        np.testing.assert_array_equal(a.members, b.members)


def test_new_tracker_settings_are_checked() -> None:
    import pytest

    from vision.errors import VisionConfigError

    for bad, field in ((dict(verify_margin_px=-1), "verify_margin_px"),
                       (dict(reassoc_min_age=0), "reassoc_min_age"),
                       (dict(reserve_for_lost="yes"), "reserve_for_lost")):
        with pytest.raises(VisionConfigError, match=field):
            TrackerConfig(**bad)


def test_nearest_and_gated_include_their_reach() -> None:
    """A point exactly ``reach`` away (either side in u, or 3-4-5 off) is within reach; the
    gate of radius 5 holds the point (3, 4) from the origin and that of 4.99 does not."""
    pts = np.array([[5.0, 0.0], [-1.0, 10.0]], np.float32)
    best, d2 = nearest(pts, np.array([[2.0, 0.0], [2.0, 10.0]], np.float32), 3.0)
    assert best.tolist() == [0, 1] and d2.tolist() == [9.0, 9.0]
    best, d2 = nearest(np.array([[3.0, 4.0]], np.float32), np.zeros((1, 2), np.float32), 5.0)
    assert best.tolist() == [0] and d2.tolist() == [25.0]
    assert gated(np.array([[3.0, 4.0]], np.float32), np.zeros((1, 2), np.float32),
                 np.array([5.0], np.float32)).tolist() == [[True]]
    assert gated(np.array([[3.0, 4.0]], np.float32), np.zeros((1, 2), np.float32),
                 np.array([4.99], np.float32)).tolist() == [[False]]


def _descriptor(bits: range) -> np.ndarray:
    """A FREAK-sized descriptor with exactly ``bits`` set."""
    d = np.zeros(8 * DESCRIPTOR_BYTES, np.uint8)
    d[list(bits)] = 1
    return np.packbits(d)


def test_match_lost_keeps_mutual_best_pairs_up_to_max_hamming() -> None:
    """Hamming distances by construction: new0-lost0 10, new1-lost0 5, new0-lost1 50,
    new1-lost1 45. new0's best is lost0, but lost0's best is new1: only new1 -> lost0 is
    mutual, and new0 continues nothing (lost1's best is new1, taken). A single pair at
    exactly max_hamming matches; one bit more does not."""
    lost = np.stack([_descriptor(range(0)), _descriptor(range(100, 140))])
    new = np.stack([_descriptor(range(10)), _descriptor(range(5))])
    near = np.ones((2, 2), bool)
    assert match_lost(near, new, lost, 80).tolist() == [-1, 0]
    one_new, one_lost = new[:1], lost[:1]  # distance 10
    assert match_lost(np.ones((1, 1), bool), one_new, one_lost, 10).tolist() == [0]
    assert match_lost(np.ones((1, 1), bool), one_new, one_lost, 9).tolist() == [-1]
    # a pair outside the gate is never compared
    assert match_lost(np.zeros((1, 1), bool), one_new, one_lost, 80).tolist() == [-1]


class _FakeLK:
    """A stand-in for cv2 whose Lucas-Kanade lands forward exactly on the keypoint given as
    the initial guess and returns backward ``back_off`` px beside the old position."""

    OPTFLOW_USE_INITIAL_FLOW = 4

    def __init__(self, back_off: np.ndarray, p_old: np.ndarray) -> None:
        self.back_off, self.p_old = back_off, p_old

    def calcOpticalFlowPyrLK(self, prev, nxt, pts, guess, **kw):  # noqa: N802 - cv2's name
        n = len(pts)
        if guess is not None:  # forward, from the old frame, started at the keypoint
            out = guess.reshape(-1, 2)
        else:  # backward, from the current frame, to near the old position
            out = self.p_old + self.back_off
        return out.reshape(-1, 1, 2).astype(np.float32), np.ones((n, 1), np.uint8), None


def test_verify_rejects_a_match_whose_backward_pass_misses_by_fb_max() -> None:
    """With the forward pass landing, the confirmation is the forward-backward check: tracking
    back must come within fb_max_px (0.5) of where the track was: 0.3 px off passes, 0.7 px
    off does not (a cv2 stand-in sets the errors; whole frames, margin 0)."""
    p_old = np.array([[50.0, 60.0], [80.0, 90.0]], np.float32)
    start = p_old + np.float32(2.0)
    fake = _FakeLK(np.array([[0.3, 0.0], [0.0, 0.7]], np.float32), p_old)
    frame = np.zeros((120, 160), np.uint8)
    ok, p1 = verify(fake, {0: frame}, frame, np.zeros(2, np.int64), p_old, start,
                    np.full(2, 2.0, np.float32), {}, {}, 0.5, 0)
    assert ok.tolist() == [True, False]
    np.testing.assert_array_equal(p1, start)
