"""Region time-to-transit: one robust ``τ`` per vertical image band (docs/math.md, "Region
time-to-transit"), vectorised over tracks.

The image is cut into five vertical bands (:data:`contract.percept.REGION_NAMES`: extreme
left, left, centre, right, extreme right) at the column fractions ``RegionConfig.edges`` of
the camera mounted square (:meth:`vision.view.CameraView.square_columns`: the mount's yaw
offset and roll taken out), so a camera known to be turned or rolled measures the bands a
square one would, around the vehicle's heading; for a square camera these are the image's own
columns. A track belongs to a band by its current column, when its image motion is usable
(status ``VALID``, or everything but the line fit's residual passing with a residual of at
most ``max_residual_px``: a near wall feature's hyperbolic image motion leaves a residual a
line cannot fit, :attr:`vision.loom.TrackLoom.flow_ok`) with ``τ > 0`` (no feature ahead of
a forward camera has transited; a negative ``τ`` is noise), and it lies above the horizon
(``q ≥ min_q_px``: no ground point can be there, so a band sees walls and obstacles, not the
floor in front of the vehicle). A band's ``τ`` is the trimmed mean of those tracks'
derotated per-feature ``τ`` (:func:`vision.loom.track_loom`: the image motion of the yaw rate
the estimator uses is removed before any ``τ`` is formed), each first clipped to
``±tau_clip_s``, cutting ``trim_fraction`` of the values at either end (as
:func:`scipy.stats.trim_mean`, for every band at once: :func:`trimmed_means`). It is valid
with at least ``min_support`` tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contract.checks import check_int, check_number
from contract.percept import REGION_NAMES, RegionTau
from vision.errors import VisionConfigError
from vision.loom import VALID, TrackLoom
from vision.view import CameraView


@dataclass(frozen=True)
class RegionConfig:
    """Settings of region time-to-transit (module docstring).

    Attributes:
        edges: six increasing column fractions in [0, 1]: band ``k`` spans the columns
            ``[edges[k] · width, edges[k + 1] · width)``. The default cuts the image at 3, 5,
            7 and 9 twelfths, the column layout of the regions of Vision_based_Navigation_TTT
            with its centre widened to two twelfths.
        trim_fraction: fraction of the values cut at either end before the mean.
        min_support: fewest tracks for a valid band.
        max_residual_px: largest line-fit residual (px) of a member track (module docstring).
        min_q_px: lowest vertical offset ``q`` (px, positive up) of a track that counts.
        tau_clip_s: per-feature ``τ`` clipped to ``±tau_clip_s`` before the mean (a far
            feature's ``τ = 1/λ`` is unbounded as ``λ → 0``).
        square_bands: cut the bands in the columns of the camera mounted square (module
            docstring); False: in the image's own columns, which a turned camera's turn
            moves off the heading (tau balancing then holds the vehicle off the centre line,
            docs/math.md).
    """

    edges: tuple[float, ...] = (0.0, 3 / 12, 5 / 12, 7 / 12, 9 / 12, 1.0)
    trim_fraction: float = 0.15
    min_support: int = 4
    max_residual_px: float = 2.0
    min_q_px: float = 0.0
    tau_clip_s: float = 30.0
    square_bands: bool = True

    def __post_init__(self) -> None:
        if len(self.edges) != len(REGION_NAMES) + 1:
            raise VisionConfigError(f"region edges must be {len(REGION_NAMES) + 1} column "
                                    f"fractions, got {self.edges!r}")
        for k, e in enumerate(self.edges):
            check_number(f"region edges[{k}]", e, error=VisionConfigError, ge=0.0, le=1.0)
        if any(b <= a for a, b in zip(self.edges, self.edges[1:], strict=False)):
            raise VisionConfigError(f"region edges must increase, got {self.edges!r}")
        check_number("region trim_fraction", self.trim_fraction, error=VisionConfigError,
                     ge=0.0, lt=0.5)
        check_int("region min_support", self.min_support, error=VisionConfigError, ge=1)
        check_number("region min_q_px", self.min_q_px, error=VisionConfigError)
        check_number("region max_residual_px", self.max_residual_px, error=VisionConfigError,
                     gt=0.0)
        check_number("region tau_clip_s", self.tau_clip_s, error=VisionConfigError, gt=0.0)
        if not isinstance(self.square_bands, bool):
            raise VisionConfigError(f"region square_bands must be true or false, got "
                                    f"{self.square_bands!r}")


def region_members(tl: TrackLoom, view: CameraView, config: RegionConfig
                   ) -> NDArray[np.int64]:
    """Each track's band index (0 … 4, left to right) in the image of ``view``, ``-1`` for
    a track that counts in none (unusable motion, below ``min_q_px``, outside the square
    camera's image or between bands)."""
    if not len(tl.ids):
        return np.empty(0, np.int64)
    u = (view.square_columns(tl.points) if config.square_bands
         else tl.points[:, 0].astype(np.float64))
    frac = u / float(view.width)
    edges = np.asarray(config.edges)
    band = np.searchsorted(edges, frac, side="right") - 1
    inside = (band >= 0) & (band < len(REGION_NAMES)) & (frac < edges[-1])
    band = np.minimum(np.maximum(band, 0), len(REGION_NAMES) - 1)
    inside &= frac >= edges[band]
    motion = (tl.status == VALID) | (tl.flow_ok & (tl.rms <= config.max_residual_px))
    usable = motion & (tl.tau > 0.0) & (tl.q >= config.min_q_px) & inside
    return np.where(usable, band, -1)


def trimmed_means(band: NDArray[np.int64], values: NDArray[np.float64], n_bands: int,
                  fraction: float) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Per band ``0 … n_bands - 1``: the mean of its ``values`` with ``⌊fraction · n⌋`` cut at
    either end (as :func:`scipy.stats.trim_mean`), and its count ``n``; members with
    ``band < 0`` count nowhere. One sort and one cumulative sum for every band at once."""
    sel = band >= 0
    b, v = band[sel], values[sel]
    order = np.lexsort((v, b))
    b, v = b[order], v[order]
    counts = np.bincount(b, minlength=n_bands)[:n_bands]
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    cut = np.floor(fraction * counts).astype(np.int64)
    lo, hi = starts + cut, starts + counts - cut
    csum = np.concatenate(([0.0], np.cumsum(v)))
    means = (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)
    return means, counts


def region_taus(tl: TrackLoom, view: CameraView, config: RegionConfig
                ) -> dict[str, RegionTau]:
    """The five bands' :class:`~contract.percept.RegionTau` of one frame's tracks in the
    image of ``view``."""
    band = region_members(tl, view, config)
    tau = np.minimum(np.maximum(tl.tau, -config.tau_clip_s), config.tau_clip_s)
    means, counts = trimmed_means(band, tau, len(REGION_NAMES), config.trim_fraction)
    out: dict[str, RegionTau] = {}
    for k, name in enumerate(REGION_NAMES):  # five results, not a loop over features
        n = int(counts[k])
        if n < config.min_support:
            out[name] = RegionTau(name, 0.0, valid=False, support=n,
                                  reason="too few features" if n else "no features")
        else:
            out[name] = RegionTau(name, float(means[k]), valid=True, support=n)
    return out
