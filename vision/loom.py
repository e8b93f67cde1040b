"""Per-track time-to-transit and loom from image motion (docs/math.md), vectorised over tracks.

For every live track, from its pixel history over the last ``fit_window_s`` seconds:

1. **Offset.** Each observation becomes a body-frame ray (:class:`vision.view.CameraView`) and
   docs/math.md's image offset ``s`` (``f c / a`` forward, ``f a / c`` sideways) plus the vertical
   offset ``q`` (``f h / a`` forward).
2. **Rate.** A least-squares line through ``s(t)`` (and ``q(t)``) gives the offsets ``s̄, q̄`` at
   the window's mean time ``t̄`` and their rates ``ṡ, q̇``; the RMS residual measures consistency.
3. **Derotation.** The image motion the odometry yaw rate ``ω̄`` (window mean) would cause is
   removed: ``ṡ -= rotational_flow_forward(s̄, f, ω̄)`` and ``q̇ -=
   rotational_flow_forward_vertical(...)`` (``rotational_flow_side`` for a side camera). The
   camera sits ``offset_m`` from the body origin, so rotation also moves it sideways at
   ``ω d_x``; for a forward camera this shifts the focus of expansion to
   ``s_foe = f ω d_x / (v - ω d_y)``, which is subtracted from ``s̄``.
4. **τ and λ.** Forward camera: the radial offset from the focus of expansion
   ``r = |(s̄ - s_foe, q̄)|`` obeys ``τ = r / ṙ`` exactly as ``s`` does in docs/math.md (both image
   coordinates scale as ``1 / a``), so ``τ = tau_from_image_forward(r, ṙ)`` uses every direction
   of motion and features straight above or below the principal point work too. A line fit to
   the hyperbola ``s ∝ 1/(τ̄ - t)`` over-estimates the loom by ``(A - M) λ²`` (``A = Σδ⁴/Σδ²``,
   ``M = mean δ²`` of the window's time offsets ``δ``); that bias is divided out. Side camera:
   ``τ = tau_from_image_side(s̄, ṡ)`` (``s`` is linear in time, no bias) and the lateral distance
   ``|c| = v f / |ṡ|`` (``lateral_over_speed_side``).
5. **To now and to the body origin.** ``τ`` at ``t̄`` is carried to the current frame with
   ``τ̇ = -1 + ω c / v``, turned into a camera distance ``a = v τ`` and moved to the body origin
   (``a + d_x``), so the result is the vehicle's time-to-transit ``τ = (a + d_x) / v`` and
   ``λ = loom_from_tau(τ)``.

Status per track (:class:`TrackStatus`): ``TOO_SHORT`` (fewer than ``min_fit_frames``
observations in the window), ``TOO_SLOW`` (offset or rate too small to resolve, or the vehicle
is not moving), ``INCONSISTENT`` (line-fit residual too large, flow not radial from the focus of
expansion, or ``|λ|`` above ``max_loom``), ``BEHIND`` (``τ < 0``: transited, or for a forward
camera a negative loom from noise), else ``VALID``. Values are always finite.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.checks import check_number
from vision.errors import VisionConfigError
from vision.geometry import (
    TAU_MAX,
    lateral_over_speed_side,
    loom_from_tau,
    rotational_flow_forward,
    rotational_flow_forward_vertical,
    rotational_flow_side,
    tau_from_image_forward,
    tau_from_image_side,
)
from vision.view import CameraView

FloatArray = NDArray[np.float64]


class TrackStatus(IntEnum):
    """Why a track's loom may or may not be used."""

    VALID = 0
    TOO_SHORT = 1
    TOO_SLOW = 2
    BEHIND = 3
    INCONSISTENT = 4


# The codes as plain ints for array work: comparing an int8 array with an IntEnum member (or
# filling one with it) takes several times as long as with an int.
VALID = int(TrackStatus.VALID)
TOO_SHORT = int(TrackStatus.TOO_SHORT)
TOO_SLOW = int(TrackStatus.TOO_SLOW)
BEHIND = int(TrackStatus.BEHIND)
INCONSISTENT = int(TrackStatus.INCONSISTENT)

STATUS_REASON: dict[int, str] = {
    TrackStatus.VALID: "",
    TrackStatus.TOO_SHORT: "too short",
    TrackStatus.TOO_SLOW: "too slow",
    TrackStatus.BEHIND: "behind",
    TrackStatus.INCONSISTENT: "inconsistent",
}


