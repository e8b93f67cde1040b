"""The camera's pixel noise drawn as integers (robots.camera_noise.rounded_normal).

A trial's camera adds ``rint(pixel_std * z)`` to a uint8 image; ``rounded_normal`` draws that
integer from 16 or 32 random bits by a table instead of rounding a float normal. The
references are scipy's normal quantile function (for the mapping from the uniform bits) and
numpy's own float normals rounded (for the distribution the float path draws).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from robots.camera_noise import (
    CameraNoise,
    CameraNoiseError,
    apply_photometric_noise,
    rounded_normal,
)


class _FixedBits:
    """Stands in for a Generator: ``integers`` returns the given top bits, then the low bits."""

    def __init__(self, top: np.ndarray, low: int) -> None:
        self.top, self.low, self.calls = top, low, 0

    def integers(self, low: int, high: int, size: object, dtype: object) -> np.ndarray:
        assert (low, high, dtype) == (0, 1 << 16, np.uint16)
        self.calls += 1
        if self.calls == 1:
            assert size == self.top.shape
            return self.top.copy()
        return np.full(size, self.low, np.uint16)


@pytest.mark.parametrize("std", [0.6, 2.0, 7.3])
@pytest.mark.parametrize("low", [0, 0x4000, 0xFFFF])
def test_every_16_bit_cell_maps_to_the_normal_quantile(std: float, low: int) -> None:
    """All 65536 values of the first 16 bits, with fixed second 16 bits: the integer is the
    rounded normal quantile of the 32-bit uniform (scipy's ``norm.ppf``), clamped to the
    tails the table keeps, except within rounding of a bin edge."""
    top = np.arange(1 << 16, dtype=np.uint16).reshape(256, 256)
    bits = _FixedBits(top, low)
    got = rounded_normal(top.shape, std, bits).astype(np.int64).ravel()
    u = (top.ravel().astype(np.float64) * 65536.0 + low + 0.5) / 2.0**32
    x = std * stats.norm.ppf(u)
    want = np.floor(x + 0.5)
    near_edge = np.abs(x - np.round(x - 0.5) - 0.5) < 1e-6
    # A far tail may end in the last integer kept, where the rest of the tail is < 2^-32.
    clamped = ((np.sign(got) == np.sign(want)) & (np.abs(got) < np.abs(want))
               & (stats.norm.sf((np.abs(got) + 0.5) / std) < 2.0**-31))
    assert np.all((got == want) | near_edge | clamped)
    assert (got == want).mean() > 0.999
    assert bits.calls == 2  # some cells hold a bin edge and took the second 16 bits


def test_the_distribution_is_that_of_rounded_float_normals() -> None:
    """Half a million draws against the exact probabilities of ``rint(std z)`` and against
    numpy's float normals rounded: chi-square tests do not reject."""
    std, n = 2.0, 500_000
    got = rounded_normal((n,), std, np.random.default_rng(3)).astype(np.int64)
    ref = np.rint(std * np.random.default_rng(4).standard_normal(n)).astype(np.int64)
    ks = np.arange(-6, 7)
    counts = np.array([(got == k).sum() for k in ks] + [(np.abs(got) > 6).sum()])
    edges = stats.norm.cdf((np.append(ks, 6) + 0.5) / std) - stats.norm.cdf((ks[0] - 0.5) / std)
    p = np.diff(np.concatenate([[0.0], edges]))[: len(ks)]
    p = np.append(p, 1.0 - p.sum())
    assert stats.chisquare(counts, p * n).pvalue > 1e-3
    ref_counts = np.array([(ref == k).sum() for k in ks] + [(np.abs(ref) > 6).sum()])
    assert stats.chi2_contingency(np.stack([counts, ref_counts])).pvalue > 1e-3
    assert got.std() == pytest.approx(np.sqrt(std**2 + 1 / 12), rel=0.01)


def test_integer_and_float_paths_agree_in_distribution_and_repeat_per_seed() -> None:
    """A uint8 image takes the integer path, the same image as float32 the float path: the
    per-pixel changes have the same distribution, clipping at 0 and 255 included, and the
    integer path gives the same bytes for the same seed."""
    noise = CameraNoise(pixel_std=2.0)
    img = np.tile(np.array([0, 1, 128, 254, 255], np.uint8), (200, 100, 3))
    a = apply_photometric_noise(img, noise, np.random.default_rng(7))
    again = apply_photometric_noise(img, noise, np.random.default_rng(7))
    f = apply_photometric_noise(img.astype(np.float32), noise, np.random.default_rng(8))
    assert a.dtype == np.uint8 and np.array_equal(a, again)
    assert not np.array_equal(a, apply_photometric_noise(img, noise, np.random.default_rng(9)))
    for value in (0, 1, 128, 254, 255):
        at = img == value
        da, df = a[at].astype(int) - value, f[at].astype(int) - value
        vals = np.union1d(da, df)
        table = np.array([[(da == v).sum() for v in vals], [(df == v).sum() for v in vals]])
        table = table[:, table.min(axis=0) >= 5]  # chi-square needs populated cells
        assert stats.chi2_contingency(table).pvalue > 1e-3, value
    assert np.array_equal(img, np.tile(np.array([0, 1, 128, 254, 255], np.uint8), (200, 100, 3)))


def test_out_of_range_std_is_refused() -> None:
    with pytest.raises(CameraNoiseError, match="pixel_std"):
        rounded_normal((3,), 0.0, np.random.default_rng(0))
    img = np.full((4, 4, 3), 100, np.uint8)  # a huge std falls back to float normals
    out = apply_photometric_noise(img, CameraNoise(pixel_std=5000.0), np.random.default_rng(0))
    assert out.dtype == np.uint8 and np.isin(out, (0, 255)).mean() > 0.9


def test_brightness_jitter_is_kept_when_pixel_noise_is_on_too() -> None:
    """A uint8 frame with both brightness jitter and pixel noise gets both: the per-frame gain
    of a flat 100 image has the configured spread (numpy statistics of 400 frames) and the
    pixels around each frame's mean keep the pixel noise (std sqrt(1 + 1/12) with rounding)."""
    img = np.full((8, 8, 3), 100, dtype=np.uint8)
    noise = CameraNoise(pixel_std=1.0, brightness_jitter=0.2)
    rng = np.random.default_rng(11)
    frames = np.stack([apply_photometric_noise(img, noise, rng) for _ in range(400)])
    means = frames.reshape(400, -1).astype(float).mean(axis=1)
    assert np.std(means / 100.0) == pytest.approx(0.2, abs=0.025)
    assert np.mean(means) == pytest.approx(100.0, abs=3.0)
    within = frames.reshape(400, -1).astype(float) - means[:, None]
    assert np.std(within) == pytest.approx(np.sqrt(1.0 + 1.0 / 12.0), rel=0.1)


def test_a_negative_brightness_gain_is_a_black_frame() -> None:
    """The gain ``1 + jitter z`` is clipped at zero, not folded: with jitter 2 a frame is black
    when ``z <= -1/2``, with probability Phi(-1/2) (scipy), and the brightest frames are not
    mirrored dark ones (2000 frames of a flat 100 image, no pixel noise)."""
    img = np.full((2, 2, 3), 100, dtype=np.uint8)
    noise = CameraNoise(brightness_jitter=2.0)
    rng = np.random.default_rng(12)
    frames = np.stack([apply_photometric_noise(img, noise, rng) for _ in range(2000)])
    level = frames.reshape(2000, -1)
    assert np.all(level == level[:, :1])  # one gain per frame
    black = np.mean(level[:, 0] == 0)
    assert black == pytest.approx(stats.norm.cdf(-0.5), abs=0.04)
    # gain in (0, 1/2) happens for z in (-1/2, -1/4): Phi(-1/4) - Phi(-1/2) (not twice it)
    dim = np.mean((level[:, 0] > 0) & (level[:, 0] < 50))
    assert dim == pytest.approx(stats.norm.cdf(-0.25) - stats.norm.cdf(-0.5), abs=0.03)
