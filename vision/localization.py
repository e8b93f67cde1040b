"""Memory corrected by the images: a pose filter driven by landmark sightings and a visual
compass (docs/math.md, "Vision-corrected pose").

The controller remembers where its landmarks are in the world; to perceive one that the camera
does not see right now it needs its own pose, and wheel odometry drifts (a heading-rate bias of a
few hundredths of a rad/s turns into metres at the far end of the corridor). :class:`PoseFilter`
is an extended Kalman filter over

    X = (x, y, θ, b)

the vehicle's planar pose in the odometry's world frame and the odometry's yaw-rate bias ``b``
(rad/s: ``ω_odo = ω + b``). Between frames it dead-reckons with the odometry increments,
corrected by ``b``; its covariance ``P`` grows with the distance and time travelled (a speed
scale error of the odometry is part of the distance noise). Two kinds of image evidence correct
it:

- the **visual compass**: the rotational image flow that derotation with the corrected odometry
  yaw rate left behind (:func:`compass_residual`) measures ``b`` directly;
- the **bearing** ``η`` of an associated landmark from the camera (landmarks within
  ``max_update_range_m`` and not at the image border);
- its **time-to-transit** against the prediction ``τ̂ = â / v_odo`` (``â``: distance along
  ``x_f``), only where it is reliable: ``τ`` inside ``tau_range_s``, a trunk of radius at least
  ``tau_min_radius_m`` (a thin vine's loom is easily taken over by the background behind it)
  with at least ``tau_min_support`` supporting tracks.

Every measurement is gated by its innovation's Mahalanobis distance, so the gate is wide when
the pose is uncertain and narrow after a confirmed sighting; :meth:`PoseFilter.bearing_std` gives
the association window of :mod:`vision.landmarks` the same property.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.angles import wrap_angle
from contract.checks import check_number
from vision.errors import VisionConfigError
from vision.voting import fast_median

FloatArray = NDArray[np.float64]
_X, _Y, _TH, _B = range(4)


@dataclass(frozen=True)
class PoseFilterConfig:
    """Noise model of the filter (one standard deviation each).

    Attributes:
        position_std0_m, heading_std0_rad: initial pose uncertainty.
        bias_std0: prior of the odometry yaw-rate bias ``b`` (rad/s).
        speed_noise: white speed noise (m/s per √Hz: variance ``speed_noise² dt`` per step).
        distance_noise: distance noise per metre travelled (variance ``distance_noise² |ds|``
            m² per step): the odometry's speed scale error and wheel slip.
        turn_noise: white heading noise (rad/√s), e.g. wheel slip.
        bias_walk: random walk of ``b`` (rad/s/√s).
        compass_std_floor: smallest standard deviation of a compass measurement (rad/s).
        correlation_frames: consecutive frames see the same features, so their measurement
            errors are correlated: each frame's measurement counts as ``1 / correlation_frames``
            of an independent one (its variance is multiplied by this number in the update,
            not in the gate).
        bearing_std_rad: bearing measurement noise (rad), added to ``band_fraction`` of the
            association band (the trunk's apparent half-width plus the fixed window): the
            measured centre is the middle of the supporting features' extent, which need not
            cover the whole silhouette and may reach just beside it.
        band_fraction: see ``bearing_std_rad``.
        side_compass_max_turn: a side camera's compass reads only while the corrected yaw
            rate is below this (rad/s): its vertical-flow model holds for straight driving,
            and in turns it was measured off by a tenth of the turn rate.
        max_update_range_m: landmarks predicted farther than this measure the filter's
            innovation (for the gate) but do not update it.
        edge_margin_rad: nor do landmarks predicted closer than this to the edge of the field
            of view (a trunk cut by the image border has its features on one side).
        tau_rel_std, tau_abs_std_s: τ measurement noise ``rel·|τ| + abs`` (s).
        tau_range_s: only a measured τ inside this range (s) updates the state (beyond, the
            loom is too small to resolve; it is still gated).
        tau_min_radius_m, tau_min_support: nor does the τ of a landmark thinner than this (m)
            or with fewer supporting tracks (the estimator applies both).
        bearing_min_radius_m: nor does the bearing of a landmark thinner than this (m): a
            thin vine's few features are easily outnumbered by the background's inside its
            window, and a bearing biased by a few degrees, frame after frame, drags the
            heading (measured: the 5 cm vine of the default corridor, docs/math.md). Such a
            landmark is still gated and its percept still measured.
        min_speed: below this odometry speed (m/s), e.g. while starting from rest, τ is not
            checked and the compass does not update the filter (``τ = a / v`` is meaningless
            there, and the body's pitching while it accelerates moves the image).
        gate_sigma: updates whose innovation lies beyond this many standard deviations are
            rejected.
    """

    position_std0_m: float = 0.05
    heading_std0_rad: float = 0.01
    bias_std0: float = 0.05
    speed_noise: float = 0.03
    distance_noise: float = 0.05
    turn_noise: float = 0.01
    bias_walk: float = 0.0005
    compass_std_floor: float = 0.003
    correlation_frames: float = 10.0
    bearing_std_rad: float = 0.008
    band_fraction: float = 0.8
    tau_rel_std: float = 0.15
    tau_abs_std_s: float = 0.05
    max_update_range_m: float = 8.0
    side_compass_max_turn: float = 0.05
    tau_range_s: tuple[float, float] = (0.3, 5.0)
    tau_min_radius_m: float = 0.1
    tau_min_support: int = 8
    bearing_min_radius_m: float = 0.1
    edge_margin_rad: float = 0.05
    min_speed: float = 0.2
    gate_sigma: float = 3.0

    def __post_init__(self) -> None:
        lo, hi = self.tau_range_s
        if not 0.0 <= lo < hi:
            raise VisionConfigError(f"pose filter tau_range_s must be (low, high) with "
                                    f"0 <= low < high, got {self.tau_range_s!r}")
        for f in fields(self):
            if f.name == "tau_range_s":
                continue
            check_number(f"pose filter {f.name}", getattr(self, f.name),
                         error=VisionConfigError, gt=0)


class PoseEstimate(NamedTuple):
    """The filter's pose as the dead reckoning of unmeasured landmarks reads it.

    Attributes:
        t: time (s).  x, y, theta: pose (m, m, rad).  v: corrected speed (m/s).
        omega: corrected yaw rate (rad/s).  bias: estimated yaw-rate bias ``b`` (rad/s).
        position_std_m: ``√(σ_x² + σ_y²)``.  heading_std_rad: ``σ_θ``.
    """

    t: float
    x: float
    y: float
    theta: float
    v: float
    omega: float
    bias: float
    position_std_m: float
    heading_std_rad: float


class PoseFilter:
    """Extended Kalman filter over the pose and the odometry's yaw-rate bias (module docstring).

    Args:
        pose: initial ``(x, y, θ)``.
        config: noise model.
    """

    def __init__(self, pose: tuple[float, float, float],
                 config: PoseFilterConfig | None = None) -> None:
        self.config = config if config is not None else PoseFilterConfig()
        c = self.config
        self.x = np.array([pose[0], pose[1], pose[2], 0.0], float)
        self.P = np.diag([c.position_std0_m ** 2, c.position_std0_m ** 2,
                          c.heading_std0_rad ** 2,
                          c.bias_std0 ** 2])
        self.rejected = 0

    # -- prediction ------------------------------------------------------------------------

    def predict(self, ds_odo: float, dtheta_odo: float, dt: float) -> None:
        """Dead-reckon over one frame interval: odometry travelled ``ds_odo`` (m, signed) and
        turned by ``dtheta_odo`` (rad) in ``dt`` (s)."""
        if not dt > 0.0:
            return
        c = self.config
        x, y, th, b = self.x.tolist()
        ds = ds_odo
        dth = dtheta_odo - b * dt
        tm = th + 0.5 * dth
        cm, sm = math.cos(tm), math.sin(tm)
        self.x = np.array([x + ds * cm, y + ds * sm, wrap_angle(th + dth), b])
        F = np.eye(4)
        F[_X, _TH], F[_Y, _TH] = -ds * sm, ds * cm
        F[_X, _B], F[_Y, _B] = 0.5 * dt * ds * sm, -0.5 * dt * ds * cm
        F[_TH, _B] = -dt
        G = np.zeros((4, 3))  # noise inputs: distance, heading, bias walk
        G[_X, 0], G[_Y, 0] = cm, sm
        G[_X, 1], G[_Y, 1] = -0.5 * ds * sm, 0.5 * ds * cm
        G[_TH, 1] = 1.0
        G[_B, 2] = 1.0
        Q = np.zeros((3, 3))  # (np.diag of the three variances)
        Q[0, 0] = c.speed_noise ** 2 * dt + c.distance_noise ** 2 * abs(ds)
        Q[1, 1] = c.turn_noise ** 2 * dt
        Q[2, 2] = c.bias_walk ** 2 * dt
        self.P = F @ self.P @ F.T + G @ Q @ G.T

    # -- measurements ----------------------------------------------------------------------

    def _update(self, innovation: float, H: FloatArray, r_var: float, wrap: bool = False,
                apply: bool = True) -> bool:
        """Gate the innovation with the measurement's own variance ``r_var``; when it passes
        and ``apply``, update the state with that variance times ``correlation_frames``.
        Returns whether it passed."""
        hph = float(H @ self.P @ H)
        nu = wrap_angle(innovation) if wrap else innovation
        if nu * nu > self.config.gate_sigma ** 2 * (hph + r_var):
            self.rejected += 1
            return False
        if not apply:
            return True
        r = r_var * self.config.correlation_frames
        K = self.P @ H / (hph + r)
        self.x = self.x + K * nu
        self.x[_TH] = wrap_angle(self.x[_TH])
        # (np.outer(K, H) is K[:, None] * H[None, :], without its Python wrapper)
        IKH = np.eye(4) - K[:, None] * H[None, :]
        self.P = IKH @ self.P @ IKH.T + r * (K[:, None] * K[None, :])
        return True

    def update_compass(self, residual: float, residual_std: float, v_odo: float) -> bool:
        """The visual compass saw ``residual = b - b̂`` (rad/s) left in the derotated flow (the
        flow was derotated with ``ω_odo - b̂``), with standard deviation ``residual_std``,
        while the odometry reported speed ``v_odo``."""
        if not v_odo >= self.config.min_speed:
            return False
        H = np.zeros(4)
        H[_B] = 1.0
        std = max(residual_std, self.config.compass_std_floor)
        return self._update(residual, H, std * std)

    def landmark_geometry(self, xy: tuple[float, float], offset: tuple[float, float]
                          ) -> tuple[float, float, float, float]:
        """Predicted ``(a, c, a_cam, c_cam)`` of a landmark at world ``xy``: body-frame
        coordinates and those from the camera at body ``offset (d_x, d_y)``."""
        x, y, th = self.x[:3].tolist()  # (floats: the same arithmetic as numpy's scalars)
        dx, dy = xy[0] - x, xy[1] - y
        ct, st = math.cos(th), math.sin(th)
        a, c = dx * ct + dy * st, -dx * st + dy * ct
        return a, c, a - offset[0], c - offset[1]

    def _bearing_jacobian(self, xy: tuple[float, float], offset: tuple[float, float]
                          ) -> tuple[float, FloatArray]:
        a, c, ac, cc = self.landmark_geometry(xy, offset)
        rho2 = max(ac * ac + cc * cc, 1e-12)
        # η = atan2(cc, ac); (ac, cc) = Rᵀ(θ)(L - p) - d, so ∂(ac, cc)/∂θ = (c, -a): the rows
        # da = (-cos θ, -sin θ, c, 0) and dc = (sin θ, -cos θ, -a, 0) give
        # H = (ac dc - cc da) / ρ², element by element in floats (as numpy would).
        ct, st = math.cos(self.x[_TH]), math.sin(self.x[_TH])
        H = np.array([(ac * st - cc * -ct) / rho2, (ac * -ct - cc * -st) / rho2,
                      (ac * -a - cc * c) / rho2, (ac * 0.0 - cc * 0.0) / rho2])
        return math.atan2(cc, ac), H

    def bearing_std(self, xy: tuple[float, float], offset: tuple[float, float]) -> float:
        """Standard deviation (rad) of the predicted camera bearing of a landmark at ``xy``
        that the pose uncertainty alone causes."""
        _, H = self._bearing_jacobian(xy, offset)
        return math.sqrt(max(float(H @ self.P @ H), 0.0))

    def update_bearing(self, xy: tuple[float, float], offset: tuple[float, float],
                       bearing: float, std: float, apply: bool = True) -> bool:
        """A landmark at world ``xy`` was seen at camera bearing ``bearing`` (rad, ±``std``).
        Returns whether it passed the gate; ``apply=False`` only gates."""
        predicted, H = self._bearing_jacobian(xy, offset)
        return self._update(bearing - predicted, H, std * std, wrap=True, apply=apply)

    def update_tau(self, xy: tuple[float, float], tau: float, v_odo: float,
                   apply: bool = True) -> bool:
        """A landmark at world ``xy`` was measured at time-to-transit ``tau`` (s) while the
        odometry reported speed ``v_odo``; the prediction is ``τ̂ = â / v_odo``. Returns
        whether it passed the gate (the pose's uncertainty included); the state is updated
        only with ``apply`` and ``tau`` inside ``tau_range_s``. While the speed is below
        ``min_speed`` nothing is checked (True)."""
        c = self.config
        if not v_odo >= c.min_speed:
            return True
        a, c_lat, _, _ = self.landmark_geometry(xy, (0.0, 0.0))
        th = self.x[_TH]
        H = np.array([-math.cos(th), -math.sin(th), c_lat, 0.0]) / v_odo
        # (scaled by the predicted τ̂, not the measured τ: a τ measured on the background
        # behind a trunk, too large, would otherwise widen its own gate)
        std = c.tau_rel_std * abs(a / v_odo) + c.tau_abs_std_s
        apply = apply and c.tau_range_s[0] < tau < c.tau_range_s[1]
        return self._update(tau - a / v_odo, H, std * std, apply=apply)

    # -- output ----------------------------------------------------------------------------

    def estimate(self, t: float, v_odo: float, omega_odo: float) -> PoseEstimate:
        """The current estimate with the odometry's ``ω`` corrected."""
        x, y, th, b = (float(v) for v in self.x)
        return PoseEstimate(t, x, y, th, v_odo, omega_odo - b, b,
                            math.sqrt(max(self.P[_X, _X] + self.P[_Y, _Y], 0.0)),
                            math.sqrt(max(self.P[_TH, _TH], 0.0)))


class CompassReading(NamedTuple):
    """What the visual compass measured: ``residual`` (rad/s), its standard deviation and the
    number of tracks used (0: no measurement)."""

    residual: float
    std: float
    n: int


def compass_residual(q: FloatArray, cross_flow: FloatArray, f: float,
                     usable: NDArray[np.bool_], min_abs_q_px: float = 15.0,
                     min_tracks: int = 8) -> CompassReading:
    """The yaw rate left in a forward camera's derotated flow (docs/math.md).

    After derotation with a yaw rate off by ``δ`` (the one used minus the true one), a static
    feature's flow is its radial translational flow plus ``δ (f + s²/f, s q/f)``, so the cross
    product with the offset from the focus of expansion is ``x q̇ - q ṡ = -δ q f`` (``x ≈ s``).
    Each track with ``|q| >= min_abs_q_px`` gives ``δ_i = -(x q̇ - q ṡ)_i / (q_i f)``; the
    median over the ``usable`` tracks is the reading, ``1.4826 MAD / √n`` its standard
    deviation. Fewer than ``min_tracks`` such tracks give no reading (``n = 0``).

    Args:
        q: vertical offsets (px).  cross_flow: ``x q̇ - q ṡ`` (px²/s,
            :attr:`vision.loom.TrackLoom.cross_flow`).  f: focal length (px).
        usable: tracks to use.
    """
    m = usable & (np.abs(q) >= min_abs_q_px)
    n = int(np.count_nonzero(m))
    if n < min_tracks:
        return CompassReading(0.0, 0.0, 0)
    delta = -cross_flow[m] / (q[m] * f)
    med = fast_median(delta)
    mad = fast_median(np.abs(delta - med))
    return CompassReading(med, 1.4826 * mad / math.sqrt(n), n)