@dataclass(frozen=True)
class LoomConfig:
    """Settings of the per-track loom (see the module docstring).

    Attributes:
        fit_window_s: length of the line fit's window (s).
        min_fit_frames: fewest observations in the window for a rate.
        min_offset_px: smallest offset (forward: radial from the focus of expansion) (px).
        min_rate_px_s: smallest resolvable offset rate (px/s).
        max_residual_px: largest RMS residual of the line fit (px).
        max_tangential_ratio, max_tangential_px_s: forward camera; the flow component across
            the radial direction may not exceed ``ratio * |ṙ| + px_s``.
        max_loom: largest plausible ``|λ|`` (1/s).
        min_speed: slowest vehicle speed with a defined τ (m/s).
        derotate: remove the yaw-rate image motion (switch off only to show what it buys).
        bias_correction: divide out the line fit's hyperbola bias (forward camera).
    """

    fit_window_s: float = 0.27
    min_fit_frames: int = 4
    min_offset_px: float = 8.0
    min_rate_px_s: float = 0.8
    max_residual_px: float = 0.5
    max_tangential_ratio: float = 0.35
    max_tangential_px_s: float = 3.0
    max_loom: float = 10.0
    min_speed: float = 0.02
    derotate: bool = True
    bias_correction: bool = True

    def __post_init__(self) -> None:
        for name in ("fit_window_s", "min_offset_px", "min_rate_px_s", "max_residual_px",
                     "max_loom", "min_speed"):
            check_number(f"loom {name}", getattr(self, name), error=VisionConfigError, gt=0.0)
        # a window longer than a minute is no loom fit (and its frame count overflows)
        check_number("loom fit_window_s", self.fit_window_s, error=VisionConfigError, le=60.0)
        if self.min_fit_frames < 3:
            raise VisionConfigError(f"min_fit_frames must be >= 3, got {self.min_fit_frames!r}")
        if self.max_tangential_ratio < 0 or self.max_tangential_px_s < 0:
            raise VisionConfigError("max_tangential_ratio and max_tangential_px_s must be >= 0")


class TrackLoom(NamedTuple):
    """Per-track results; every array has one row per track and finite values.

    Attributes:
        ids: track ids.
        points: (N, 2) current pixel positions.
        bearing: bearing ``η`` (rad) of the feature from the camera centre, current frame.
        s: image offset ``s̄`` (px) at the window's mean time.
        q: vertical offset ``q̄`` (px, positive up) at the window's mean time.
        s_dot: derotated offset rate ``ṡ`` (px/s).
        rate: forward: radial offset rate ``ṙ``; side: ``ṡ`` (px/s, derotated).
        tau: vehicle time-to-transit (s), ``±TAU_MAX`` where unbounded.
        loom: vehicle loom ``λ = 1/τ`` (1/s).
        lateral: side camera: lateral distance ``c`` (m, positive left) of the feature from the
            body origin; 0 for a forward camera.
        has_lateral: True where ``lateral`` is a measurement.
        status: :class:`TrackStatus` codes (int8).
        cross_flow: forward camera: ``x q̇ - q ṡ`` (px²/s) of the derotated flow about the focus
            of expansion (``x = s̄ - s_foe``); side camera: ``f² q̇ / s̄`` of the derotated
            vertical flow. Either is ``-δ q f`` when the derotation's yaw rate is off by ``δ``
            and zero when it is right (:func:`vision.localization.compass_residual`).
        fit_ok: the track's line fit is usable (enough frames, small residual, the vehicle
            moving), whatever its status says about the flow's direction.
        rms: the line fit's RMS residual (px).
        flow_ok: everything but the residual passes: enough frames, the vehicle moving, the
            offset and rate resolvable, the flow radial (forward camera), ``|λ|`` plausible
            and ``τ > 0``. A near feature's hyperbolic ``s(t)`` leaves a residual a line
            cannot fit; region time-to-transit (:mod:`vision.regions`) accepts such tracks up
            to its own residual limit.
    """

    ids: NDArray[np.int64]
    points: NDArray[np.float32]
    bearing: FloatArray
    s: FloatArray
    q: FloatArray
    s_dot: FloatArray
    rate: FloatArray
    tau: FloatArray
    loom: FloatArray
    lateral: FloatArray
    has_lateral: NDArray[np.bool_]
    status: NDArray[np.int8]
    cross_flow: FloatArray
    fit_ok: NDArray[np.bool_]
    rms: FloatArray = np.empty(0)
    flow_ok: NDArray[np.bool_] = np.empty(0, bool)

    @property
    def voting(self) -> NDArray[np.bool_]:
        """Tracks whose loom may vote: VALID and BEHIND."""
        return (self.status == VALID) | (self.status == BEHIND)


