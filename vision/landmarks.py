"""Landmark percepts: tracks associated with remembered landmarks by predicted bearing.

The controller remembers where its landmarks are (world ``(x, y)`` and optionally a trunk
radius). From the pose estimate (:class:`vision.localization.PoseFilter`, which the images keep
corrected), each landmark's bearing ``η̂`` and range ``ρ̂`` from the camera are predicted, with
the standard deviation ``σ_η`` of that bearing that the pose's uncertainty causes. The voting
tracks (:attr:`vision.loom.TrackLoom.voting`) are searched for the landmark within ``asin(r / ρ̂)
+ max(window_deg, gate_sigma σ_η)`` of ``η̂`` (at most ``max_window_deg``), nearest landmark
first (a nearer trunk claims the tracks on its silhouette, so a farther one it hides gets none).
While the pose is certain this is a fixed window of ``window_deg`` around ``η̂``; when it is
wider, the landmark is the bearing cluster (tracks within ``asin(r / ρ̂) + window_deg`` of one
another) with the most tracks, weighted by its prior ``exp(-d²/2σ_η²)``, so the image decides
where the landmark is and the memory only says where to look. With a forward camera at a known
height, tracks below the ground line at the landmark's predicted distance (ground nearer than
the landmark) are left out. Their loom values are voted (:func:`vision.voting.vote_loom`), only
those inside the trunk's silhouette when there are enough of them (the band beside it sees the
background, which would otherwise win for a trunk standing in front of the woods), and the
winner gives the landmark's percept; nothing is discarded for disagreeing with the
remembered position (the estimator gates each measurement by the filter's innovation instead).

The features lie on the trunk's surface, nearer than its centre. For each supporting track the
ray is intersected with the remembered circle, and the median offset from the surface point to
the centre is added (``τ += δa / v``, ``c += δc``); with ``radius = 0`` nothing changes.

Output per landmark (:class:`contract.percept.LandmarkPercept`): bearing ``η`` from the body
origin (median over the supporting tracks), ``τ``, ``λ``, the lateral distance ``c`` for a side
camera (``None`` for a forward one), validity with a reason, and the support; and per landmark
a :class:`LandmarkVote` with the measured camera bearing for the pose filter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.angles import wrap_angle, wrap_angles
from contract.checks import check_number
from contract.percept import LandmarkPercept
from vision.errors import VisionConfigError
from vision.geometry import TAU_MAX
from vision.loom import TrackLoom
from vision.view import CameraView
from vision.voting import Vote, VotingConfig, fast_median, vote_loom


@dataclass(frozen=True)
class RememberedLandmark:
    """Where the controller remembers a landmark: world ``(x, y)`` in m, trunk radius in m."""

    id: str
    x: float
    y: float
    radius: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "radius"):
            value = check_number(f"landmark {self.id!r}: {name}", getattr(self, name),
                                 error=VisionConfigError, ge=0 if name == "radius" else None)
            object.__setattr__(self, name, value)


def parse_landmarks(landmarks: Mapping[str, Any] | None) -> tuple[RememberedLandmark, ...]:
    """Remembered landmarks from a mapping ``id -> (x, y)``, ``id -> (x, y, radius)`` or
    ``id -> object with x, y and optionally radius`` (e.g. a world file's landmark)."""
    if landmarks is None:
        return ()
    if not isinstance(landmarks, Mapping):
        raise VisionConfigError(
            f"landmarks must be a mapping id -> (x, y[, radius]), got {type(landmarks).__name__}")
    out = []
    for key, val in landmarks.items():
        if isinstance(val, RememberedLandmark):
            out.append(RememberedLandmark(str(key), val.x, val.y, val.radius))
            continue
        if hasattr(val, "x") and hasattr(val, "y"):
            out.append(RememberedLandmark(str(key), val.x, val.y, getattr(val, "radius", 0.0)))
            continue
        try:
            seq = [float(v) for v in val]
        except (TypeError, ValueError) as exc:
            raise VisionConfigError(
                f"landmark {key!r}: expected (x, y) or (x, y, radius), got {val!r}") from exc
        if len(seq) not in (2, 3):
            raise VisionConfigError(
                f"landmark {key!r}: expected (x, y) or (x, y, radius), got {val!r}")
        out.append(RememberedLandmark(str(key), *seq))
    return tuple(out)


@dataclass(frozen=True)
class LandmarkConfig:
    """Association settings.

    Attributes:
        window_deg: bearing window beyond the trunk's apparent half-width (deg).
        edge_margin_deg: a landmark counts as in view when its predicted bearing is at least
            this far inside the horizontal field of view (deg).
        max_range_m: landmarks predicted farther from the camera are reported invalid
            ("out of range") without being measured.
        ground_cut: leave out tracks on the ground in front of the landmark (forward camera).
        surface_correction: move the estimate from the trunk's surface to its centre.
        gate_sigma: the search window reaches this many standard deviations of the predicted
            bearing (from the pose uncertainty) beyond the trunk's apparent half-width.
        max_window_deg: cap on that window's half-width beyond the trunk (deg).
    """

    window_deg: float = 1.5
    edge_margin_deg: float = 0.0
    max_range_m: float = 15.0
    ground_cut: bool = True
    surface_correction: bool = True
    gate_sigma: float = 3.0
    max_window_deg: float = 25.0

    def __post_init__(self) -> None:
        if not self.window_deg >= 0.0 or not self.edge_margin_deg >= 0.0:
            raise VisionConfigError("window_deg and edge_margin_deg must be >= 0")
        if not self.max_range_m > 0.0:
            raise VisionConfigError(f"max_range_m must be > 0, got {self.max_range_m!r}")
        if not self.gate_sigma > 0.0:
            raise VisionConfigError(f"gate_sigma must be > 0, got {self.gate_sigma!r}")
        if not self.max_window_deg >= self.window_deg:
            raise VisionConfigError(f"max_window_deg ({self.max_window_deg!r}) must be >= "
                                    f"window_deg ({self.window_deg!r})")


class LandmarkVote(NamedTuple):
    """Details of one landmark's association (for overlays and diagnostics).

    Attributes:
        id: landmark id.
        predicted_bearing: ``η̂`` from the camera (rad).
        in_view: predicted inside the field of view.
        members: (N,) bool, the associated tracks.
        vote: the loom vote over them (None when out of view).
        measured_bearing: camera bearing (rad) of the landmark's centre, the middle of the
            supporting tracks' bearing extent; None when not measured.
        half_width: the trunk's apparent half-width (rad).
        window: half-width of the search window beyond the trunk (rad).
    """

    id: str
    predicted_bearing: float
    in_view: bool
    members: NDArray[np.bool_]
    vote: Vote | None
    measured_bearing: float | None = None
    half_width: float = 0.0
    window: float = 0.0


class LandmarkAssociator:
    """Association and voting for a fixed set of remembered landmarks (module docstring)."""

    def __init__(self, view: CameraView, landmarks: tuple[RememberedLandmark, ...],
                 voting: VotingConfig, config: LandmarkConfig) -> None:
        self.view = view
        self.landmarks = landmarks
        self.voting = voting
        self.config = config
        self._xy = np.array([(lm.x, lm.y) for lm in landmarks], float).reshape(-1, 2)
        self._radius = np.array([lm.radius for lm in landmarks], float)
        self._limits = view.bearing_limits()

    def percepts(self, tracks: TrackLoom, pose: tuple[float, float, float], speed: float,
                 bearing_std: NDArray[np.float64] | Callable[[int], float] | None = None
                 ) -> tuple[dict[str, LandmarkPercept], list[LandmarkVote]]:
        """Percepts of every remembered landmark for the vehicle at ``pose`` ``(x, y, θ)``
        moving at ``speed``; invalid ones carry a reason. Also the association details.
        ``bearing_std``: per landmark, the standard deviation (rad) of its predicted camera
        bearing that the pose's uncertainty causes (None: a certain pose), or a function of the
        landmark's index giving it (asked only for the landmarks measured)."""
        view, config = self.view, self.config
        x, y, theta = pose
        ct, st = math.cos(theta), math.sin(theta)
        d_x, d_y, d_z = view.offset_m
        dxy = self._xy - (x, y)
        a = dxy[:, 0] * ct + dxy[:, 1] * st
        c = -dxy[:, 0] * st + dxy[:, 1] * ct
        ac, cc = a - d_x, c - d_y
        rho = np.hypot(ac, cc)
        eta_cam = np.arctan2(cc, ac)
        eta_body = np.arctan2(c, a)
        lo, hi = self._limits
        margin = math.radians(config.edge_margin_deg)
        in_front = ac > 0.0 if view.kind == "forward" else view.side * cc > 0.0
        in_view = (in_front & (rho > self._radius) & (eta_cam >= lo + margin)
                   & (eta_cam <= hi - margin))
        n = len(tracks.ids)
        voting_mask = tracks.voting
        # The bearings' extent bounds every difference of them (_wrap_within); NaN when none.
        extent = ((float(np.minimum.reduce(tracks.bearing)),
                   float(np.maximum.reduce(tracks.bearing))) if n else (math.nan, math.nan))
        claimed = np.zeros(n, bool)
        no_members = np.zeros(n, bool)
        percepts: dict[str, LandmarkPercept] = {}
        details: dict[str, LandmarkVote] = {}
        far = in_view & (rho > config.max_range_m)
        for i in np.nonzero(~in_view | far)[0]:
            lm = self.landmarks[i]
            percepts[lm.id] = LandmarkPercept(lm.id, float(eta_body[i]),
                                              TAU_MAX if a[i] >= 0 else -TAU_MAX, 0.0, None,
                                              False, 0, "out of range" if far[i] else
                                              "out of view")
            details[lm.id] = LandmarkVote(lm.id, float(eta_cam[i]), bool(in_view[i]),
                                          no_members, None)
        view_idx = np.nonzero(in_view & ~far)[0]
        sigma: Callable[[int], float] = (
            bearing_std if callable(bearing_std) else (lambda i: 0.0) if bearing_std is None
            else np.asarray(bearing_std, float).item)
        for i in view_idx[np.argsort(rho[view_idx])]:
            lm = self.landmarks[i]
            percepts[lm.id], details[lm.id] = self._one(
                lm, tracks, voting_mask, claimed, extent, float(a[i]), float(c[i]),
                float(ac[i]), float(cc[i]), float(rho[i]), float(eta_cam[i]),
                float(eta_body[i]), speed, float(sigma(int(i))))
        ordered = {lm.id: percepts[lm.id] for lm in self.landmarks}
        return ordered, [details[lm.id] for lm in self.landmarks]

    def _one(self, lm: RememberedLandmark, tracks: TrackLoom, voting_mask: NDArray[np.bool_],
             claimed: NDArray[np.bool_], extent: tuple[float, float], a: float, c: float,
             ac: float, cc: float, rho: float, eta_cam: float, eta_body: float, speed: float,
             sigma: float = 0.0) -> tuple[LandmarkPercept, LandmarkVote]:
        view, config = self.view, self.config
        d_x, d_y, d_z = view.offset_m
        half = math.asin(min(lm.radius / rho, 1.0)) if rho > 0 else 0.0
        band = half + math.radians(config.window_deg)
        window = min(max(math.radians(config.window_deg), config.gate_sigma * sigma),
                     math.radians(config.max_window_deg))
        usable = voting_mask & ~claimed
        if config.ground_cut and view.kind == "forward" and d_z > 0.0 and ac > 0.0:
            q_ground = -view.f * d_z / ac
            usable = usable & (tracks.q >= q_ground - 2.0)
        # The tracks' bearings from the predicted one, wrapped (wrap_angles works element by
        # element: a subset of this is what wrapping the subset's differences gives).
        lo, hi = extent
        d_cam = _wrap_within(tracks.bearing - eta_cam, lo - eta_cam, hi - eta_cam)
        centre = eta_cam
        if window > math.radians(config.window_deg):
            centre = _densest_cluster(tracks.bearing, d_cam, usable, eta_cam, half + window,
                                      band, sigma, extent)
        d_eta = np.abs(d_cam if centre == eta_cam else _wrap_within(
            tracks.bearing - centre, lo - centre, hi - centre))
        cand = usable & (d_eta <= band)
        inner = cand & (d_eta <= half)
        claimed |= inner
        vote = None
        # The silhouette alone, if it can decide.
        if np.count_nonzero(inner) >= self.voting.min_support:
            vote = vote_loom(tracks.loom[inner], self.voting)
            if vote.valid:
                cand = inner
        if vote is None or not vote.valid:
            vote = vote_loom(tracks.loom[cand], self.voting)
        members = cand.copy()
        members[cand] = vote.members
        detail = LandmarkVote(lm.id, eta_cam, True, members, vote, None, half, window)
        if not vote.valid:
            reason = "no tracks on the landmark" if not cand.any() else "too few agreeing tracks"
            return LandmarkPercept(lm.id, eta_body, TAU_MAX, 0.0, None, False,
                                   int(vote.support), reason), detail
        if not speed > 0.0:
            return LandmarkPercept(lm.id, eta_body, TAU_MAX, 0.0, None, False,
                                   int(vote.support), "vehicle not moving"), detail
        lam_s = vote.loom
        tau_s = 1.0 / lam_s if abs(lam_s) > 1.0 / TAU_MAX else TAU_MAX
        eta_t = tracks.bearing[members]
        # Offsets from the surface points of the supporting tracks to the trunk centre.
        da, dc = 0.0, 0.0
        if config.surface_correction and lm.radius > 0.0:
            de = d_cam[members]
            perp = rho * np.sin(de)
            on = np.abs(perp) < lm.radius
            dist = rho * np.cos(de) - np.sqrt(np.maximum(lm.radius ** 2 - perp ** 2, 0.0))
            da = fast_median(np.where(on, ac - dist * np.cos(eta_t), 0.0))
            if view.kind != "forward":  # (a forward camera's lateral is not measured)
                dc = fast_median(np.where(on, cc - dist * np.sin(eta_t), 0.0))
        tau = min(max(tau_s + da / speed, -TAU_MAX), TAU_MAX)
        lam = 1.0 / tau if abs(tau) < TAU_MAX else 0.0
        eta_c = float(fast_median(eta_t))
        lateral = None
        if view.kind == "forward":
            a_cam = speed * tau - d_x
            c_cam = a_cam * math.tan(eta_c) if abs(eta_c) < 0.5 * math.pi - 1e-3 else cc
        else:
            lat = tracks.lateral[members][tracks.has_lateral[members]]
            c_v = float(fast_median(lat)) + dc if len(lat) else c
            lateral = c_v
            c_cam = c_v - d_y
            a_cam = c_cam / math.tan(eta_c) if abs(math.tan(eta_c)) > 1e-6 else 0.0
        bearing = math.atan2(c_cam + d_y, a_cam + d_x)
        valid = abs(tau) < TAU_MAX
        reason = "" if valid else "no image motion"
        # The centre's bearing for the pose filter: the middle of the supporting tracks' extent
        # (features gather on one side of a lit trunk, which moves their median off centre).
        mid = eta_c
        if len(eta_t):  # (the reductions are eta_t.min() and .max() without their wrappers)
            mid = 0.5 * (float(np.minimum.reduce(eta_t)) + float(np.maximum.reduce(eta_t)))
        detail = LandmarkVote(lm.id, eta_cam, True, members, vote, mid if valid else None, half,
                              window)
        return LandmarkPercept(lm.id, bearing, tau, lam, lateral, valid, int(vote.support),
                               reason), detail


def _wrap_within(d: NDArray[np.float64], low: float, high: float) -> NDArray[np.float64]:
    """``wrap_angles(d)`` of angle differences ``d`` known to lie in ``[low, high]``: ``d``
    itself when that interval lies in (-π, π] (then wrapping changes nothing). A rounded
    difference ``x - y`` never decreases with ``x`` nor increases with ``y``, so the
    differences of numbers in ``[lo, hi]`` from ``e`` lie in ``[lo - e, hi - e]`` (rounded)
    and those among them in ``[lo - hi, hi - lo]``; NaN bounds fail the test."""
    return d if -math.pi < low and high <= math.pi else wrap_angles(d)


def _densest_cluster(bearing: NDArray[np.float64], offset: NDArray[np.float64],
                     usable: NDArray[np.bool_], predicted: float, reach: float, band: float,
                     sigma: float, extent: tuple[float, float] = (math.nan, math.nan)
                     ) -> float:
    """The bearing (rad) of the densest cluster of ``usable`` tracks within ``reach`` of
    ``predicted``: for each such track, the tracks within ``band`` of it are counted and the
    count weighted by ``exp(-d²/2σ²)`` (``d``: its distance from ``predicted``); the median
    bearing of the best one's cluster is returned (``predicted`` when there is no track).
    ``offset``: the bearings from ``predicted``, ``wrap_angles(bearing - predicted)``;
    ``extent``: the least and the greatest bearing (NaN: unknown)."""
    idx = np.flatnonzero(usable & (np.abs(offset) <= reach))
    if len(idx) == 0:
        return predicted
    b = bearing[idx]
    # within[i, j]: tracks i and j are within band of each other; column j holds the tracks
    # within band of track j (wrap_angles works element by element, so the wrapped matrix's
    # column is what wrapping b - b[j] gives).
    lo, hi = extent
    within = np.abs(_wrap_within(b[:, None] - b[None, :], lo - hi, hi - lo)) <= band
    counts = within.sum(axis=1)
    d = offset[idx]
    score = counts * np.exp(-0.5 * (d / max(sigma, 1e-6)) ** 2)
    near = b[within[:, int(np.argmax(score))]]
    return float(predicted + wrap_angle(fast_median(near) - predicted))
