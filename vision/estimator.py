"""The loom estimator: camera frames and odometry in, :class:`contract.percept.Percept` out.

    est = LoomEstimator(intrinsics, mount="forward", landmarks={"b": (4.0, 1.5, 0.12)})
    percept = est.update(rgb, odometry)      # once per frame
    est.last                                 # the frame's details (tracks, votes), for overlays

Per frame: the leader is detected by colour (when a :class:`~vision.leader.LeaderAppearance` is
given) and its pixels are kept out of feature detection; the tracker (:mod:`vision.tracks`)
follows FAST/AGAST/ORB keypoints with Lucas-Kanade and re-associates them with FREAK;
:mod:`vision.loom` turns each track into a derotated time-to-transit and loom;
:mod:`vision.voting` votes them per vertical image strip; :mod:`vision.regions` gives five
vertical bands a robust time-to-transit each; :mod:`vision.landmarks` associates them
with the remembered landmarks by predicted bearing and votes per landmark; :mod:`vision.leader`
estimates the leader's ``r_x``, ``α`` and virtual loom.

The odometry is not trusted as it is: a :class:`~vision.localization.PoseFilter` dead-reckons
with it and the images correct it (docs/math.md, "Vision-corrected pose"). Each frame the
filter predicts the pose; the tracks are derotated with the odometry yaw rate less the filter's
bias estimate, and the rotational flow left over (the visual compass) updates that bias; the
landmarks are looked for around the bearings the filter predicts, in windows as wide as its
uncertainty; each landmark measured updates the filter with its bearing and ``τ``, unless the
innovation is beyond ``gate_sigma`` standard deviations (then the percept is invalid,
"inconsistent with memory"). :attr:`LoomEstimator.pose_estimate` is the corrected pose, from
which the landmarks the images did not measure are dead-reckoned
(``trials.sim.perception.dead_reckon_unmeasured``). ``EstimatorConfig(correct_pose=False)``
trusts the odometry instead (the pose filter off: what the images measure steers, but memory
follows the odometry).

Inputs (validated in :mod:`vision.inputs`; a bad one raises
:class:`~vision.errors.VisionInputError`):

- ``frame``: an ``(height, width, 3)`` uint8 RGB array (or RGBA, or ``(height, width)`` gray),
  or an object with an ``rgb`` attribute such as ``robots.camera.Frame``. Its size must match the
  intrinsics.
- ``odometry``: an object with ``t`` (s), ``v`` (m/s) and ``omega`` (rad/s; ``speed`` and
  ``yaw_rate`` are accepted too), and for landmark association the integrated pose ``x``, ``y``
  (m), ``theta`` (rad), e.g. ``robots.odometry.Odometry``. With a pose, the speed and yaw rate
  of a frame are those of the pose increment since the previous frame (an encoder's
  instantaneous reading is noisier); without one the estimator integrates a pose from ``v``
  and ``omega`` along exact arcs, starting at ``(0, 0, 0)``. ``t`` must increase from frame to
  frame.

Everything returned is finite: a feature-poor frame (blank wall, black image) gives invalid
landmark percepts and no leader, never NaN and never an exception.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.checks import check_int
from contract.percept import LandmarkPercept, LeaderPercept, Percept
from vision.errors import VisionConfigError
from vision.inputs import OdometrySample, read_image, read_odometry
from vision.landmarks import (
    LandmarkAssociator,
    LandmarkConfig,
    LandmarkVote,
    RememberedLandmark,
    parse_landmarks,
)
from vision.leader import LeaderAppearance, LeaderBlob, LeaderConfig, LeaderDetector, LeaderTracker
from vision.localization import (
    PoseEstimate,
    PoseFilter,
    PoseFilterConfig,
    compass_residual,
)
from vision.loom import (
    ForwardFlow,
    LoomConfig,
    TrackFit,
    TrackLoom,
    TrackStatus,
    derotate_fit,
    empty_track_loom,
    fit_tracks,
    forward_flow,
)
from vision.regions import RegionConfig, region_taus
from vision.tracks import Tracker, TrackerConfig, shifted
from vision.view import CameraView
from vision.voting import LazyRegionVotes, LazyVote, Vote, VotingConfig

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class EstimatorConfig:
    """All settings of the estimator.

    Attributes:
        tracker, loom, voting, landmarks, leader: the stages' settings.
        n_regions: vertical image strips voted separately (Fig. 12c).
        leader_margin_px: margin around the leader's box kept free of features.
        pose: the pose filter's noise model.
        correct_pose: correct the odometry pose with the images (pose filter and visual
            compass); False takes the odometry pose as it is.
        region_tau: region time-to-transit of five vertical bands (:mod:`vision.regions`);
            None reports none.
    """

    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    loom: LoomConfig = field(default_factory=LoomConfig)
    voting: VotingConfig = field(default_factory=VotingConfig)
    landmarks: LandmarkConfig = field(default_factory=LandmarkConfig)
    leader: LeaderConfig = field(default_factory=LeaderConfig)
    n_regions: int = 8
    leader_margin_px: int = 4
    pose: PoseFilterConfig = field(default_factory=PoseFilterConfig)
    correct_pose: bool = True
    region_tau: RegionConfig | None = field(default_factory=RegionConfig)

    def __post_init__(self) -> None:
        for name, kind in (("tracker", TrackerConfig), ("loom", LoomConfig),
                           ("voting", VotingConfig), ("landmarks", LandmarkConfig),
                           ("leader", LeaderConfig), ("pose", PoseFilterConfig)):
            if not isinstance(getattr(self, name), kind):
                raise VisionConfigError(f"{name} must be a {kind.__name__}, got "
                                        f"{getattr(self, name)!r}")
        if not (self.region_tau is None or isinstance(self.region_tau, RegionConfig)):
            raise VisionConfigError(f"region_tau must be a RegionConfig or None, got "
                                    f"{self.region_tau!r}")
        check_int("n_regions", self.n_regions, error=VisionConfigError, ge=1, le=4096)
        check_int("leader_margin_px", self.leader_margin_px, error=VisionConfigError, ge=0)
        if not isinstance(self.correct_pose, bool):
            raise VisionConfigError(f"correct_pose must be True or False, got "
                                    f"{self.correct_pose!r}")


class VisionFrame(NamedTuple):
    """Everything the estimator computed for one frame (for overlays, logs and tests).

    Attributes:
        index: frame number since construction or :meth:`LoomEstimator.reset`.
        odometry: the parsed odometry.
        tracks: per-track results (:class:`vision.loom.TrackLoom`).
        history: (N, H, 2) pixel history of the tracks.
        overall_vote: the vote over every voting track, computed on first use (it feeds only
            overlays and logs): :attr:`overall`.
        regions: one vote per vertical strip (a sequence computed on first use).
        landmarks: one :class:`vision.landmarks.LandmarkVote` per remembered landmark.
        leader_blob: the leader detection, or None.
        percept: the percept returned.
    """

    index: int
    odometry: OdometrySample
    tracks: TrackLoom
    history: NDArray[np.float32]
    overall_vote: LazyVote
    regions: Sequence[Vote]
    landmarks: list[LandmarkVote]
    leader_blob: LeaderBlob | None
    percept: Percept

    @property
    def overall(self) -> Vote:
        """The vote over every voting track."""
        return self.overall_vote.vote


class LoomEstimator:
    """Images in, percepts out (see the module docstring).

    Args:
        intrinsics: any object with ``fx, fy, cx, cy, width, height`` (px).
        mount: ``"forward"``, ``"left"``, ``"right"`` or a mount object (``robots.camera.
            CameraMount``), or a ready :class:`vision.view.CameraView` (then ``intrinsics`` may
            be None).
        landmarks: remembered landmarks, ``id -> (x, y)`` or ``(x, y, radius)`` in world m.
        leader: the leader's appearance; None disables the leader percept.
        config: settings.
    """

    def __init__(self, intrinsics: Any, mount: Any = "forward",
                 landmarks: Mapping[str, Any] | None = None,
                 leader: LeaderAppearance | None = None,
                 config: EstimatorConfig | None = None) -> None:
        self.view = mount if isinstance(mount, CameraView) else CameraView.from_camera(
            intrinsics, mount)
        if not (config is None or isinstance(config, EstimatorConfig)):
            raise VisionConfigError(f"config must be an EstimatorConfig or None, got {config!r}")
        self.config = config if config is not None else EstimatorConfig()
        self.landmarks: tuple[RememberedLandmark, ...] = parse_landmarks(landmarks)
        self.tracker = Tracker(self.config.tracker)
        self._associator = LandmarkAssociator(self.view, self.landmarks, self.config.voting,
                                              self.config.landmarks)
        self.leader_appearance = leader
        self._detector = LeaderDetector(leader, self.config.leader) if leader else None
        self._leader = LeaderTracker(self.view, leader, self.config.leader) if leader else None
        self._window_checked = False
        self.reset()

    def reset(self) -> None:
        """Forget tracks, odometry history and the leader; the next frame starts afresh."""
        self.tracker.reset()
        if self._leader is not None:
            self._leader.reset()
        h = self.config.tracker.history
        self._speeds = np.full(h, np.nan)
        self._yaw_rates = np.full(h, np.nan)
        self._pose: tuple[float, float, float] | None = None
        self._t_last: float | None = None
        self._index = 0
        self.last: VisionFrame | None = None
        self.filter: PoseFilter | None = None
        self.pose_estimate: PoseEstimate | None = None

    # --- input --------------------------------------------------------------------------------

    def _image(self, frame: Any) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
        return read_image(frame, self.view.width, self.view.height)

    def _check_fit_window(self, times: NDArray[np.float64]) -> None:
        """Once the tracker's history is full: warn if it holds fewer frames than the loom fit
        window would use, which would then be cut short without a word (the history is a
        number of frames, the window a time, and which is longer depends on the frame rate).
        The window holds the frames up to ``fit_window_s`` old (``vision.loom``'s test), so
        ``floor(fit_window_s / step) + 1`` of them at a steady rate."""
        self._window_checked = True
        span = float(times[-1] - times[0])
        step = float(np.median(np.diff(times)))
        window = self.config.loom.fit_window_s
        needed = math.floor((window + 1e-9) / step) + 1
        if len(times) < needed:
            logger.warning(
                "vision.loom.fit_window_s is %.3g s but vision.tracker.history keeps %d frames, "
                "%.3g s at this camera's %.3g Hz: the loom fits use %.3g s; set "
                "vision.tracker.history to at least %d", window, len(times), span, 1.0 / step,
                span, needed)

    def _odometry(self, odometry: Any) -> OdometrySample:
        return read_odometry(odometry, self._pose, self._t_last)

    # --- the frame ----------------------------------------------------------------------------

    def update(self, frame: Any, odometry: Any) -> Percept:
        """Process one frame with its odometry reading; returns the frame's percept."""
        gray, rgb = self._image(frame)
        odo = self._odometry(odometry)
        cfg = self.config
        blob = None
        exclude = None
        if self._detector is not None and rgb is not None:
            blob = self._detector.detect(rgb)
            if blob is not None:
                exclude = np.zeros(gray.shape, bool)
                x, y, w, h = blob.bbox
                m = cfg.leader_margin_px
                exclude[max(0, y - m):y + h + m, max(0, x - m):x + w + m] = True
        table = self.tracker.update(gray, odo.t, exclude)
        if not self._window_checked and np.isfinite(table.times[0]):
            self._check_fit_window(table.times)
        self._speeds = shifted(self._speeds, odo.v)
        self._yaw_rates = shifted(self._yaw_rates, odo.omega)
        filt = self._predict(odo)
        fit = fit_tracks(self.view, table.ids, table.history, table.times, self._speeds,
                         cfg.loom) if len(table) else None
        if filt is None or fit is None:
            tl = self._track_loom(fit, exclude, filt)
        else:
            tl = self._compass(filt, fit, exclude, odo)
        voting = tl.voting
        overall = LazyVote(tl.loom[voting], cfg.voting)
        regions = LazyRegionVotes(tl.points[voting, 0], tl.loom[voting], self.view.width,
                                  cfg.n_regions, cfg.voting)
        pose = (odo.x, odo.y, odo.theta) if filt is None else tuple(float(v) for v in filt.x[:3])
        lm_percepts: dict[str, LandmarkPercept] = {}
        lm_votes: list[LandmarkVote] = []
        if self.landmarks:
            std = None if filt is None else (lambda i: filt.bearing_std(
                (self.landmarks[i].x, self.landmarks[i].y), self.view.offset_m[:2]))
            lm_percepts, lm_votes = self._associator.percepts(tl, pose, odo.v, std)
            if filt is not None:
                lm_percepts = self._correct(filt, lm_percepts, lm_votes, odo.v)
        omega = odo.omega
        if filt is not None:
            self.pose_estimate = filt.estimate(odo.t, odo.v, odo.omega)
            pose = (self.pose_estimate.x, self.pose_estimate.y, self.pose_estimate.theta)
            omega = self.pose_estimate.omega
        else:
            self.pose_estimate = PoseEstimate(odo.t, odo.x, odo.y, odo.theta, odo.v, odo.omega,
                                              0.0, 0.0, 0.0)
        leader: LeaderPercept | None = None
        if self._leader is not None:
            leader = self._leader.update(blob, odo.t, odo.v, omega, pose)
        bands = {} if cfg.region_tau is None else region_taus(tl, self.view, cfg.region_tau)
        percept = Percept(t=odo.t, speed=odo.v, yaw_rate=omega, landmarks=lm_percepts,
                          leader=leader, regions=bands)
        self.last = VisionFrame(self._index, odo, tl, table.history, overall, regions, lm_votes,
                                blob, percept)
        self._pose = (odo.x, odo.y, odo.theta)
        self._t_last = odo.t
        self._index += 1
        return percept

    # --- the pose filter ----------------------------------------------------------------------

    def _predict(self, odo: OdometrySample) -> PoseFilter | None:
        """Start or advance the pose filter with the odometry increment since the last frame
        (``v dt`` and ``ω dt``: :meth:`_odometry` derived ``v`` and ``ω`` from that increment)."""
        if not self.config.correct_pose:
            return None
        if self.filter is None or self._t_last is None:
            self.filter = PoseFilter((odo.x, odo.y, odo.theta), self.config.pose)
            return self.filter
        dt = odo.t - self._t_last
        self.filter.predict(odo.v * dt, odo.omega * dt, dt)
        return self.filter

    def _track_loom(self, fit: TrackFit | None, exclude: NDArray[np.bool_] | None,
                    filt: PoseFilter | None, bias: float | None = None,
                    flow: ForwardFlow | None = None) -> TrackLoom:
        """Per-track loom (:func:`vision.loom.track_loom` from the tracks' line fits ``fit``,
        None for no tracks), derotated with the odometry yaw rates less the estimated bias
        (``bias``, default the filter's); ``flow``: their :func:`vision.loom.forward_flow`."""
        if fit is None:
            return empty_track_loom()
        if bias is None and filt is not None:
            bias = float(filt.x[3])
        yaw = self._yaw_rates if bias is None else self._yaw_rates - bias
        tl = derotate_fit(self.view, fit, yaw, self.config.loom, flow)
        if exclude is not None and len(tl.ids):
            on = self._excluded(tl, exclude)
            status = tl.status.copy()
            status[on] = TrackStatus.INCONSISTENT
            tl = tl._replace(status=status, fit_ok=tl.fit_ok & ~on, flow_ok=tl.flow_ok & ~on)
        return tl

    def _compass(self, filt: PoseFilter, fit: TrackFit, exclude: NDArray[np.bool_] | None,
                 odo: OdometrySample) -> TrackLoom:
        """Update the filter's bias with the visual compass; the tracks derotated again when it
        moved by more than 0.003 rad/s. A side camera's compass reads only while driving
        straight (``side_compass_max_turn``). A forward camera's compass reads the flow
        derotated with the filter's bias (:func:`vision.loom.forward_flow`), which is finished
        only when the bias stays (the same result, without a derotation thrown away)."""
        bias = float(filt.x[3])
        tl, flow = None, None
        if self.view.kind == "forward":
            flow = forward_flow(self.view, fit, self._yaw_rates - bias, self.config.loom)
            fit_ok = flow.fit_ok
            if exclude is not None:
                fit_ok = fit_ok & ~self._excluded(fit, exclude)
            reading = compass_residual(fit.q_mean, flow.cross_flow, self.view.f, fit_ok)
        else:
            tl = self._track_loom(fit, exclude, filt)
            if abs(odo.omega - bias) >= self.config.pose.side_compass_max_turn:  # turning
                return tl
            reading = compass_residual(tl.q, tl.cross_flow, self.view.f, tl.fit_ok)
        if reading.n and filt.update_compass(reading.residual, reading.std, odo.v) and abs(
                reading.residual) > 0.003:
            return self._track_loom(fit, exclude, filt)
        return tl if tl is not None else self._track_loom(fit, exclude, filt, bias, flow)

    @staticmethod
    def _excluded(tl: TrackLoom | TrackFit, exclude: NDArray[np.bool_] | None
                  ) -> NDArray[np.bool_]:
        """Tracks inside the excluded (leader) pixels."""
        if exclude is None or not len(tl.ids):
            return np.zeros(len(tl.ids), bool)
        pts = tl.points.astype(np.int64)
        h, w = exclude.shape
        return exclude[pts[:, 1].clip(0, h - 1), pts[:, 0].clip(0, w - 1)]

    def _correct(self, filt: PoseFilter, percepts: dict[str, LandmarkPercept],
                 votes: list[LandmarkVote], v_odo: float) -> dict[str, LandmarkPercept]:
        """Update the filter with every measured landmark, nearest first; a measurement whose
        innovation fails the gate leaves its percept invalid."""
        offset = self.view.offset_m[:2]
        order = []
        for lm, vote in zip(self.landmarks, votes, strict=True):
            p = percepts.get(lm.id)
            if p is None or not p.valid or vote.measured_bearing is None:
                continue
            a, c, _, _ = filt.landmark_geometry((lm.x, lm.y), offset)
            order.append((math.hypot(a, c), lm, vote, p))
        out = dict(percepts)
        pc = self.config.pose
        window = math.radians(self.config.landmarks.window_deg)
        lo, hi = self.view.bearing_limits()
        for rng, lm, vote, p in sorted(order, key=lambda item: item[0]):
            inside = lo + pc.edge_margin_rad <= vote.predicted_bearing <= hi - pc.edge_margin_rad
            near = (rng <= pc.max_update_range_m and inside
                    and lm.radius >= pc.bearing_min_radius_m)
            std = pc.bearing_std_rad + pc.band_fraction * (vote.half_width + window)
            xy = (lm.x, lm.y)
            if not filt.update_tau(xy, p.time_to_transit, v_odo, apply=False):
                out[lm.id] = replace(p, valid=False, reason="tau inconsistent with memory")
            elif not filt.update_bearing(xy, offset, vote.measured_bearing, std, apply=near):
                out[lm.id] = replace(p, valid=False, reason="bearing inconsistent with memory")
            elif not filt.update_tau(xy, p.time_to_transit, v_odo, apply=near and (
                    lm.radius >= pc.tau_min_radius_m and p.support >= pc.tau_min_support)):
                out[lm.id] = replace(p, valid=False, reason="tau inconsistent with memory")
        return out
