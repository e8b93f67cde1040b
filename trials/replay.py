"""Replay recorded camera runs (or a real rover's footage) through the vision stack.

**Recordings.** :func:`replay_recording` reads a recording made by
:class:`trials.recording.McapRecorder` and, for each vehicle with camera frames, feeds every
recorded frame with the odometry of its tick to a percept function (by default
:class:`trials.perception.VisionPerceiver`, the trial's own vision perception:
:class:`vision.estimator.LoomEstimator` plus dead reckoning of the landmarks it did not
measure) and the resulting percepts to a fresh :class:`controllers.supervisor.Supervisor` built
from the recorded world and settings. It compares, field by field, the replayed percepts and
commands with the recorded ones (:class:`ReplayReport`: the largest absolute difference per
field and the number of differing values). With unchanged settings and PNG frames (lossless)
the replay reproduces the recording; with a changed setting (``overrides``, e.g.
``{"vision.tracker.detector.threshold": 30}``) the report shows what changed. The replay is
open loop: the frames are the recorded ones, whatever the replayed commands would have done.
``out`` writes the replayed stream as a new recording.

**Real footage.** :func:`replay_video` runs the same estimator on a video file with an
odometry CSV and a camera YAML (formats in :mod:`trials.footage`) and writes the percepts to
MCAP (``.mcap``) or CSV (``.csv``).

A percept function is any ``percept_fn(frame_rgb, odometry) -> Percept``; ``odometry`` is a
:class:`robots.odometry.Odometry` (``t`` s, ``v`` m/s, ``omega`` rad/s, pose ``x``, ``y``,
``theta``).
"""

from __future__ import annotations

import base64
import csv
import dataclasses
import json
import logging
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from controllers.percept import Percept, percept_from_dict
from controllers.supervisor import Supervisor, SupervisorConfig
from robots.odometry import Odometry
from trials.perception import VisionPerceiver
from trials.reader import Recording, RecordingError, open_recording
from trials.recording import McapRecorder, camera_info_from_dict
from trials.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSummary,
    VehicleSample,
)

log = logging.getLogger(__name__)

#: default tolerance of "identical" (absolute, in each field's unit)
TOLERANCE = 1e-9


PerceptFn = Callable[[np.ndarray, Odometry], Percept]


# -- settings overrides ----------------------------------------------------------------------

def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["vision.tracker.detector.threshold=30", ...]`` -> ``{"vision.tracker...": 30}``.

    Values are read as JSON when they parse (``30``, ``0.5``, ``true``, ``[8, 6]``), else kept
    as strings. Raises ValueError naming a malformed item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise ValueError(f"setting {item!r} must look like KEY.PATH=VALUE, e.g. "
                             "vision.tracker.detector.threshold=30")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw.strip()
    return out


def _split(overrides: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in overrides.items() if k.startswith(prefix + ".")}


def apply_overrides(config: Any, overrides: Mapping[str, Any], what: str) -> Any:
    """A copy of the (nested, frozen) dataclass ``config`` with dotted-path fields changed.

    Raises ValueError naming an unknown key or a value the config rejects."""
    for key, value in overrides.items():
        config = _set_path(config, key.split("."), value, f"{what}.{key}")
    return config


def _set_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    if not dataclasses.is_dataclass(obj):
        raise ValueError(f"setting {full}: {type(obj).__name__} has no fields")
    names = {f.name for f in dataclasses.fields(obj)}
    head = path[0]
    if head not in names:
        raise ValueError(f"setting {full}: unknown field {head!r} of {type(obj).__name__} "
                         f"(known: {', '.join(sorted(names))})")
    current = getattr(obj, head)
    if len(path) > 1:
        new = _set_path(current, path[1:], value, full)
    else:
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            new = apply_overrides(current, {k: v for k, v in value.items()}, full)
        elif isinstance(current, tuple) and isinstance(value, list):
            new = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        else:
            new = value
    try:
        return replace(obj, **{head: new})
    except (TypeError, ValueError) as exc:
        raise ValueError(f"setting {full}={value!r} rejected: {exc}") from None


# -- the trial's vision perception -------------------------------------------------------------

