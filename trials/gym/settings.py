"""The keyword arguments of the corridor environments, checked once at ``gymnasium.make``.

:func:`env_settings` turns the keyword arguments of :class:`trials.gym.env.CorridorEnv` into an
:class:`EnvSettings` and the :class:`~trials.sim.config.TrialConfig` template of its episodes,
or raises one :class:`EnvSettingsError` naming the argument and the reason. Nothing here opens
a PyBullet client.
"""

from __future__ import annotations

import inspect
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from contract.checks import check_int, check_number
from robots.camera_noise import CameraNoise, CameraNoiseError
from robots.odometry import OdometryError, OdometryNoiseModel
from trials.sim.config import (
    INTRINSICS_ERRORS,
    MAX_SEED,
    MAX_TIMEOUT_S,
    MOUNT_ERRORS,
    TrialConfig,
    default_supervisor_config,
)
from trials.sim.fit import trial_fit_problem
from trials.sim.vehicle import PERCEPTIONS, TrialConfigError
from worlds.geometry import WorldGeometry
from worlds.loader import load_world
from worlds.types import World

OBSERVATIONS = ("percept", "image", "dict")
ACTIONS = ("curvature", "wheels")
DYNAMICS = ("physics", "kinematic")
RENDER_VIEWS = ("camera", "map")
#: the TrialConfig fields a ``calibration_error`` sets, fixed or drawn per episode
CALIBRATION_ERRORS = MOUNT_ERRORS + INTRINSICS_ERRORS


class EnvSettingsError(ValueError):
    """An invalid keyword argument of a loomlab environment; the message names it."""


@dataclass(frozen=True)
class EnvSettings:
    """The checked settings of a corridor environment (see :class:`trials.gym.env.CorridorEnv`
    for each)."""

    observation: str
    perception: str
    action: str
    dynamics: str
    u_max: float
    progress_weight: float
    collision_penalty: float
    effort_weight: float
    render_mode: str | None
    render_view: str
    seed: int | None
    #: calibration errors drawn per episode: field -> (low, high), uniform
    calibration_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)

    def calibration(self, seed: int) -> dict[str, float]:
        """The calibration errors drawn for the episode of ``seed`` (its own stream,
        ``default_rng([seed, 5])``), field by field in :data:`CALIBRATION_ERRORS` order."""
        if not self.calibration_ranges:
            return {}
        rng = np.random.default_rng([seed, 5])
        return {k: float(rng.uniform(*self.calibration_ranges[k])) for k in CALIBRATION_ERRORS
                if k in self.calibration_ranges}


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise EnvSettingsError(f"loomlab env: {name} must be one of {choices}, got {value!r}")
    return value


def _odometry(value: Any) -> OdometryNoiseModel:
    if isinstance(value, OdometryNoiseModel):
        return value
    if not isinstance(value, str):
        raise EnvSettingsError(f"loomlab env: odometry_noise must be 'default', 'none', "
                               f"KEY=VALUE,... or an OdometryNoiseModel, got {value!r}")
    try:
        return OdometryNoiseModel.parse(value)
    except OdometryError as exc:
        raise EnvSettingsError(f"loomlab env: odometry_noise: {exc}") from None


def _camera_noise_fields(noise: CameraNoise | None, pixel_std: float) -> dict[str, Any]:
    """The :class:`~trials.sim.config.TrialConfig` camera-noise fields of a full
    ``CameraNoise`` (``None``: pixel noise of ``pixel_std`` alone)."""
    if noise is None:
        return {"pixel_std": pixel_std}
    return {"pixel_std": noise.pixel_std, "blur_exposure_s": noise.blur_exposure_s,
            "blur_samples": noise.blur_samples, "brightness_jitter": noise.brightness_jitter,
            "latency_frames": noise.latency_frames, "jpeg_quality": noise.jpeg_quality}


