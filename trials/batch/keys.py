"""Sweep keys: ``KEY=V1,V2,...`` over any :class:`~trials.sim.config.TrialConfig` setting.

Keys (values are parsed by the type of the setting they change):

- any scalar field of ``TrialConfig`` by its name (``speed``, ``world``, ``perception``,
  ``controller``, ``width``, ``timeout_s``, ``pixel_std``, ``latency_frames``, ...), but not
  ``seed`` (the batch's ``--seeds``);
- ``camera.pixel_std``, ``camera.blur_exposure_s``, ``camera.blur_samples``,
  ``camera.brightness_jitter``, ``camera.latency_frames``, ``camera.jpeg_quality`` (the
  camera noise model),
  ``camera.width``, ``camera.height``, ``camera.hfov_deg``, ``camera.rate_hz``, the mount's
  calibration error ``camera.yaw_error_deg``, ``camera.pitch_error_deg``,
  ``camera.roll_error_deg`` (``TrialConfig.mount_*_error_deg``), the intrinsics' calibration
  error ``camera.focal_error_frac``, ``camera.principal_x_error_px``,
  ``camera.principal_y_error_px``, and ``camera.file`` (a ROS
  ``camera_info`` YAML, :mod:`trials.sim.camera_file`);
- ``odometry`` (``none`` or ``default``) and ``odometry.FIELD`` for each field of
  :class:`robots.odometry.OdometryNoiseModel`;
- ``supervisor.FIELD`` for each field of :class:`controllers.supervisor.SupervisorConfig`,
  starting from the world's default strategy parameters;
- ``vision.GROUP.FIELD``, any setting of the vision estimator
  (:class:`vision.estimator.EstimatorConfig`, e.g. ``vision.loom.fit_window_s``), the dotted
  paths ``loomlab replay --set`` takes (docs/vision.md, "Settings"); its values are JSON
  (``0.27``, ``true``, ``[8, 6]``, or a bare word for a string).

Supervisor keys are applied after every other key, so they start from the swept world. Values
are separated by commas outside brackets, so ``vision.tracker.detector.grid=[8,6],[4,3]`` is
two values.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Sequence
from dataclasses import fields, replace
from typing import Any

from controllers.supervisor import SupervisorConfig
from robots.odometry import OdometryNoiseModel
from trials.recording.overrides import SettingError, apply_overrides
from trials.sim.camera_file import camera_file_settings
from trials.sim.config import MAX_SEED, TrialConfig, default_supervisor_config
from worlds.loader import load_world


class SweepKeyError(ValueError):
    """A ``--set`` key or value that cannot be used; the message names it and why."""


# TrialConfig fields that cannot be swept (set by the batch or not scalar).
_NOT_SWEPT = {"seed", "supervisor", "vision", "odometry_noise", "vehicles", "camera_intrinsics",
              "camera_mount", "render_frames", "overlay"}
_CAMERA = {"pixel_std": "pixel_std", "blur_exposure_s": "blur_exposure_s",
           "blur_samples": "blur_samples", "brightness_jitter": "brightness_jitter",
           "latency_frames": "latency_frames", "jpeg_quality": "jpeg_quality",
           "width": "width", "height": "height",
           "hfov_deg": "hfov_deg", "rate_hz": "camera_hz",
           "yaw_error_deg": "mount_yaw_error_deg", "pitch_error_deg": "mount_pitch_error_deg",
           "roll_error_deg": "mount_roll_error_deg", "focal_error_frac": "focal_error_frac",
           "principal_x_error_px": "principal_x_error_px",
           "principal_y_error_px": "principal_y_error_px"}
_DEFAULT = TrialConfig()
_TYPES: dict[str, type] = {f.name: type(getattr(_DEFAULT, f.name)) for f in fields(TrialConfig)
                           if f.name not in _NOT_SWEPT}
_TYPES["perception"] = _TYPES["controller"] = str


def sweep_keys() -> list[str]:
    """Every accepted key, for help texts and error messages."""
    return (sorted(_TYPES) + [f"camera.{k}" for k in _CAMERA] + ["camera.file", "odometry"]
            + [f"odometry.{f.name}" for f in fields(OdometryNoiseModel)]
            + [f"supervisor.{f.name}" for f in fields(SupervisorConfig)]
            + ["vision.GROUP.FIELD (docs/vision.md)"])


class _Vision:
    """The kind of a ``vision.*`` key: JSON values, checked against the estimator's settings."""


