"""Replay recorded camera runs through the vision stack.

:func:`replay_recording` reads a recording made by
:class:`trials.recording.recorder.McapRecorder` and, for each vehicle with camera frames, feeds
every recorded frame with the odometry of its tick (decoded by :mod:`trials.recording.ticks`)
to a percept function (by default :class:`trials.sim.perception.VisionPerceiver`, the trial's
own vision perception: :class:`vision.estimator.LoomEstimator` plus dead reckoning of the
landmarks it did not measure) and the resulting percepts to a fresh controller built from the
recorded world and settings (:func:`controller_of`: the
:class:`controllers.supervisor.Supervisor`, or tau balancing where the trial drove with it). It
compares, field by field, the replayed percepts and commands with the recorded ones
(:class:`trials.recording.diff.ReplayReport`). With unchanged settings and PNG frames
(lossless) the replay reproduces the recording; with a changed setting (``overrides``, e.g.
``{"vision.tracker.detector.threshold": 30}``) the report shows what changed. The replay is
open loop: the frames are the recorded ones, whatever the replayed commands would have done.
``out`` writes the replayed stream as a new recording. Real footage (a video file) goes
through :mod:`trials.recording.footage_replay`.

A percept function is any ``percept_fn(frame_rgb, odometry) -> Percept``; ``odometry`` is a
:class:`robots.odometry.Odometry` (``t`` s, ``v`` m/s, ``omega`` rad/s, pose ``x``, ``y``,
``theta``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from contract.percept import Percept, percept_from_dict
from controllers.supervisor import SupervisorConfig
from robots.odometry import Odometry
from trials.recording.diff import TOLERANCE, ReplayReport
from trials.recording.messages import camera_info_from_dict
from trials.recording.overrides import (
    SettingError,
    apply_overrides,
    overrides_under,
)
from trials.recording.reader import RecordingError, open_recording
from trials.recording.recorder import McapRecorder
from trials.recording.ticks import (
    OdometryClock,
    decode_image,
    iter_ticks,
    meta_from_dict,
    sample_from_tick,
)
from trials.sim.perception import VisionPerceiver
from trials.sim.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialSummary,
)
from trials.sim.vehicle import CONTROLLERS, builtin_controller, plan_controller

log = logging.getLogger(__name__)



PerceptFn = Callable[[np.ndarray, Odometry], Percept]
#: the settings key of a footage replay's recording (trials.recording.footage_replay): the
#: remembered landmarks and the vision overrides it was made with (read by :func:`footage_of`)
FOOTAGE_KEY = "footage"


# -- the trial's vision perception -------------------------------------------------------------

def perceiver_from_meta(meta: Mapping[str, Any], vehicle: str,
                        overrides: Mapping[str, Any] | None = None) -> VisionPerceiver:
    """The :class:`~trials.sim.perception.VisionPerceiver` the recorded trial used for ``vehicle``
    (``meta`` is the ``/trial/meta`` message), with ``vision.*`` overrides applied."""
    from vision.estimator import EstimatorConfig

    settings = meta.get("settings", {})
    camera = camera_info_from_dict(_camera_of(meta, vehicle))
    world = world_of(meta)
    footage = footage_of(meta)
    landmarks = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                 for lm in world.landmarks} if world is not None else {}
    if footage is not None and world is None:
        landmarks = footage["landmarks"]
    config = EstimatorConfig()
    if isinstance(settings.get("vision"), Mapping):
        config = apply_overrides(config, _flatten(settings["vision"]), "vision")
    if footage is not None:  # the settings the footage was replayed with
        config = apply_overrides(config, overrides_under(footage["overrides"], "vision"),
                                 "vision")
    config = apply_overrides(config, overrides_under(overrides or {}, "vision"), "vision")
    if footage is not None:  # as trials.recording.footage_replay perceives
        return VisionPerceiver(*camera_objects(camera), landmarks, config=config,
                               dead_reckon=False)
    from robots.urdf import RoverSpec

    leader_spec = RoverSpec.leader() if follows_of(meta, vehicle) is not None else None
    return VisionPerceiver.build(*camera_objects(camera), landmarks, leader_spec, config)


def footage_of(meta: Mapping[str, Any]) -> dict[str, Any] | None:
    """For a recording of real footage replayed through vision (a video or a ROS bag,
    :mod:`trials.recording.footage_replay`), or a replay of one: the remembered landmarks (id
    -> (x, y, radius)) and the dotted vision overrides it was replayed with; None for a trial's
    recording. Recordings written before the ``footage`` settings existed are recognised by
    their ``replay`` settings naming a video or a bag (their landmarks are the world's)."""
    settings = meta.get("settings", {})
    if not isinstance(settings, Mapping):
        return None
    f = settings.get(FOOTAGE_KEY)
    if isinstance(f, Mapping):
        lms = f.get("landmarks") if isinstance(f.get("landmarks"), Mapping) else {}
        ov = f.get("overrides") if isinstance(f.get("overrides"), Mapping) else {}
        try:
            landmarks = {str(k): (float(v[0]), float(v[1]), float(v[2]))
                         for k, v in lms.items()}
        except (TypeError, ValueError, IndexError):
            raise RecordingError("the recording's settings.footage.landmarks are not "
                                 "id -> [x, y, radius]") from None
        return {"landmarks": landmarks, "overrides": dict(ov)}
    r = settings.get("replay")
    if meta.get("perception") == "replay" and isinstance(r, Mapping) and (
            "video" in r or "bag" in r):
        ov = r.get("overrides") if isinstance(r.get("overrides"), Mapping) else {}
        return {"landmarks": {}, "overrides": dict(ov)}
    return None


def camera_objects(info: CameraInfo) -> tuple[Any, Any]:
    """The ``robots.camera`` intrinsics and mount of a recorded or calibrated camera (its
    ``yaw_deg`` is the optical axis's heading, near its mount kind's)."""
    from robots.camera import MOUNT_YAW_DEG, CameraIntrinsics, CameraMount

    # (an unknown mount kind is refused by CameraMount, naming it)
    yaw_offset = math.remainder(float(info.yaw_deg) - MOUNT_YAW_DEG.get(info.mount, 0.0), 360.0)
    return (CameraIntrinsics(info.width, info.height, info.fx, info.fy, info.cx, info.cy),
            CameraMount(info.mount, tuple(info.offset_m), info.pitch_deg, yaw_offset,
                        info.roll_deg))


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
    """The recorded world (``worlds.types.World``) at the recorded scale, or ``None`` when the
    recording has no world text (real footage)."""
    text = meta.get("world_text") or ""
    if not text.strip():
        return None
    from worlds.schema import parse_world

    settings = meta.get("settings", {})
    return parse_world(text, path=f"<world {meta.get('world_name', '?')} in recording>",
                       scale=settings.get("scale"), files_dir=world_folder(settings))


def world_folder(settings: Any) -> Path | None:
    """The folder of the recorded trial's world file (``settings.world_folder``), where its
    mesh and image files are, when it exists here; else None (the working folder)."""
    folder = settings.get("world_folder") if isinstance(settings, Mapping) else None
    return Path(folder) if isinstance(folder, str) and Path(folder).is_dir() else None


def supervisor_config_of(meta: Mapping[str, Any],
                         overrides: Mapping[str, Any] | None = None) -> SupervisorConfig:
    """The recorded trial's supervisor settings, with ``supervisor.*`` overrides applied."""
    settings = meta.get("settings", {})
    config = SupervisorConfig()
    if isinstance(settings, Mapping) and isinstance(settings.get("supervisor"), Mapping):
        config = apply_overrides(config, dict(settings["supervisor"]), "supervisor")
    return apply_overrides(config, overrides_under(overrides or {}, "supervisor"), "supervisor")


def _vehicle_entry(meta: Mapping[str, Any], vehicle: str
                   ) -> tuple[Mapping[str, Any], Mapping[str, Any] | None]:
    """The recording's settings, and ``vehicle``'s entry in their vehicle list (``{}`` when
    it is not listed; ``None`` when the settings have no vehicle list)."""
    settings = meta.get("settings", {})
    if not isinstance(settings, Mapping):
        return {}, None
    listed = settings.get("vehicles")
    if not isinstance(listed, list):
        return settings, None
    return settings, next((e for e in listed
                           if isinstance(e, Mapping) and e.get("name") == vehicle), {})


def controller_name_of(meta: Mapping[str, Any], vehicle: str) -> str:
    """The controller setting the recorded trial gave ``vehicle`` (``"plan"``, ``"supervisor"``,
    ``"tau-balancing"`` or a factory's name): from the settings' vehicle list, else the
    trial's ``controller`` for its subject (the follower) and ``"plan"`` for a leader."""
    settings, entry = _vehicle_entry(meta, vehicle)
    if entry is not None:
        name = entry.get("controller", "plan")
    else:
        name = settings.get("controller", "plan") if vehicle == "follower" else "plan"
    return name if isinstance(name, str) else "plan"


def controller_of(meta: Mapping[str, Any], vehicle: str,
                  overrides: Mapping[str, Any] | None = None
                  ) -> Callable[[Percept], float] | None:
    """A fresh controller as the recorded trial built it for ``vehicle``
    (:func:`trials.sim.vehicle.builtin_controller`, as a trial builds it): the supervisor,
    with ``supervisor.*`` overrides, or tau balancing, as its ``controller`` setting and the
    world's plan name it; ``None`` for a user's controller (a factory is not rebuilt: only the
    percepts are compared)."""
    name = controller_name_of(meta, vehicle)
    if name not in CONTROLLERS:
        log.info("vehicle %s drove with controller %s: only its percepts are replayed",
                 vehicle, name)
        return None
    world = world_of(meta)
    if world is None:
        raise RecordingError("the recording has no world file text: no plan to replay")
    if name == "plan":
        name = plan_controller(world)
    changed = overrides_under(overrides or {}, "supervisor")
    if name == "tau-balancing" and changed:
        raise SettingError(f"setting supervisor.{next(iter(changed))}: vehicle {vehicle} "
                           "drove with tau balancing, not the supervisor")
    return builtin_controller(name, world, supervisor_config_of(meta, overrides),
                              follows_of(meta, vehicle) is not None)


def follows_of(meta: Mapping[str, Any], vehicle: str) -> str | None:
    """The vehicle ``vehicle`` followed in the recorded trial (``None``: none): from the
    settings' vehicle list, or, in recordings without one, the follower of a ``leader`` trial."""
    settings, entry = _vehicle_entry(meta, vehicle)
    if entry is not None:
        follows = entry.get("follows")
        return follows if isinstance(follows, str) else None
    if settings.get("leader") and vehicle == "follower":
        return "leader"
    return None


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
            :func:`controller_of` with ``overrides`` (the recorded trial's supervisor or
            tau balancing). A controller with an ``active`` attribute is compared on the mode
            too.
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
            raise SettingError(f"setting {key!r}: only vision.* and supervisor.* settings can be "
                             "changed in a replay")
    rec = open_recording(path)
    meta = rec.require_meta()
    framed = [t.split("/")[1] for t in rec.topics("foxglove.CompressedImage")
              if t.endswith("/camera/image")]
    unknown = sorted(set(vehicles or ()) - set(meta.get("vehicles") or framed))
    if unknown:
        raise RecordingError(f"{rec.path}: no vehicle {', '.join(map(repr, unknown))} "
                             f"(vehicles: {', '.join(meta.get('vehicles') or framed) or 'none'})")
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
        elif world_of(meta) is not None and footage_of(meta) is None:
            ctrls[v] = controller_of(meta, v, overrides)
        # else: real footage has no recorded commands (and without a world no plan); only
        # percepts are compared
    reports = {v: ReplayReport(v, str(meta.get("perception", "")), tolerance=tolerance)
               for v in targets}
    recorder = None
    if out is not None:
        rec_opts = meta.get("recording", {})
        # written beside ``out`` and renamed there when complete: a replay that fails part-way
        # leaves ``out`` as it was
        partial = Path(out).with_name(Path(out).name + ".partial")
        recorder = McapRecorder(partial, frame_format=frame_format or rec_opts.get(
            "frame_format", "png"))
        settings = dict(meta.get("settings", {}))
        settings["replay"] = {"source": str(rec.path), "overrides": overrides,
                              "recorded_perception": meta.get("perception", "")}
        replay_meta = meta_from_dict(meta, perception="replay", settings=settings)
    try:
        if recorder is not None:
            recorder.start(replay_meta)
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
                    sample = sample_from_tick(tick)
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
                sample = sample_from_tick(tick, cmd_u=u, mode=mode)
                if sample is not None:
                    recorder.vehicle(sample, odom_t=odo_t)
                else:
                    o = tick.odometry
                    recorder.odometry(tick.t, v, o["x"], o["y"], o["theta"], o["v"], o["omega"])
                recorder.frame(FrameSample(tick.t, v, rgb, percept))
        if recorder is not None:
            metrics = {"replay": {v: r.to_dict() for v, r in reports.items()}}
            recorder.close(TrialSummary(t_end, "replay", metrics))
    except BaseException:
        if recorder is not None:
            with contextlib.suppress(Exception):  # the partial file is dropped either way
                recorder.close(None)
            partial.unlink(missing_ok=True)
        raise
    if recorder is not None:
        os.replace(partial, out)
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


