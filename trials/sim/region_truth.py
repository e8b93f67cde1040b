"""Exact region time-to-transit from the world's geometry (docs/math.md, "Region
time-to-transit", truth).

A point an obstacle's surface shows along a camera ray lies at horizontal distance ``d`` from
the camera (``worlds.geometry.WorldGeometry.cast_rays``); with the ray's horizontal body
direction ``(â, ĉ)`` (unit), the point is ``a = d â + d_x`` ahead of the body origin and its
time-to-transit is ``τ = a / v``. :func:`feature_truth_tau` gives that per image point;
:func:`member_truth_tau` the truth of the vision's bands, the trimmed mean of that ``τ`` over
each band's member tracks (the reference of ``bench/regions.py`` and of ``loomlab gap``'s band
errors, :mod:`trials.analysis.band_tau`); :class:`RegionTruth` gives the five bands
an ideal sensor would report, from rays through columns spread evenly over each band at the
principal row (every point of a vertical surface in one column has the same ``a``), the
columns of the camera mounted square as the vision's bands are (``RegionConfig.square_bands``:
a turned or rolled camera's bands look where a square one's do).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import trim_mean

from contract.percept import REGION_NAMES, RegionTau
from vision.regions import RegionConfig, region_members, trimmed_means
from vision.view import CameraView


def _rotation(heading: ArrayLike) -> NDArray[np.float64]:
    hx, hy = np.asarray(heading, float)[:2]
    return np.array([[hx, -hy], [hy, hx]])


def obstacle_extents(world: Any) -> dict[str, tuple[float, float]]:
    """Each obstacle id's ``(bottom, top)`` height (m): the world's solids, landmarks and
    scenery (``worlds.types.World``)."""
    out = {lm.id: (0.0, float(lm.height)) for lm in world.obstacles()}
    out.update({s.id: (float(s.z), float(s.top)) for s in getattr(world, "solids", ())})
    return out


def feature_truth_tau(geometry: Any, view: CameraView, points: ArrayLike, position: ArrayLike,
                      heading: ArrayLike, speed: float,
                      extents: dict[str, tuple[float, float]] | None = None
                      ) -> NDArray[np.float64]:
    """The exact ``τ`` (s) of the surface point behind each pixel ``points`` (N, 2) seen from
    a vehicle at ``position`` with unit ``heading`` and speed ``speed`` (m/s); NaN where the
    ray meets nothing, or passes above or below what it meets (``extents``: id -> (bottom,
    top) in m, :func:`obstacle_extents`; default from ``geometry.world``) or the ground."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if not len(pts) or speed <= 0:
        return np.full(len(pts), np.nan)
    rays = view.rays(pts)
    horiz = np.hypot(rays[:, 0], rays[:, 1])
    unit = rays[:, :2] / np.where(horiz > 0, horiz, 1.0)[:, None]
    rot = _rotation(heading)
    d_x, d_y, d_z = view.offset_m
    origin = np.asarray(position, float)[:2] + rot @ np.array([d_x, d_y])
    dist, ids = geometry.cast_rays(origin, unit @ rot.T)
    dist = np.asarray(dist, float)
    hit = np.isfinite(dist) & (horiz > 0)
    z = d_z + np.where(hit, dist, 0.0) * rays[:, 2] / np.where(horiz > 0, horiz, 1.0)
    if extents is None:
        extents = obstacle_extents(geometry.world)
    span = np.array([extents.get(i, (0.0, np.inf)) if i is not None else (0.0, np.inf)
                     for i in ids], float).reshape(-1, 2)
    hit &= (z >= np.maximum(span[:, 0], 0.0)) & (z <= span[:, 1])
    a = np.where(hit, dist, 0.0) * unit[:, 0] + d_x
    return np.where(hit, a / speed, np.nan)


def member_truth_tau(geometry: Any, tracks: Any, members_view: CameraView,
                     truth_view: CameraView, config: RegionConfig, position: ArrayLike,
                     heading: ArrayLike, speed: float,
                     extents: dict[str, tuple[float, float]] | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The truth of each band the vision measured (docs/math.md, "Region time-to-transit",
    truth): the trimmed mean (``config.trim_fraction``, values clipped to
    ``±config.tau_clip_s``) of the exact ``τ`` (:func:`feature_truth_tau`) of the surface points
    behind the band's member tracks, and how many members have one (a band's mean is 0 with
    none).

    ``tracks``: the frame's tracks (``vision.loom.TrackLoom``); ``members_view``: the view the
    vision cut its bands with (its calibration, ``vision.regions.region_members``);
    ``truth_view``: the camera as mounted, whose rays find the points.
    """
    band = region_members(tracks, members_view, config)
    truth = feature_truth_tau(geometry, truth_view, tracks.points, position, heading, speed,
                              extents)
    ok = np.isfinite(truth)
    truth = np.clip(np.where(ok, truth, 0.0), -config.tau_clip_s, config.tau_clip_s)
    return trimmed_means(np.where(ok, band, -1), truth, len(REGION_NAMES),
                         config.trim_fraction)


class RegionTruth:
    """The bands' exact time-to-transit seen by a camera (module docstring).

    Args:
        geometry: a ``worlds.geometry.WorldGeometry`` (or anything with ``cast_rays``).
        intrinsics, mount: the camera (``robots.camera`` types or objects with their fields).
        config: the bands and the trimmed mean (:class:`vision.regions.RegionConfig`).
        columns_per_band: rays per band.
    """

    def __init__(self, geometry: Any, intrinsics: Any, mount: Any,
                 config: RegionConfig | None = None, columns_per_band: int = 16) -> None:
        self.geometry = geometry
        self.extents = obstacle_extents(geometry.world)
        self.config = config if config is not None else RegionConfig()
        view = CameraView.from_camera(intrinsics, mount)
        self.view = view.square_view() if self.config.square_bands else view
        edges = np.asarray(self.config.edges) * self.view.width
        cols, band = [], []
        for k in range(len(REGION_NAMES)):
            step = (edges[k + 1] - edges[k]) / columns_per_band
            cols.append(edges[k] + step * (np.arange(columns_per_band) + 0.5) - 0.5)
            band.append(np.full(columns_per_band, k))
        u = np.concatenate(cols)
        self._points = np.stack([u, np.full_like(u, self.view.cy)], axis=1)
        self._band = np.concatenate(band)

    def regions(self, position: ArrayLike, heading: ArrayLike, speed: float
                ) -> dict[str, RegionTau]:
        """The five bands' :class:`~contract.percept.RegionTau` (support: the rays that hit)."""
        cfg = self.config
        tau = feature_truth_tau(self.geometry, self.view, self._points, position, heading,
                                speed, self.extents)
        out = {}
        for k, name in enumerate(REGION_NAMES):
            vals = tau[(self._band == k) & np.isfinite(tau)]
            if len(vals) < max(1, len(self._band[self._band == k]) // 2):
                out[name] = RegionTau(name, 0.0, valid=False, support=len(vals),
                                      reason="nothing in view")
                continue
            vals = np.clip(vals, -cfg.tau_clip_s, cfg.tau_clip_s)
            out[name] = RegionTau(name, float(trim_mean(vals, cfg.trim_fraction)), valid=True,
                                  support=len(vals))
        return out