def perceiver_from_meta(meta: Mapping[str, Any], vehicle: str,
                        overrides: Mapping[str, Any] | None = None) -> VisionPerceiver:
    """The :class:`~trials.perception.VisionPerceiver` the recorded trial used for ``vehicle``
    (``meta`` is the ``/trial/meta`` message), with ``vision.*`` overrides applied."""
    from vision.estimator import EstimatorConfig

    settings = meta.get("settings", {})
    camera = camera_info_from_dict(_camera_of(meta, vehicle))
    world = world_of(meta)
    landmarks = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                 for lm in world.landmarks} if world is not None else {}
    config = EstimatorConfig()
    if isinstance(settings.get("vision"), Mapping):
        config = apply_overrides(config, _flatten(settings["vision"]), "vision")
    config = apply_overrides(config, _split(overrides or {}, "vision"), "vision")
    appearance = None
    if settings.get("leader", False):
        from robots.urdf import RoverSpec
        from vision.leader import LeaderAppearance

        appearance = LeaderAppearance.from_rover_spec(RoverSpec.leader())
    return VisionPerceiver(*camera_objects(camera), landmarks, leader=appearance, config=config)


def camera_objects(info: CameraInfo) -> tuple[Any, Any]:
    """The ``robots.camera`` intrinsics and mount of a recorded or calibrated camera."""
    from robots.camera import CameraIntrinsics, CameraMount

    return (CameraIntrinsics(info.width, info.height, info.fx, info.fy, info.cx, info.cy),
            CameraMount(info.mount, tuple(info.offset_m), info.pitch_deg))


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _camera_of(meta: Mapping[str, Any], vehicle: str) -> Mapping[str, Any]:
    cameras = meta.get("cameras", {})
    if vehicle in cameras:
        return cameras[vehicle]
    if len(cameras) == 1:
        return next(iter(cameras.values()))
    raise RecordingError(f"the recording's metadata has no camera for vehicle {vehicle!r} "
                         f"(cameras: {', '.join(cameras) or 'none'})")


def world_of(meta: Mapping[str, Any]) -> Any:
    """The recorded world (``worlds.schema.World``) at the recorded scale, or ``None`` when the
    recording has no world text (real footage)."""
    text = meta.get("world_text") or ""
    if not text.strip():
        return None
    from worlds.schema import parse_world

    scale = meta.get("settings", {}).get("scale")
    return parse_world(text, path=f"<world {meta.get('world_name', '?')} in recording>",
                       scale=scale)


def supervisor_of(meta: Mapping[str, Any], vehicle: str,
                  overrides: Mapping[str, Any] | None = None) -> Supervisor:
    """A fresh supervisor as the recorded trial built it for ``vehicle``, with
    ``supervisor.*`` overrides applied."""
    world = world_of(meta)
    if world is None:
        raise RecordingError("the recording has no world file text: no plan to replay")
    settings = meta.get("settings", {})
    config = SupervisorConfig()
    if isinstance(settings.get("supervisor"), Mapping):
        config = apply_overrides(config, dict(settings["supervisor"]), "supervisor")
    config = apply_overrides(config, _split(overrides or {}, "supervisor"), "supervisor")
    leader_plan = world.leader_plan if settings.get("leader") and vehicle == "follower" else ()
    return Supervisor(world.plan, leader_plan, config)


# -- comparison --------------------------------------------------------------------------------

@dataclass
class FieldDiff:
    """How one field of the replay compares with the recording.

    ``max_abs`` is the largest absolute difference of a numeric field (``None`` for flags and
    strings); ``differ`` counts values that differ by more than the tolerance (or at all, for
    flags, strings and presence); ``compared`` counts the values compared."""

    name: str
    max_abs: float | None = None
    differ: int = 0
    compared: int = 0
    #: the largest absolute difference where both percepts are valid (placeholders such as
    #: ``τ = 1e6`` of an invalid percept left out)
    max_abs_valid: float | None = None

    def add_number(self, a: float | None, b: float | None, tol: float,
                   both_valid: bool = True) -> None:
        self.compared += 1
        if a is None or b is None:
            if (a is None) != (b is None):
                self.differ += 1
            return
        d = abs(float(a) - float(b))
        self.max_abs = d if self.max_abs is None else max(self.max_abs, d)
        if both_valid:
            self.max_abs_valid = d if self.max_abs_valid is None else max(self.max_abs_valid, d)
        if not d <= tol:
            self.differ += 1

    def add_exact(self, a: Any, b: Any) -> None:
        self.compared += 1
        if a != b:
            self.differ += 1