def empty_track_loom() -> TrackLoom:
    """A :class:`TrackLoom` with no tracks."""
    z = np.empty(0)
    return TrackLoom(np.empty(0, np.int64), np.empty((0, 2), np.float32), z, z, z, z, z, z, z,
                     z, np.empty(0, bool), np.empty(0, np.int8), z, np.empty(0, bool))


class TrackFit(NamedTuple):
    """The yaw-rate-independent part of :func:`track_loom` (the line fits and the current
    bearings): :func:`derotate_fit` finishes it for one set of yaw rates, so a second
    derotation (the estimator's visual compass) does not repeat the fits."""

    ids: NDArray[np.int64]
    points: NDArray[np.float32]
    bearing: FloatArray
    k0: int
    mf: FloatArray
    cnt: FloatArray
    safe: FloatArray
    stt: FloatArray
    a4: FloatArray
    s_mean: FloatArray
    q_mean: FloatArray
    s_dot: FloatArray
    q_dot: FloatArray
    rms: FloatArray
    v_bar: FloatArray
    v_now: float
    lag: FloatArray


def track_loom(view: CameraView, ids: NDArray[np.int64], history: NDArray[np.float32],
               times: FloatArray, speeds: FloatArray, yaw_rates: FloatArray,
               config: LoomConfig) -> TrackLoom:
    """Per-track offset, rate, derotation, τ, λ and status (module docstring).

    Args:
        view: the camera.
        ids: (N,) track ids.
        history: (N, H, 2) pixel positions, column ``-1`` the current frame, NaN where unobserved.
        times: (H,) frame times (s), NaN before the first frame.
        speeds, yaw_rates: (H,) odometry ``v`` (m/s) and ``ω`` (rad/s) of those frames.
        config: settings.
    """
    if len(ids) == 0:
        return empty_track_loom()
    return derotate_fit(view, fit_tracks(view, ids, history, times, speeds, config), yaw_rates,
                        config)


def fit_tracks(view: CameraView, ids: NDArray[np.int64], history: NDArray[np.float32],
               times: FloatArray, speeds: FloatArray, config: LoomConfig) -> TrackFit:
    """Steps 1 and 2 of the module docstring (offsets and their line fits) for ``N >= 1``
    tracks, with the arguments of :func:`track_loom`."""
    t_now = float(times[-1])
    v_now = float(speeds[-1])
    with np.errstate(invalid="ignore"):
        in_win = np.isfinite(times) & (t_now - times <= config.fit_window_s + 1e-9)
    cols = np.nonzero(in_win)[0]
    k0 = int(cols[0]) if len(cols) else history.shape[1] - 1
    u = history[:, k0:, 0].astype(np.float64)
    t = times[k0:] - t_now
    t = np.where(np.isfinite(t), t, 0.0)
    w_col = in_win[k0:]
    observed = np.isfinite(u) & w_col[None, :]
    # The rays' components as (N, W) arrays (what view.rays and view.offsets give, without
    # their (N, W, 3) intermediate).
    a, c, h = view.ray_components(np.where(observed, u, 0.0),
                                  np.where(observed, history[:, k0:, 1], 0.0))
    s_all, q_all, ok_off = view.offsets_of(a, c, h)
    m = observed & ok_off
    mf = m.astype(np.float64)
    cnt = mf.sum(axis=1)
    safe = np.maximum(cnt, 1.0)
    t_mean = (mf * t).sum(axis=1) / safe
    dt = np.where(m, t[None, :] - t_mean[:, None], 0.0)
    dt2 = dt * dt
    stt = dt2.sum(axis=1)
    stt_safe = np.where(stt > 0.0, stt, 1.0)
    s_all = np.where(m, s_all, 0.0)
    q_all = np.where(m, q_all, 0.0)
    s_mean = s_all.sum(axis=1) / safe
    q_mean = q_all.sum(axis=1) / safe
    s_dot = (dt * s_all).sum(axis=1) / stt_safe
    q_dot = (dt * q_all).sum(axis=1) / stt_safe
    res_s = np.where(m, s_all - s_mean[:, None] - s_dot[:, None] * dt, 0.0)
    res_q = np.where(m, q_all - q_mean[:, None] - q_dot[:, None] * dt, 0.0)
    rms = np.sqrt(((res_s ** 2).sum(axis=1) + (res_q ** 2).sum(axis=1))
                  / np.maximum(cnt - 2.0, 1.0))
    v_win = np.where(np.isfinite(speeds[k0:]), speeds[k0:], 0.0)
    v_bar = (mf * v_win).sum(axis=1) / safe
    a4 = (dt2 * dt2).sum(axis=1) / stt_safe
    cur = history[:, -1]
    cur_ok = np.isfinite(cur[:, 0])
    a, c, _ = view.ray_components(np.where(cur_ok, cur[:, 0], 0.0),
                                  np.where(cur_ok, cur[:, 1], 0.0))
    bearing = np.arctan2(c, a)  # view.bearings of those rays
    return TrackFit(ids, cur.astype(np.float32), bearing, k0, mf, cnt, safe, stt, a4,
                    s_mean, q_mean, s_dot, q_dot, rms, v_bar, v_now, -t_mean)