def _camera_noise(value: Any) -> CameraNoise | None:
    if value is None or isinstance(value, CameraNoise):
        return value
    if not isinstance(value, dict):
        raise EnvSettingsError(f"loomlab env: camera_noise must be None, a CameraNoise or a "
                               f"dict of its fields, got {value!r}")
    try:
        return CameraNoise(**value)
    except (TypeError, CameraNoiseError) as exc:
        raise EnvSettingsError(f"loomlab env: camera_noise: {exc}") from None


def _calibration(value: Any) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """A ``calibration_error`` dict split into fixed values and ranges drawn per episode."""
    if value is None:
        return {}, {}
    if not isinstance(value, dict):
        raise EnvSettingsError(f"loomlab env: calibration_error must be None or a dict of "
                               f"{', '.join(CALIBRATION_ERRORS)}, got {value!r}")
    fixed: dict[str, float] = {}
    ranges: dict[str, tuple[float, float]] = {}
    for key, v in value.items():
        what = f"loomlab env: calibration_error[{key!r}]"
        if key not in CALIBRATION_ERRORS:
            raise EnvSettingsError(f"{what}: unknown; known: {', '.join(CALIBRATION_ERRORS)}")
        is_range = isinstance(v, tuple | list)
        nums = list(v) if is_range else [v]
        if len(nums) != (2 if is_range else 1) or not all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in nums):
            raise EnvSettingsError(f"{what} must be a number or a (low, high) pair of "
                                   f"numbers, got {v!r}")
        if not is_range:
            fixed[key] = float(v)
        elif nums[0] > nums[1]:
            raise EnvSettingsError(f"{what}: low must not exceed high, got {v!r}")
        else:
            ranges[key] = (float(nums[0]), float(nums[1]))
    return fixed, ranges


def _vision(vision: Any) -> Any:
    """The ``vision`` kwarg: ``None``, an ``EstimatorConfig``, or a dict of its dotted settings
    (``{"loom.fit_window_s": 0.6}``, the keys of ``loomlab replay --set vision.*``)."""
    if vision is None:
        return None
    from trials.recording.overrides import SettingError, apply_overrides
    from vision.estimator import EstimatorConfig

    if isinstance(vision, EstimatorConfig):
        return vision
    if not isinstance(vision, Mapping) or not all(isinstance(k, str) for k in vision):
        raise EnvSettingsError(f"loomlab env: vision must be an EstimatorConfig or a dict of its "
                               f"dotted settings, e.g. {{'loom.fit_window_s': 0.6}}, got "
                               f"{vision!r}")
    try:
        return apply_overrides(EstimatorConfig(), dict(vision), "vision")
    except SettingError as exc:
        raise EnvSettingsError(f"loomlab env: {exc}") from None