def _vision_settings(base: Any, settings: dict[str, Any]) -> Any:
    """``base`` (``None``: the defaults) with the ``vision.`` keys of ``settings`` (without
    that prefix) applied; raises SweepKeyError naming the key and why."""
    from vision.estimator import EstimatorConfig  # the estimator's settings, when swept

    try:
        return apply_overrides(base if base is not None else EstimatorConfig(), settings,
                               "vision")
    except SettingError as exc:
        raise SweepKeyError(f"--set {exc}".replace("--set setting ", "--set ", 1)) from None


def _kind(key: str) -> type:
    """The type a key's values parse to (raises for an unknown key)."""
    head, _, tail = key.partition(".")
    if key in _TYPES:
        return _TYPES[key]
    if head == "camera" and tail in _CAMERA:
        return _TYPES[_CAMERA[tail]]
    if key in ("camera.file", "odometry"):
        return str
    if head == "odometry" and tail in {f.name for f in fields(OdometryNoiseModel)}:
        return type(getattr(OdometryNoiseModel(), tail))
    if head == "supervisor" and tail in {f.name for f in fields(SupervisorConfig)}:
        return type(getattr(SupervisorConfig(), tail))
    if head == "vision" and tail:
        return _Vision
    if key == "seed":
        raise SweepKeyError("--set seed: seeds are given by --seeds START:STOP")
    under = [k for k in sweep_keys() if k.startswith(head + ".")] if tail else []
    if under:  # a group's key misspelt: name that group's keys
        raise SweepKeyError(f"--set {key}: unknown {head} setting; known: {', '.join(under)}")
    raise SweepKeyError(f"--set {key}: unknown key; known keys: {', '.join(sweep_keys())}")


