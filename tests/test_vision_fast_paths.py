"""The vision stage's fast paths give what the plain OpenCV / NumPy calls they replace give."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vision.features import DetectorConfig, FeatureExtractor
from vision.overlay import loom_colours
from vision.tracks import shifted


def _textured(seed: int, shape: tuple[int, int] = (120, 160)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.integers(0, 256, (shape[0] // 4, shape[1] // 4), np.uint8),
                     shape[::-1], interpolation=cv2.INTER_LINEAR)
    return cv2.GaussianBlur(img, (3, 3), 0)


def test_describe_matches_freak_on_numbered_keypoints() -> None:
    """Descriptors and the has-descriptor mask equal FREAK's on keypoints numbered by
    ``class_id`` (the survivors identified by number, not by position), also for points near
    the border (which FREAK drops) and for repeated points."""
    gray = _textured(3)
    fx = FeatureExtractor(DetectorConfig())
    rng = np.random.default_rng(4)
    pts = rng.uniform([0, 0], [159, 119], (60, 2)).round().astype(np.float32)
    pts = np.concatenate([pts, pts[:5], [[1.0, 1.0], [158.0, 60.0]]]).astype(np.float32)
    desc, ok = fx.describe(gray, pts)
    freak = cv2.xfeatures2d.FREAK_create(True, True, float(DetectorConfig().freak_pattern_scale), 4)
    kps = [cv2.KeyPoint(float(x), float(y), 7.0, -1.0, 0.0, 0, i) for i, (x, y) in enumerate(pts)]
    out, ref = freak.compute(gray, kps)
    idx = np.array([k.class_id for k in out], np.int64)
    ref_ok = np.zeros(len(pts), bool)
    ref_ok[idx] = True
    ref_desc = np.zeros_like(desc)
    ref_desc[idx] = ref
    assert 0 < ok.sum() < len(pts)  # some near the border got none
    np.testing.assert_array_equal(ok, ref_ok)
    np.testing.assert_array_equal(desc, ref_desc)


@given(arrays(np.float64, st.integers(0, 40), elements=st.floats(-1.0, 4.0)))
@settings(max_examples=30, deadline=None)
def test_loom_colours_match_apply_color_map(loom: np.ndarray) -> None:
    """The turbo table gives what ``cv2.applyColorMap`` gives on the same levels."""
    got = loom_colours(loom, 2.0)
    assert got.shape == (len(loom), 3)
    if len(loom):
        level = (np.clip(loom / 2.0, 0.0, 1.0) * 255.0).astype(np.uint8).reshape(-1, 1)
        ref = cv2.applyColorMap(level, cv2.COLORMAP_TURBO).reshape(-1, 3)[:, ::-1]
        np.testing.assert_array_equal(got, ref)


@given(st.integers(0, 6), st.integers(1, 9), st.sampled_from([1, 2, 3]), st.floats(-5, 5))
@settings(max_examples=30, deadline=None)
def test_shifted_is_roll_then_set(rows: int, cols: int, ndim: int, new: float) -> None:
    """``shifted`` equals ``np.roll(a, -1, axis)`` (axis 1, or 0 for a 1-D array) with the
    last column set to ``new``: the tracker's (N, H, 2) histories and the (H,) time rows."""
    shape = {1: (cols,), 2: (rows, cols), 3: (rows, cols, 2)}[ndim]
    a = np.arange(float(np.prod(shape))).reshape(shape)
    ref = np.roll(a, -1, axis=0 if ndim == 1 else 1)
    if ndim == 1:
        ref[-1] = new
    else:
        ref[:, -1] = new
    got = shifted(a, new)
    np.testing.assert_array_equal(got, ref)
    assert got is not a