def env_settings(observation: str = "percept", *, world: str = "bamberger-corridor",
                 scale: float = 1.0, seed: int | None = None, perception: str | None = None,
                 resolution: tuple[int, int] = (320, 240), camera_hz: float = 30.0,
                 hfov_deg: float = 90.0, leader: bool = False, pixel_std: float = 2.0,
                 camera_noise: Any = None, calibration_error: Any = None,
                 odometry_noise: Any = "default", entry_noise: bool = True,
                 dynamics: str = "physics", action: str = "curvature", u_max: float = 2.0,
                 speed: float = 1.0, time_limit_s: float = 40.0, progress_weight: float = 1.0,
                 collision_penalty: float = 10.0, effort_weight: float = 0.01,
                 render_mode: str | None = None, render_view: str | None = None,
                 vision: Any = None, **unknown: Any) -> tuple[EnvSettings, TrialConfig, World]:
    """Check every argument; returns the settings, the episodes' trial config (its seed is
    replaced per episode) and the loaded world."""
    def fail(msg: str) -> EnvSettingsError:
        return EnvSettingsError(f"loomlab env: {msg}")

    if unknown:
        known = [n for n in inspect.signature(env_settings).parameters if n != "unknown"]
        raise fail(f"unknown argument{'s' if len(unknown) > 1 else ''} "
                   f"{', '.join(sorted(unknown))}; known: {', '.join(known)}")
    _choice("observation", observation, OBSERVATIONS)
    if perception is None:
        perception = "truth" if observation == "percept" else "vision"
    _choice("perception", perception, PERCEPTIONS)
    _choice("action", action, ACTIONS)
    _choice("dynamics", dynamics, DYNAMICS)
    if render_mode not in (None, "rgb_array"):
        raise fail(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    if render_view is None:  # the camera's view, or the map where there is no camera
        render_view = "map" if dynamics == "kinematic" else "camera"
    _choice("render_view", render_view, RENDER_VIEWS)
    if seed is not None:
        check_int("loomlab env: seed", seed, error=EnvSettingsError, ge=0, le=MAX_SEED)
    if not (isinstance(resolution, tuple | list) and len(resolution) == 2):
        raise fail(f"resolution must be (width, height), got {resolution!r}")
    for value in resolution:
        check_int("loomlab env: resolution (width, height)", value, error=EnvSettingsError,
                  ge=16, le=4096)
    for name, value in (("u_max", u_max), ("time_limit_s", time_limit_s),
                        ("camera_hz", camera_hz), ("speed", speed), ("scale", scale)):
        check_number(f"loomlab env: {name}", value, error=EnvSettingsError, gt=0)
    check_number("loomlab env: time_limit_s", time_limit_s, error=EnvSettingsError,
                 le=MAX_TIMEOUT_S)
    for name, value in (("progress_weight", progress_weight),
                        ("collision_penalty", collision_penalty),
                        ("effort_weight", effort_weight)):
        check_number(f"loomlab env: {name} (a weight)", value, error=EnvSettingsError, ge=0)
    for name, value in (("leader", leader), ("entry_noise", entry_noise)):
        if not isinstance(value, bool):
            raise fail(f"{name} must be True or False, got {value!r}")
    camera = observation != "percept" or (render_mode is not None and render_view == "camera")
    if dynamics == "kinematic" and (camera or perception == "vision"):
        raise fail("dynamics='kinematic' has no scene to render: it takes "
                   "observation='percept', perception 'truth' or 'blind', and render_view='map'")
    if dynamics == "kinematic":
        for name, value in (("camera_noise", camera_noise),
                            ("calibration_error", calibration_error)):
            if value is not None:
                raise fail(f"{name} is a camera's, and dynamics='kinematic' has no camera")
    if not isinstance(world, str | os.PathLike) or not str(world):
        raise fail(f"world must be a world's name or a world file, got {world!r}")
    try:
        loaded = load_world(world, scale=scale)
    except (ValueError, FileNotFoundError) as exc:
        raise fail(f"world {world!r}: {exc}") from None
    fixed, ranges = _calibration(calibration_error)
    estimator = _vision(vision)
    if estimator is not None and perception != "vision":
        raise fail(f"vision settings are the estimator's, and perception={perception!r} runs "
                   "none: give perception='vision'")
    try:
        config = TrialConfig(world=world, scale=scale, perception=perception, leader=leader,
                             timeout_s=time_limit_s, speed=speed, camera_hz=camera_hz,
                             width=int(resolution[0]), height=int(resolution[1]),
                             hfov_deg=hfov_deg, entry_noise=entry_noise, render_frames=camera,
                             odometry_noise=_odometry(odometry_noise),
                             **_camera_noise_fields(_camera_noise(camera_noise), pixel_std),
                             vision=estimator, **fixed)
        for end in (0, 1):  # every draw lies between the ranges' ends: both must be valid
            replace(config, **{k: r[end] for k, r in ranges.items()})
    except TrialConfigError as exc:
        raise fail(f"calibration_error: {exc}" if ranges or fixed else str(exc)) from None
    # the check each episode's trial makes, made once here (trials.sim.fit)
    why = trial_fit_problem(config, loaded, WorldGeometry(loaded),
                            default_supervisor_config(loaded))
    if why is not None:
        raise fail(why)
    settings = EnvSettings(observation, perception, action, dynamics, float(u_max),
                           float(progress_weight), float(collision_penalty),
                           float(effort_weight), render_mode, render_view, seed, ranges)
    return settings, config, loaded