_LM_NUMBERS = ("bearing", "time_to_transit", "loom", "lateral", "support")
_LM_EXACT = ("valid", "reason")
_LEADER_NUMBERS = ("alpha", "r_x", "r_y", "virtual_loom", "bearing", "bearing_rate")
_LEADER_EXACT = ("valid", "virtual_loom_valid", "reason")


@dataclass
class ReplayReport:
    """Replayed against recorded percepts and commands for one vehicle.

    Attributes:
        vehicle: the vehicle.
        frames: frames replayed.
        recorded_perception: how the recorded percepts were made (``truth``/``vision``...).
        fields: ``name -> FieldDiff``, e.g. ``"landmarks.time_to_transit"``,
            ``"leader.alpha"``, ``"command.cmd_u"``, ``"command.mode"``.
        per_landmark: ``id -> {field -> FieldDiff}``.
        tolerance: the absolute tolerance used.
    """

    vehicle: str
    recorded_perception: str = ""
    frames: int = 0
    fields: dict[str, FieldDiff] = field(default_factory=dict)
    per_landmark: dict[str, dict[str, FieldDiff]] = field(default_factory=dict)
    tolerance: float = TOLERANCE

    def _f(self, name: str) -> FieldDiff:
        if name not in self.fields:
            self.fields[name] = FieldDiff(name)
        return self.fields[name]

    def compare_percepts(self, recorded: Percept, replayed: Percept) -> None:
        """Add one frame's percepts to the comparison."""
        tol = self.tolerance
        self.frames += 1
        self._f("t").add_number(recorded.t, replayed.t, tol)
        self._f("speed").add_number(recorded.speed, replayed.speed, tol)
        self._f("yaw_rate").add_number(recorded.yaw_rate, replayed.yaw_rate, tol)
        for lid in sorted(set(recorded.landmarks) | set(replayed.landmarks)):
            a, b = recorded.landmarks.get(lid), replayed.landmarks.get(lid)
            per = self.per_landmark.setdefault(lid, {})
            for fd in (self._f("landmarks.presence"),
                       per.setdefault("presence", FieldDiff(f"{lid}.presence"))):
                fd.add_exact(a is None, b is None)
            if a is None or b is None:
                continue
            ok = a.valid and b.valid
            for name in _LM_NUMBERS:
                for fd in (self._f(f"landmarks.{name}"),
                           per.setdefault(name, FieldDiff(f"{lid}.{name}"))):
                    fd.add_number(getattr(a, name), getattr(b, name), tol, ok)
            for name in _LM_EXACT:
                for fd in (self._f(f"landmarks.{name}"),
                           per.setdefault(name, FieldDiff(f"{lid}.{name}"))):
                    fd.add_exact(getattr(a, name), getattr(b, name))
        la, lb = recorded.leader, replayed.leader
        self._f("leader.presence").add_exact(la is None, lb is None)
        if la is not None and lb is not None:
            ok = la.valid and lb.valid
            for name in _LEADER_NUMBERS:
                self._f(f"leader.{name}").add_number(getattr(la, name), getattr(lb, name), tol,
                                                     ok)
            for name in _LEADER_EXACT:
                self._f(f"leader.{name}").add_exact(getattr(la, name), getattr(lb, name))

    def compare_command(self, recorded_u: float | None, replayed_u: float,
                        recorded_mode: str | None, replayed_mode: str) -> None:
        """Add one tick's command (curvature, 1/m) and active primitive."""
        self._f("command.cmd_u").add_number(recorded_u, replayed_u, self.tolerance)
        self._f("command.mode").add_exact(recorded_mode, replayed_mode)

    @property
    def identical(self) -> bool:
        """Every compared value agrees within the tolerance."""
        return self.frames > 0 and all(f.differ == 0 for f in self.fields.values())

    @property
    def max_abs_percept(self) -> float:
        """The largest absolute difference over the percepts' numeric fields."""
        vals = [f.max_abs for n, f in self.fields.items()
                if not n.startswith("command.") and f.max_abs is not None]
        return max(vals, default=0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report."""
        return {"vehicle": self.vehicle, "frames": self.frames,
                "recorded_perception": self.recorded_perception, "tolerance": self.tolerance,
                "identical": self.identical, "max_abs_percept": self.max_abs_percept,
                "fields": {n: dataclasses.asdict(f) for n, f in self.fields.items()},
                "per_landmark": {lid: {n: dataclasses.asdict(f) for n, f in d.items()}
                                 for lid, d in self.per_landmark.items()}}

    def table(self) -> str:
        """A text table of the comparison, one row per field."""
        lines = [f"{'field':28s} {'max |diff|':>11s} {'both valid':>11s} {'differ':>7s} "
                 f"{'compared':>9s}"]
        for name, f in self.fields.items():
            mx = "-" if f.max_abs is None else f"{f.max_abs:.3g}"
            mv = "-" if f.max_abs_valid is None else f"{f.max_abs_valid:.3g}"
            lines.append(f"{name:28s} {mx:>11s} {mv:>11s} {f.differ:7d} {f.compared:9d}")
        verdict = (f"IDENTICAL: every field within {self.tolerance:g}" if self.identical else
                   f"DIFFERENT: {sum(1 for f in self.fields.values() if f.differ)} field(s) "
                   "differ")
        differing = [f"{lid}.{n}" for lid, d in self.per_landmark.items()
                     for n, f in d.items() if f.differ]
        if differing:
            verdict += "; landmarks: " + ", ".join(differing[:12])
            if len(differing) > 12:
                verdict += f", ... ({len(differing)} in all)"
        return "\n".join(lines + [verdict])


# -- reading ticks ---------------------------------------------------------------------------

@dataclass
class _Tick:
    """Everything recorded for one vehicle at one control tick."""

    t: float
    vehicle: str
    ns: int = 0
    odometry: dict[str, Any] | None = None
    truth: dict[str, Any] | None = None
    command: dict[str, Any] | None = None
    mode: str | None = None
    image: dict[str, Any] | None = None
    overlay: dict[str, Any] | None = None
    percept: dict[str, Any] | None = None
    switches: list[dict[str, Any]] = field(default_factory=list)


def decode_image(message: Mapping[str, Any], where: str = "") -> np.ndarray:
    """The RGB image of a ``foxglove.CompressedImage`` message (JSON, base64 data).

    Raises RecordingError when the data is not a decodable JPEG/PNG."""
    try:
        raw = base64.b64decode(message["data"], validate=True)
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"image {where} has no valid base64 data ({exc})") from None
    bgr = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RecordingError(f"image {where} ({message.get('format', '?')}, {len(raw)} bytes) "
                             "cannot be decoded")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def iter_ticks(recording: Recording) -> Iterator[_Tick]:
    """The recording's control ticks, vehicle by vehicle, in time order (streamed: one tick
    per vehicle is held in memory)."""
    open_ticks: dict[str, _Tick] = {}
    for msg in recording.messages():
        parts = msg.topic.strip("/").split("/")
        if len(parts) < 2 or parts[0] == "trial":
            continue
        vehicle, kind = parts[0], "/".join(parts[1:])
        if kind not in ("odometry", "wheel_command", "mode", "switch", "camera/image",
                        "camera/overlay", "percept"):
            continue
        ns = msg.log_time_ns
        tick = open_ticks.get(vehicle)
        if tick is None or ns != tick.ns:
            if tick is not None:
                yield tick
            tick = open_ticks[vehicle] = _Tick(msg.t, vehicle, ns)
        d = msg.data
        if isinstance(d, dict) and isinstance(d.get("t"), int | float):
            tick.t = float(d["t"])  # the exact time (the log time is rounded to 1 ns)
        if kind == "odometry":
            tick.odometry, tick.truth = d.get("odometry"), d.get("truth")
        elif kind == "wheel_command":
            tick.command = d
        elif kind == "mode":
            tick.mode = d.get("mode")
        elif kind == "switch":
            tick.switches.append(d)
        elif kind == "camera/image":
            tick.image = d
        elif kind == "camera/overlay":
            tick.overlay = d
        else:
            tick.percept = d.get("percept")
    yield from open_ticks.values()


def _sample_from_tick(tick: _Tick, cmd_u: float | None = None, mode: str | None = None
                      ) -> VehicleSample | None:
    if tick.odometry is None or tick.command is None:
        return None
    o, tr, c = tick.odometry, tick.truth or tick.odometry, tick.command
    return VehicleSample(
        tick.t, tick.vehicle, tr["x"], tr["y"], tr["theta"], tr["v"], tr["omega"],
        o["x"], o["y"], o["theta"], o["v"], o["omega"], c["cmd_v"],
        c["cmd_u"] if cmd_u is None else cmd_u, c["wheel_left"], c["wheel_right"],
        bool(c["saturated"]), mode or tick.mode or "")


def meta_from_dict(meta: Mapping[str, Any], **changes: Any) -> TrialMeta:
    """The :class:`TrialMeta` of a recording's ``/trial/meta`` message, with ``changes`` (field
    values) applied.

    Raises:
        ValueError: the message is malformed (a field of the wrong type, a camera without its
            intrinsics).
    """
    try:
        base = TrialMeta(
            world_name=str(meta.get("world_name", "")), world_text=str(meta.get("world_text", "")),
            seed=int(meta.get("seed", 0)), perception=str(meta.get("perception", "")),
            physics_hz=float(meta.get("physics_hz", 0.0)),
            control_hz=float(meta.get("control_hz", 0.0)),
            vehicles=[str(v) for v in meta.get("vehicles", [])],
            cameras={str(k): camera_info_from_dict(v)
                     for k, v in (meta.get("cameras") or {}).items()},
            versions=dict(meta.get("versions") or {}), settings=dict(meta.get("settings") or {}))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"the recording's /trial/meta message is malformed ({exc})") from None
    return replace(base, **changes)


class OdometryClock:
    """The time stamp of a simulated rover's odometry reading at a control tick.

    A recording without the odometry's own time (``odometry.t``) gets it reconstructed: the
    simulated rover's odometry (``robots.odometry.WheelOdometry``) adds ``dt = 1/physics_hz``
    per physics step, so after ``k = round(t * physics_hz)`` steps its clock is that float sum,
    which differs from the tick time ``k / physics_hz`` in the last bits. Time-to-transit
    divides by time differences, so the estimator is given the same clock as in the trial.
    With ``physics_hz = 0`` (real footage) the tick time is used as it is.
    """

    def __init__(self, physics_hz: float) -> None:
        self.dt = 1.0 / physics_hz if physics_hz > 0 else 0.0
        self.hz = physics_hz
        self.k = 0
        self.t = 0.0

    def __call__(self, tick_t: float) -> float:
        if self.dt == 0.0:
            return tick_t
        target = int(round(tick_t * self.hz))
        if target < self.k:  # time went backwards: start again
            self.k, self.t = 0, 0.0
        while self.k < target:
            self.t += self.dt
            self.k += 1
        return self.t


# -- replay of a recording -------------------------------------------------------------------

@dataclass
class ReplayResult:
    """What :func:`replay_recording` did: one report per replayed vehicle."""

    path: Path
    reports: dict[str, ReplayReport]
    out: Path | None
    truncated: bool

    @property
    def identical(self) -> bool:
        return bool(self.reports) and all(r.identical for r in self.reports.values())


def replay_recording(
    path: str | os.PathLike, *,
    percept_fn: PerceptFn | Callable[[str], PerceptFn] | None = None,
    controller_factory: Callable[[str], Callable[[Percept], float]] | None = None,
    overrides: Mapping[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    frame_format: str | None = None,
    tolerance: float = TOLERANCE,
    vehicles: Sequence[str] | None = None,
) -> ReplayResult:
    """Replay a recording through perception and control and compare (module docstring).

    Args:
        path: the ``.mcap`` recording (a truncated one replays up to its last chunk).
        percept_fn: a percept function for all vehicles, or a factory ``vehicle -> percept
            function``; ``None``: :func:`perceiver_from_meta` with ``overrides``.
        controller_factory: ``vehicle -> controller(percept) -> curvature``; ``None``:
            :func:`supervisor_of` with ``overrides``. A controller with an ``active``
            attribute (the supervisor) is compared on the mode too.
        overrides: dotted settings, ``vision.*`` (estimator) and ``supervisor.*``.
        out: write the replayed stream to this new recording.
        frame_format: frame encoding of ``out`` (default: the recording's).
        tolerance: absolute tolerance of "identical".
        vehicles: replay only these vehicles (default: every vehicle with frames).

    Raises:
        RecordingError: the recording is unreadable, has no metadata or no camera frames.
        ValueError: a bad override.
    """
    overrides = dict(overrides or {})
    for key in overrides:
        if not key.startswith(("vision.", "supervisor.")):
            raise ValueError(f"setting {key!r}: only vision.* and supervisor.* settings can be "
                             "changed in a replay")
    rec = open_recording(path)
    meta = rec.require_meta()
    framed = [t.split("/")[1] for t in rec.topics("foxglove.CompressedImage")
              if t.endswith("/camera/image")]
    targets = [v for v in framed if vehicles is None or v in vehicles]
    if not targets:
        raise RecordingError(f"{rec.path}: no camera frames to replay"
                             + (f" for {', '.join(vehicles)}" if vehicles else "")
                             + " (record with frames: a vision trial, or render_frames)")
    fns: dict[str, PerceptFn] = {}
    ctrls: dict[str, Callable[[Percept], float] | None] = {}
    for v in targets:
        if percept_fn is None:
            fns[v] = perceiver_from_meta(meta, v, overrides)
        elif _is_factory(percept_fn):
            fns[v] = percept_fn(v)  # type: ignore[call-arg,assignment]
        else:
            fns[v] = percept_fn  # type: ignore[assignment]
        if controller_factory is not None:
            ctrls[v] = controller_factory(v)
        elif world_of(meta) is not None:
            ctrls[v] = supervisor_of(meta, v, overrides)
        # else: real footage without a world has no plan; only percepts are compared
    reports = {v: ReplayReport(v, str(meta.get("perception", "")), tolerance=tolerance)
               for v in targets}
    recorder = None
    if out is not None:
        rec_opts = meta.get("recording", {})
        recorder = McapRecorder(out, frame_format=frame_format or rec_opts.get("frame_format",
                                                                               "png"))
        settings = dict(meta.get("settings", {}))
        settings["replay"] = {"source": str(rec.path), "overrides": overrides,
                              "recorded_perception": meta.get("perception", "")}
        recorder.start(meta_from_dict(meta, perception="replay", settings=settings))
    simulated = meta.get("perception") in ("vision", "truth")
    clocks = {v: OdometryClock(float(meta.get("physics_hz") or 0.0) if simulated else 0.0)
              for v in targets}
    n_switch = {v: 0 for v in targets}
    modes: dict[str, str | None] = {}
    t_end = 0.0
    for tick in iter_ticks(rec):
        t_end = max(t_end, tick.t)
        if tick.mode is not None:
            modes[tick.vehicle] = tick.mode
        v = tick.vehicle
        if v not in reports or tick.image is None:
            if recorder is not None:
                for sw in tick.switches:
                    recorder.switch(SwitchEvent(sw["t"], v, sw["from_primitive"],
                                                sw["to_primitive"], sw["reason"]))
                sample = _sample_from_tick(tick)
                if sample is not None:
                    recorder.vehicle(sample)
            continue
        if tick.odometry is None:
            log.warning("%s: frame of %s at t=%.3f s has no odometry; skipped", rec.path, v,
                        tick.t)
            continue
        rgb = decode_image(tick.image, f"of {v} at t={tick.t:.3f} s")
        o = tick.odometry
        odo_t = o["t"] if "t" in o else clocks[v](tick.t)
        odo = Odometry(odo_t, o["v"], o["omega"], o["x"], o["y"], o["theta"])
        percept = fns[v](rgb, odo)
        if percept.t != tick.t:
            percept = replace(percept, t=tick.t)  # the trial stamps percepts with the tick
        report = reports[v]
        if tick.percept is not None:
            report.compare_percepts(percept_from_dict(tick.percept), percept)
        ctrl = ctrls.get(v)
        u, mode = None, None
        if ctrl is not None:
            u = float(ctrl(percept))
            mode = getattr(ctrl, "active", None)
            report.compare_command(None if tick.command is None else tick.command["cmd_u"], u,
                                   modes.get(v), mode if mode is not None else modes.get(v))
        if recorder is not None:
            switches = getattr(ctrl, "switches", [])
            for sw in switches[n_switch[v]:]:
                recorder.switch(SwitchEvent(sw.t, v, sw.from_primitive, sw.to_primitive,
                                            sw.reason))
            n_switch[v] = len(switches)
            sample = _sample_from_tick(tick, cmd_u=u, mode=mode)
            if sample is not None:
                recorder.vehicle(sample, odom_t=odo_t)
            else:
                o = tick.odometry
                recorder.odometry(tick.t, v, o["x"], o["y"], o["theta"], o["v"], o["omega"])
            recorder.frame(FrameSample(tick.t, v, rgb, percept))
    if recorder is not None:
        metrics = {"replay": {v: r.to_dict() for v, r in reports.items()}}
        recorder.close(TrialSummary(t_end, "replay", metrics))
    return ReplayResult(rec.path, reports, None if out is None else Path(out), rec.truncated)


def _is_factory(fn: Any) -> bool:
    """A percept-function factory takes one argument (the vehicle); a percept function two."""
    import inspect

    try:
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.default is inspect.Parameter.empty
                  and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    except (TypeError, ValueError):
        return False
    return len(params) == 1


# -- real footage ------------------------------------------------------------------------------

PERCEPT_CSV_COLUMNS = (
    "t", "frame", "speed", "yaw_rate", "kind", "id", "bearing", "time_to_transit", "loom",
    "lateral", "valid", "support", "reason", "alpha", "r_x", "r_y", "virtual_loom",
    "bearing_rate", "virtual_loom_valid",
)


def percept_rows(percept: Percept, frame: int | str = "") -> list[dict[str, Any]]:
    """One CSV row per landmark and one for the leader (columns
    :data:`PERCEPT_CSV_COLUMNS`); a percept with neither gives one ``kind="none"`` row."""
    base = {"t": percept.t, "frame": frame, "speed": percept.speed,
            "yaw_rate": percept.yaw_rate}
    rows = [{**base, "kind": "landmark", "id": lm.id, "bearing": lm.bearing,
             "time_to_transit": lm.time_to_transit, "loom": lm.loom,
             "lateral": "" if lm.lateral is None else lm.lateral, "valid": int(lm.valid),
             "support": lm.support, "reason": lm.reason}
            for lm in percept.landmarks.values()]
    if percept.leader is not None:
        ld = percept.leader
        rows.append({**base, "kind": "leader", "id": "leader", "bearing": ld.bearing,
                     "valid": int(ld.valid), "reason": ld.reason, "alpha": ld.alpha,
                     "r_x": ld.r_x, "r_y": ld.r_y, "virtual_loom": ld.virtual_loom,
                     "bearing_rate": ld.bearing_rate,
                     "virtual_loom_valid": int(ld.virtual_loom_valid)})
    if not rows:
        rows.append({**base, "kind": "none"})
    return rows


@dataclass
class VideoReplayResult:
    """What :func:`replay_video` did."""

    out: Path
    frames: int
    skipped: int
    fps: float
    percepts: list[Percept]


def replay_video(
    video: str | os.PathLike, odometry_csv: str | os.PathLike, camera_yaml: str | os.PathLike,
    out: str | os.PathLike, *,
    world: str | os.PathLike | None = None,
    percept_fn: PerceptFn | None = None,
    overrides: Mapping[str, Any] | None = None,
    fps: float | None = None,
    t0: float | None = None,
    vehicle: str = "rover",
    frame_format: str = "jpeg",
    record_frames: bool = True,
    max_frames: int | None = None,
) -> VideoReplayResult:
    """Run the estimator on a real rover's video and write its percepts.

    Frame ``i`` is at ``t0 + i / fps`` (``fps`` from the video unless given; ``t0`` defaults
    to the first odometry time), with the odometry interpolated there. Frames are undistorted
    when the camera file has distortion.

    Args:
        video, odometry_csv, camera_yaml: the inputs (formats in :mod:`trials.footage`).
        out: ``.mcap`` (a recording with the frames, odometry and percepts, replayable and
            exportable) or ``.csv`` (one row per landmark/leader percept per frame).
        world: a world file whose landmarks the rover remembers (odometry in world frame).
        percept_fn: replaces the estimator (tests, other estimators).
        overrides: ``vision.*`` settings of the estimator.
        record_frames: include the frames in an ``.mcap`` output.
        max_frames: stop after this many frames.

    Raises:
        FootageError: a bad input file; ValueError: a bad option.
    """
    from trials.footage import read_camera_yaml, read_odometry_csv, video_frames

    out = Path(out)
    if out.suffix.lower() not in (".mcap", ".csv"):
        raise ValueError(f"out must end in .mcap or .csv, got {out}")
    rate, frames = video_frames(video, fps)
    cam = read_camera_yaml(camera_yaml, rate_hz=rate)
    table = read_odometry_csv(odometry_csv)
    start = float(table.t[0]) if t0 is None else float(t0)
    world_obj = None
    world_text = ""
    if world is not None:
        from worlds.loader import load_world

        world_obj = load_world(world)
        world_text = world_obj.source.read_text() if world_obj.source else ""
    if percept_fn is None:
        from vision.estimator import EstimatorConfig

        config = apply_overrides(EstimatorConfig(), _split(overrides or {}, "vision"),
                                 "vision")
        lms = ({lm.id: (lm.position[0], lm.position[1], lm.radius)
                for lm in world_obj.landmarks} if world_obj is not None else {})
        percept_fn = VisionPerceiver(*camera_objects(cam.info), lms, config=config,
                                     dead_reckon=False)
    info = cam.info
    undistort = cam.distorted
    k = cam.camera_matrix
    d = np.asarray(cam.distortion, float)
    recorder = None
    writer = None
    fh = None
    if out.suffix.lower() == ".mcap":
        recorder = McapRecorder(out, frame_format=frame_format)
        recorder.start(TrialMeta(
            world_name=world_obj.name if world_obj is not None else "",
            world_text=world_text, seed=0, perception="replay", physics_hz=rate,
            control_hz=rate, vehicles=[vehicle], cameras={vehicle: info},
            settings={"replay": {"video": str(video), "odometry": str(odometry_csv),
                                 "camera": str(camera_yaml), "t0": start, "fps": rate,
                                 "overrides": dict(overrides or {})}}))
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        fh = open(out, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed below
        writer = csv.DictWriter(fh, fieldnames=PERCEPT_CSV_COLUMNS)
        writer.writeheader()
    percepts: list[Percept] = []
    skipped = 0
    t_last = start
    try:
        for i, rgb in frames:
            if max_frames is not None and len(percepts) >= max_frames:
                break
            if rgb.shape[:2] != (info.height, info.width):
                raise ValueError(f"{video}: frame {i} is {rgb.shape[1]}x{rgb.shape[0]} px, "
                                 f"the camera file says {info.width}x{info.height}")
            t = start + i / rate
            odo = table.at(t)
            if odo is None:
                skipped += 1
                continue
            if undistort:
                rgb = cv2.undistort(rgb, k, d)
            reading = Odometry(**odo)
            percept = percept_fn(rgb, reading)
            percepts.append(percept)
            t_last = t
            if recorder is not None:
                recorder.odometry(t, vehicle, odo["x"], odo["y"], odo["theta"], odo["v"],
                                  odo["omega"])
                if record_frames:
                    recorder.frame(FrameSample(t, vehicle, rgb, percept))
                else:
                    recorder.percept(t, vehicle, percept)
            else:
                assert writer is not None
                writer.writerows(percept_rows(percept, i))
    finally:
        if recorder is not None:
            recorder.close(TrialSummary(t_last, "replay", {"frames": len(percepts),
                                                           "skipped": skipped}))
        if fh is not None:
            fh.close()
    if skipped:
        log.warning("%s: %d frames outside the odometry's time span were skipped", video,
                    skipped)
    return VideoReplayResult(out, len(percepts), skipped, rate, percepts)