def _motion(view: CameraView, fit: TrackFit, yaw_rates: FloatArray, config: LoomConfig
            ) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """The window-mean yaw rate ``ω̄`` of each track, whether the camera moves, and its speed
    along ``x_f`` (1 where it does not move)."""
    w_win = np.where(np.isfinite(yaw_rates[fit.k0:]), yaw_rates[fit.k0:], 0.0)
    w_bar = (fit.mf * w_win).sum(axis=1) / fit.safe
    va = fit.v_bar - w_bar * view.offset_m[1]  # camera speed along x_f
    moving = (va > config.min_speed) & (fit.v_now > config.min_speed)
    return w_bar, moving, np.where(moving, va, 1.0)


class ForwardFlow(NamedTuple):
    """A forward camera's tracks' flow derotated with one set of yaw rates (step 3): the
    part of :func:`derotate_fit` the visual compass reads (``cross_flow``, ``fit_ok``: see
    :class:`TrackLoom`), so that a derotation the compass changes need not be finished."""

    w_bar: FloatArray
    moving: NDArray[np.bool_]
    va_safe: FloatArray
    s_dot: FloatArray
    q_dot: FloatArray
    x: FloatArray
    cross_flow: FloatArray
    fit_ok: NDArray[np.bool_]


def forward_flow(view: CameraView, fit: TrackFit, yaw_rates: FloatArray,
                 config: LoomConfig) -> ForwardFlow:
    """:class:`ForwardFlow` of a forward camera's line fits and the (H,) yaw rates."""
    w_bar, moving, va_safe = _motion(view, fit, yaw_rates, config)
    f, d_x = view.f, view.offset_m[0]
    s_mean, q_mean, s_dot, q_dot = fit.s_mean, fit.q_mean, fit.s_dot, fit.q_dot
    if config.derotate:
        s_dot = s_dot - rotational_flow_forward(s_mean, f, w_bar)
        q_dot = q_dot - rotational_flow_forward_vertical(s_mean, q_mean, f, w_bar)
    s_foe = np.where(moving, f * (w_bar * d_x) / va_safe, 0.0) if config.derotate else 0.0
    x = s_mean - s_foe
    fit_ok = (fit.cnt >= config.min_fit_frames) & (fit.rms <= config.max_residual_px) & moving
    return ForwardFlow(w_bar, moving, va_safe, s_dot, q_dot, x, x * q_dot - q_mean * s_dot,
                       fit_ok)