def _ratio_reference(num: np.ndarray, den: np.ndarray, limit: float, den_min: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``vision.geometry._safe_ratio`` without its fast path (every denominator usable)."""
    num, den = np.broadcast_arrays(np.asarray(num, float), np.asarray(den, float))
    ok = np.abs(den) >= den_min
    ratio = np.divide(num, den, out=np.zeros(num.shape), where=ok)
    sign = np.where(num * np.where(den == 0, 1.0, np.sign(den)) < 0, -1.0, 1.0)
    ratio = np.where(ok, np.minimum(np.maximum(ratio, -limit), limit), sign * limit)
    return ratio, ok & (np.abs(ratio) < limit)


@given(st.integers(0, 2**32 - 1), st.integers(0, 30), st.booleans(), st.booleans())
@settings(max_examples=60, deadline=None)
def test_safe_ratio_fast_path_matches_the_general_one(seed: int, n: int, small: bool,
                                                      column: bool) -> None:
    """Where every denominator is usable ``_safe_ratio`` skips the placeholders: the same bits
    (signed zeros included) as the general path, also broadcast, and with tiny or zero
    denominators (then the general path runs)."""
    from vision.geometry import _safe_ratio

    rng = np.random.default_rng(seed)
    num = rng.normal(0.0, 10.0, n) * rng.choice([1.0, 0.0, -0.0, 1e12], n)
    den = rng.normal(0.0, 1.0, (n, 1) if column else n)
    if small and n:
        den.flat[rng.integers(0, den.size)] = rng.choice([0.0, -0.0, 1e-13])
    got, got_ok = _safe_ratio(num, den, 1e6, 1e-12)
    ref, ref_ok = _ratio_reference(num, den, 1e6, 1e-12)
    assert got.shape == ref.shape
    assert got.tobytes() == ref.tobytes()
    np.testing.assert_array_equal(got_ok, ref_ok)


@pytest.mark.parametrize("kind, pitch", [("forward", 0.0), ("forward", 0.2), ("left", 0.1),
                                         ("right", 0.0)])
def test_ray_components_and_offsets_of_match_rays_and_offsets(kind: str, pitch: float) -> None:
    """``CameraView.ray_components`` and ``offsets_of`` (the tracks' line fits use them) give
    the bits of ``rays`` and ``offsets``; the cached field-of-view limits are those of the
    edge rays."""
    from vision.view import CameraView

    view = CameraView(160.0, 158.0, 159.5, 119.5, 320, 240, kind, (0.2, 0.05, 0.15), pitch)
    rng = np.random.default_rng(7)
    pix = rng.uniform(-20.0, 340.0, (40, 9, 2)).astype(np.float32)
    pix[3, 4] = 0.0
    rays = view.rays(pix)
    comps = view.ray_components(pix[..., 0], pix[..., 1])
    for k in range(3):
        assert comps[k].tobytes() == np.ascontiguousarray(rays[..., k]).tobytes()
    for got, ref in zip(view.offsets_of(*comps), view.offsets(rays), strict=True):
        assert got.tobytes() == ref.tobytes()
    edge = view.rays(np.array([[-0.5, view.cy], [view.width - 0.5, view.cy]]))
    assert view.bearing_limits() == tuple(float(e) for e in np.sort(view.bearings(edge)))


def _cluster_reference(bearing: np.ndarray, usable: np.ndarray, predicted: float, reach: float,
                       band: float, sigma: float) -> float:
    """The densest cluster as first written: every difference wrapped on its own."""
    from contract.angles import wrap_angles
    from vision.voting import fast_median

    idx = np.nonzero(usable & (np.abs(wrap_angles(bearing - predicted)) <= reach))[0]
    if len(idx) == 0:
        return predicted
    b = bearing[idx]
    counts = (np.abs(wrap_angles(b[:, None] - b[None, :])) <= band).sum(axis=1)
    d = wrap_angles(b - predicted)
    score = counts * np.exp(-0.5 * (d / max(sigma, 1e-6)) ** 2)
    best = b[int(np.argmax(score))]
    near = b[np.abs(wrap_angles(b - best)) <= band]
    return float(predicted + wrap_angles(fast_median(near) - predicted))


@given(st.integers(0, 2**32 - 1), st.integers(0, 60), st.floats(-np.pi, np.pi))
@settings(max_examples=60, deadline=None)
def test_densest_cluster_matches_wrapping_each_difference(seed: int, n: int,
                                                          predicted: float) -> None:
    """``_densest_cluster`` reuses the wrapped offsets from the prediction and the wrapped
    pairwise matrix's columns: the same bearing as wrapping every difference anew, also
    across the ±π seam."""
    from contract.angles import wrap_angles
    from vision.landmarks import _densest_cluster

    rng = np.random.default_rng(seed)
    bearing = wrap_angles(predicted + rng.normal(0.0, 0.3, n) + rng.choice([0.0, 3.0], n))
    usable = rng.random(n) < 0.8
    reach, band, sigma = rng.uniform(0.05, 1.0), rng.uniform(0.01, 0.2), rng.uniform(0, 0.2)
    ref = _cluster_reference(bearing, usable, predicted, reach, band, sigma)
    offset = wrap_angles(bearing - predicted)
    assert _densest_cluster(bearing, offset, usable, predicted, reach, band, sigma) == ref
    if n:  # with the bearings' extent, the pairwise differences skip wrapping when they may
        extent = (float(bearing.min()), float(bearing.max()))
        assert _densest_cluster(bearing, offset, usable, predicted, reach, band, sigma,
                                extent) == ref


@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.floats(-np.pi, np.pi),
       st.floats(0.0, 3.5))
@settings(max_examples=100, deadline=None)
def test_wrap_within_the_extent_is_wrap_angles(seed: int, n: int, centre: float,
                                               spread: float) -> None:
    """Differences bounded by the extent of their operands (rounded differences are
    monotonic) come back as ``wrap_angles`` gives them, wrapped or not."""
    from contract.angles import wrap_angles
    from vision.landmarks import _wrap_within

    rng = np.random.default_rng(seed)
    b = wrap_angles(rng.uniform(-spread, spread, n) + rng.choice([0.0, np.pi], n))
    lo, hi = float(b.min()), float(b.max())
    got = _wrap_within(b - centre, lo - centre, hi - centre)
    assert got.tobytes() == wrap_angles(b - centre).tobytes()
    pair = b[:, None] - b[None, :]
    assert _wrap_within(pair, lo - hi, hi - lo).tobytes() == wrap_angles(pair).tobytes()


@given(arrays(np.float64, st.integers(0, 40),
              elements=st.one_of(st.floats(-3.0, 7.0), st.sampled_from([np.nan, np.inf]))))
@settings(max_examples=60, deadline=None)
def test_vote_bins_match_the_formula_with_non_finite_values(lam: np.ndarray) -> None:
    """The voting bins skip the non-finite placeholder when every value is finite; with NaN or
    infinite values they are what the placeholder gives."""
    from vision.voting import VotingConfig, _bins

    c = VotingConfig()
    finite = np.isfinite(lam)
    idx = np.floor((np.where(finite, lam, c.loom_min - 1.0) - c.loom_min) / c.bin_width)
    inside = finite & (idx >= 0) & (idx < c.n_bins)
    got_idx, got_inside = _bins(lam, c, c.n_bins)
    np.testing.assert_array_equal(got_inside, inside)
    np.testing.assert_array_equal(got_idx, np.where(inside, idx, -10).astype(np.int64))


_LOOM = st.one_of(st.floats(-2.5, 6.5), st.sampled_from([0.0, -0.0, -2.0, 5.95, 6.0, 0.05]),
                  st.sampled_from([np.nan, np.inf, -np.inf, 1e308]))


@given(st.lists(_LOOM, max_size=40), st.sampled_from([0.1, 0.25]), st.integers(1, 4))
@settings(max_examples=200, deadline=None)
def test_few_values_vote_like_the_numpy_vote(values: list[float], bin_width: float,
                                             min_support: int) -> None:
    """A landmark's vote over a few values, in floats, gives the numpy vote's result: loom
    (signed zeros included), support, winner, counts and members, with non-finite values,
    values on bin edges, ties and the fallback."""
    from vision.voting import VotingConfig, _vote_few, _vote_many

    c = VotingConfig(bin_width=bin_width, min_support=min_support)
    lam = np.array(values, float)
    with np.errstate(over="ignore"):  # (1e308 / bin_width)
        got, ref = _vote_few(lam, c, c.n_bins), _vote_many(lam, c, c.n_bins)
    assert np.float64(got.loom).tobytes() == np.float64(ref.loom).tobytes()
    assert got[1:5] == ref[1:5]
    for a, b in ((got.counts, ref.counts), (got.members, ref.members)):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_backward_matches_two_full_calls(seed: int) -> None:
    """``vision.flow.forward_backward`` runs the backward pass only for the points that
    landed inside the image: the positions and survivors of a backward pass over all of
    them, for points that converge, fail, or leave the image."""
    from vision.flow import forward_backward

    prev = _textured(seed)
    gray = np.roll(prev, (1, 2), axis=(0, 1))
    gray[:, :40] = 128  # a blank band: points there fail
    rng = np.random.default_rng(seed)
    p0 = rng.uniform([-2.0, -2.0], [161.0, 121.0], (150, 2)).astype(np.float32)
    lk = dict(winSize=(9, 9), maxLevel=3,
              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 15, 0.03))
    p1, ok, inside = forward_backward(cv2, prev, gray, p0, lk, 0.5)
    q1, st1, _ = cv2.calcOpticalFlowPyrLK(prev, gray, p0.reshape(-1, 1, 2), None, **lk)
    q2, st2, _ = cv2.calcOpticalFlowPyrLK(gray, prev, q1, None, **lk)
    q1 = q1.reshape(-1, 2)
    fb = np.linalg.norm(q2.reshape(-1, 2) - p0, axis=1)
    ref_in = (q1[:, 0] >= 0) & (q1[:, 0] <= 159) & (q1[:, 1] >= 0) & (q1[:, 1] <= 119)
    ref_ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < 0.5) & ref_in
    assert 0 < ok.sum() < (st1.ravel() == 1).sum() < len(p0)
    assert p1.tobytes() == q1.tobytes()
    np.testing.assert_array_equal(inside, ref_in)
    np.testing.assert_array_equal(ok, ref_ok)