def parse_value(key: str, text: str) -> Any:
    """One value of ``key`` from its text (bool: true/false/yes/no/1/0)."""
    kind, raw = _kind(key), text.strip()
    if kind is _Vision:
        try:
            value = json.loads(raw)
        except (json.JSONDecodeError, RecursionError):
            value = raw
        checked = _vision_settings(None, {key.partition(".")[2]: value})
        return _get_path(checked, key.split(".")[1:])
    if kind is bool:
        low = raw.lower()
        if low in ("true", "yes", "1", "on"):
            return True
        if low in ("false", "no", "0", "off"):
            return False
        raise SweepKeyError(f"--set {key}: {raw!r} is not true or false")
    if kind in (int, float):
        try:
            return int(raw) if kind is int else float(raw)
        except ValueError:
            word = "an integer" if kind is int else "a number"
            raise SweepKeyError(f"--set {key}: {raw!r} is not {word}") from None
    if not raw:
        raise SweepKeyError(f"--set {key}: empty value")
    return raw


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` -> ``(KEY, [values])``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SweepKeyError(f"--set {text!r}: expected KEY=V1,V2,...")
    parsed = [parse_value(key, v) for v in _split_values(values)]
    if len(set(map(repr, parsed))) != len(parsed):
        raise SweepKeyError(f"--set {key}: a value is given twice ({values})")
    return key, parsed


def _split_values(text: str) -> list[str]:
    """``text`` split at the commas outside ``[...]`` and ``{...}``."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth = max(depth - 1, 0)
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return [*parts, text[start:]]


def _get_path(obj: Any, path: list[str]) -> Any:
    for name in path:
        obj = getattr(obj, name)
    return obj


def apply(config: TrialConfig, settings: dict[str, Any]) -> TrialConfig:
    """``config`` with each ``key: value`` of ``settings`` applied (supervisor keys last).

    Raises:
        SweepKeyError: an unknown key or a value the setting rejects, naming both.
    """
    changes: dict[str, Any] = {}
    odometry: dict[str, Any] = {}
    supervisor: dict[str, Any] = {}
    vision: dict[str, Any] = {}
    odo_base = config.odometry_noise
    for key, value in settings.items():
        _kind(key)
        head, _, tail = key.partition(".")
        if key == "camera.file":
            try:
                changes.update(camera_file_settings(value))
            except (ValueError, FileNotFoundError) as exc:
                raise SweepKeyError(f"--set camera.file: {exc}") from None
        elif head == "camera":
            changes[_CAMERA[tail]] = value
        elif key == "odometry":
            if value not in ("none", "default"):
                raise SweepKeyError(f"--set odometry: {value!r} is not none or default "
                                    f"(use odometry.FIELD=... for one parameter)")
            odo_base = OdometryNoiseModel.parse(value)
        elif head == "odometry":
            odometry[tail] = value
        elif head == "supervisor":
            supervisor[tail] = value
        elif head == "vision":
            vision[tail] = value
        else:
            changes[key] = value
    try:
        if changes.keys() & {"width", "height", "hfov_deg"} and "camera_intrinsics" not in changes:
            changes["camera_intrinsics"] = changes["camera_mount"] = None
        out = replace(config, **changes)
        if odometry or odo_base is not config.odometry_noise:
            out = replace(out, odometry_noise=replace(odo_base, **odometry))
        if supervisor:
            base = out.supervisor or default_supervisor_config(load_world(out.world,
                                                                          scale=out.scale))
            out = replace(out, supervisor=replace(base, **supervisor))
        if vision:
            out = replace(out, vision=_vision_settings(out.vision, vision))
    except (ValueError, FileNotFoundError) as exc:
        shown = ", ".join(f"{k}={v}" for k, v in settings.items())
        raise SweepKeyError(f"--set {shown}: {exc}") from None
    return out


def product(base: TrialConfig, sweeps: Sequence[tuple[str, Sequence[Any]]],
            seeds: Iterable[int]) -> tuple[list[TrialConfig], list[dict[str, Any]]]:
    """The Cartesian product of the swept values over the seeds: the configs and, for each,
    its labels (``{key: value}``, seed included), in the order values x seeds."""
    seeds = list(seeds)
    if not seeds:
        raise SweepKeyError("--seeds: the seed range is empty")
    keys = [k for k, _ in sweeps]
    if len(set(keys)) != len(keys):
        raise SweepKeyError(f"--set: a key is swept twice ({', '.join(keys)})")
    configs, labels = [], []
    for values in itertools.product(*(v for _, v in sweeps)):
        point = dict(zip(keys, values, strict=True))
        swept = apply(base, point)
        for seed in seeds:
            configs.append(replace(swept, seed=seed))
            labels.append({**point, "seed": seed})
    return configs, labels


#: the most trials in one batch (a million trial folders is no batch's)
MAX_BATCH_TRIALS = 100_000

def parse_seeds(text: str) -> range:
    """``START:STOP`` (STOP excluded, as Python's range) or one seed ``N``."""
    start, sep, stop = text.partition(":")
    try:
        seeds = range(int(start), int(stop)) if sep else range(int(start), int(start) + 1)
    except ValueError:
        raise SweepKeyError(f"--seeds {text!r}: expected START:STOP (integers)") from None
    if seeds.start < 0:
        raise SweepKeyError(f"--seeds {text}: seeds must be >= 0")
    if max(seeds.start, seeds.stop - 1) > MAX_SEED:
        raise SweepKeyError(f"--seeds {text}: seeds must be <= {MAX_SEED}")
    count = max(seeds.stop - seeds.start, 0)  # len() of a range over 2**63 overflows
    if count == 0:
        raise SweepKeyError(f"--seeds {text}: the seed range is empty")
    if count > MAX_BATCH_TRIALS:
        raise SweepKeyError(f"--seeds {text}: {count} seeds, more than a batch's "
                            f"{MAX_BATCH_TRIALS} trials")
    return seeds


def check_batch_size(n_seeds: int, sweeps: Sequence[tuple[str, Sequence[Any]]]) -> int:
    """The number of trials of ``n_seeds`` seeds times the swept values; raises
    :class:`SweepKeyError` above :data:`MAX_BATCH_TRIALS`."""
    n = n_seeds
    for _, values in sweeps:
        n *= len(values)
    if n > MAX_BATCH_TRIALS:
        raise SweepKeyError(f"the batch has {n} trials ({n_seeds} seeds x "
                            + " x ".join(f"{len(v)} {k}" for k, v in sweeps)
                            + f"), more than {MAX_BATCH_TRIALS}: split it into batches")
    return n
