"""The vision stage's fast paths give what the plain OpenCV / NumPy calls they replace give."""

from __future__ import annotations

import cv2
import numpy as np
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