def derotate_fit(view: CameraView, fit: TrackFit, yaw_rates: FloatArray,
                 config: LoomConfig, flow: ForwardFlow | None = None) -> TrackLoom:
    """Steps 3 to 5 of the module docstring: :func:`track_loom` from its line fits and the
    (H,) yaw rates (rad/s) of the history's frames; ``flow``: a forward camera's
    :func:`forward_flow` of these yaw rates, when the caller has it."""
    n = len(fit.ids)
    cnt, safe, stt = fit.cnt, fit.safe, fit.stt
    s_mean, q_mean, s_dot, q_dot, rms = fit.s_mean, fit.q_mean, fit.s_dot, fit.q_dot, fit.rms
    v_now, lag = fit.v_now, fit.lag
    f = view.f
    d_x, d_y, _ = view.offset_m

    status = np.full(n, VALID, np.int8)
    lateral = np.zeros(n)
    has_lateral = np.zeros(n, bool)
    if view.kind == "forward":
        if flow is None:
            flow = forward_flow(view, fit, yaw_rates, config)
        w_bar, moving, va_safe, s_dot, q_dot, x, cross_flow, fit_ok = flow
        r = np.hypot(x, q_mean)
        r_safe = np.where(r > 0.0, r, 1.0)
        rate = (x * s_dot + q_mean * q_dot) / r_safe
        tangential = cross_flow / r_safe
        lam_fit = rate / r_safe
        if config.bias_correction:
            a4 = fit.a4
            mm = stt / safe
            lam_fit = lam_fit / (1.0 + np.maximum(a4 - mm, 0.0) * lam_fit * lam_fit)
        tau_c = np.asarray(tau_from_image_forward(r_safe, lam_fit * r_safe).value, float)
        c_over_v = s_mean / f * tau_c  # c / v = (c / a)(a / v)
        too_slow = (r < config.min_offset_px) | (np.abs(rate) < config.min_rate_px_s)
        inconsistent = np.abs(tangential) > (config.max_tangential_ratio * np.abs(rate)
                                             + config.max_tangential_px_s)
    else:
        side = view.side
        w_bar, moving, va_safe = _motion(view, fit, yaw_rates, config)
        if config.derotate:
            s_dot = s_dot - rotational_flow_side(s_mean, f, w_bar)
        rate = s_dot
        tau_c = np.asarray(tau_from_image_side(s_mean, s_dot).value, float)
        lat_over_v = np.asarray(lateral_over_speed_side(s_dot, f).value, float)
        c_over_v = side * lat_over_v
        lateral = np.where(moving, side * lat_over_v * va_safe + d_y, 0.0)
        too_slow = np.abs(s_dot) < config.min_rate_px_s
        has_lateral = ~too_slow & moving
        inconsistent = np.zeros(n, bool)
        # A side camera's vertical flow is the yaw rate's alone: q̇_rot = ω q (s / f + d_x / c)
        # (c: the feature's lateral distance from the camera, from the flow as above; d_x the
        # camera's offset ahead of the body origin, which rotation moves sideways). What
        # derotation leaves of it is -δ q (s / f + d_x / c), written here as the forward
        # camera's -δ q f so that the compass reads both alike.
        c_cam = side * lat_over_v * va_safe
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = s_mean / f + np.where(np.abs(c_cam) > 1e-3, d_x / c_cam, 0.0)
        q_dot_d = q_dot - w_bar * q_mean * gain
        wide = (np.abs(s_mean) >= config.min_offset_px) & (np.abs(gain) > 0.05) & has_lateral
        cross_flow = np.where(wide, f * q_dot_d / np.where(wide, gain, 1.0), 0.0)
    unbounded = np.abs(tau_c) >= TAU_MAX
    tau_now = np.where(unbounded, tau_c,
                       tau_c + lag * (-1.0 + np.where(unbounded, 0.0, w_bar * c_over_v)))
    a_cam = va_safe * tau_now
    tau_v = np.where(unbounded | ~moving, TAU_MAX,
                     (a_cam + d_x) / (v_now if v_now > config.min_speed else 1.0))
    tau_v = np.minimum(np.maximum(tau_v, -TAU_MAX), TAU_MAX)
    lam = np.asarray(loom_from_tau(tau_v).value, float)

    long_enough = cnt >= config.min_fit_frames
    if view.kind != "forward":
        fit_ok = long_enough & (rms <= config.max_residual_px) & moving & wide
    abs_lam = np.abs(lam)
    flow_ok = ~inconsistent & (abs_lam <= config.max_loom) & ~too_slow & moving & (
        ~unbounded) & long_enough & (tau_v > 0.0)
    inconsistent = inconsistent | (rms > config.max_residual_px) | (abs_lam > config.max_loom)
    too_slow = too_slow | ~moving | unbounded
    status[tau_v < 0.0] = BEHIND
    status[inconsistent] = INCONSISTENT
    status[too_slow] = TOO_SLOW
    status[~long_enough] = TOO_SHORT
    if view.kind != "forward":  # a forward camera measures no lateral distance
        has_lateral &= status != TOO_SHORT
        lateral = np.where(has_lateral, lateral, 0.0)

    return TrackLoom(fit.ids, fit.points, fit.bearing, s_mean, q_mean, s_dot, rate, tau_v,
                     lam, lateral, has_lateral, status, cross_flow, fit_ok, rms, flow_ok)
