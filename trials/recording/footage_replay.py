"""Real footage through the vision stack: a video file, an odometry CSV and a camera YAML in,
percepts out.

:func:`replay_video` runs the trial's own vision perception
(:class:`trials.sim.perception.VisionPerceiver`) on each frame of a video (formats in
:mod:`trials.recording.footage`) and writes the percepts to MCAP (``.mcap``) or CSV
(``.csv``, columns :data:`PERCEPT_CSV_COLUMNS` and the region bands' :data:`REGION_CSV_COLUMNS`,
one row per landmark and per leader percept per frame).
"""

from __future__ import annotations

import csv
import logging
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from contract.checks import check_number
from contract.percept import REGION_NAMES, Percept
from robots.odometry import Odometry
from trials.recording.downscale import average_blocks, check_downscale, downscaled_camera
from trials.recording.footage import CameraFile, FootageError, OdometryTable
from trials.recording.overrides import apply_overrides, overrides_under
from trials.recording.recorder import McapRecorder
from trials.recording.replay import FOOTAGE_KEY, PerceptFn, camera_objects
from trials.recording.undistort import Undistorter
from trials.sim.perception import VisionPerceiver
from trials.sim.stream import (
    FrameSample,
    TrialMeta,
    TrialSummary,
)

log = logging.getLogger(__name__)

#: the highest frame rate a video may be given (Hz): above, ``i / fps`` is no clock
MAX_FPS = 10000.0


PERCEPT_CSV_COLUMNS = (
    "t", "frame", "speed", "yaw_rate", "kind", "id", "bearing", "time_to_transit", "loom",
    "lateral", "valid", "support", "reason", "alpha", "r_x", "r_y", "virtual_loom",
    "bearing_rate", "virtual_loom_valid",
)


#: The region bands' columns (docs/math.md, "Region time-to-transit"), named as the Gymnasium
#: observation's entries (``trials.gym.observation``): ``region.<band>.tau_s`` (s) and
#: ``region.<band>.valid`` (0 or 1) per band of :data:`contract.percept.REGION_NAMES`.
REGION_CSV_COLUMNS = tuple(f"region.{name}.{field}" for name in REGION_NAMES
                           for field in ("tau_s", "valid"))


def region_values(percept: Percept) -> dict[str, Any]:
    """The :data:`REGION_CSV_COLUMNS` of ``percept`` (empty for a band it does not have)."""
    out: dict[str, Any] = {}
    for name in REGION_NAMES:
        region = percept.regions.get(name)
        out[f"region.{name}.tau_s"] = "" if region is None else region.time_to_transit
        out[f"region.{name}.valid"] = "" if region is None else int(region.valid)
    return out


def percept_rows(percept: Percept, frame: int | str = "", regions: bool = False
                 ) -> list[dict[str, Any]]:
    """One CSV row per landmark and one for the leader (columns
    :data:`PERCEPT_CSV_COLUMNS`); a percept with neither gives one ``kind="none"`` row. With
    ``regions`` every row also holds the frame's region bands (:data:`REGION_CSV_COLUMNS`), as
    it holds the frame's ``speed`` and ``yaw_rate``."""
    base = {"t": percept.t, "frame": frame, "speed": percept.speed,
            "yaw_rate": percept.yaw_rate, **(region_values(percept) if regions else {})}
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
    landmarks: str | os.PathLike | None = None,
    percept_fn: PerceptFn | None = None,
    overrides: Mapping[str, Any] | None = None,
    fps: float | None = None,
    t0: float | None = None,
    vehicle: str = "rover",
    frame_format: str = "jpeg",
    record_frames: bool = True,
    max_frames: int | None = None,
    downscale: int = 1,
) -> VideoReplayResult:
    """Run the estimator on a real rover's video and write its percepts.

    Frame ``i`` is at ``t0 + i / fps`` (``fps`` from the video unless given; ``t0`` defaults
    to the first odometry time), with the odometry interpolated there. Frames are undistorted
    when the camera file has distortion.

    Args:
        video, odometry_csv, camera_yaml: the inputs (formats in :mod:`trials.recording.footage`).
        out: ``.mcap`` (a recording with the frames, odometry and percepts, replayable and
            exportable) or ``.csv`` (one row per landmark/leader percept per frame).
        world: a world file whose landmarks the rover remembers (odometry in world frame).
        landmarks: instead of ``world``, a CSV file of them
            (:mod:`trials.recording.landmarks_file`).
        percept_fn: replaces the estimator (tests, other estimators).
        overrides: ``vision.*`` settings of the estimator.
        record_frames: include the frames in an ``.mcap`` output.
        max_frames: stop after this many frames.
        downscale: average the frames over blocks of this many pixels a side first
            (:mod:`trials.recording.downscale`).

    Raises:
        FootageError: a bad input file; ValueError: a bad option.
    """
    from trials.recording.footage import read_camera_yaml, read_odometry_csv, video_frames

    out = Path(out)
    check_out(out)
    if fps is not None:
        check_number("fps", fps, gt=0, le=MAX_FPS)
    if t0 is not None:
        check_number("t0 (s)", t0)
    rate, frames = video_frames(video, fps)
    cam = read_camera_yaml(camera_yaml, rate_hz=rate)
    table = read_odometry_csv(odometry_csv)
    start = float(table.t[0]) if t0 is None else float(t0)
    timed = ((i, start + i / rate, rgb) for i, rgb in frames)
    return replay_frames(
        timed, cam, table, out, source=str(video), world=world, landmarks=landmarks,
        percept_fn=percept_fn,
        overrides=overrides, vehicle=vehicle, frame_format=frame_format,
        record_frames=record_frames, max_frames=max_frames, downscale=downscale,
        settings={"video": str(video), "odometry": str(odometry_csv),
                  "camera": str(camera_yaml), "t0": start, "fps": rate})


def check_out(out: Path) -> None:
    """Raise ValueError unless ``out`` ends in ``.mcap`` or ``.csv``."""
    if out.suffix.lower() not in (".mcap", ".csv"):
        raise ValueError(f"out must end in .mcap or .csv, got {out}")


def replay_frames(
    frames: Iterable[tuple[Any, ...]], cam: CameraFile, table: OdometryTable,
    out: str | os.PathLike, *, source: str,
    world: str | os.PathLike | None = None,
    landmarks: str | os.PathLike | None = None,
    percept_fn: PerceptFn | None = None,
    overrides: Mapping[str, Any] | None = None,
    vehicle: str = "rover",
    frame_format: str = "jpeg",
    record_frames: bool = True,
    max_frames: int | None = None,
    settings: Mapping[str, Any] | None = None,
    downscale: int = 1,
) -> VideoReplayResult:
    """The one path of real footage (a video file, a ROS bag) through the vision perception.

    ``frames`` yields ``(index, t, image)`` in time order (``image`` RGB ``(H, W, 3)`` or grey
    ``(H, W)`` uint8, ``t`` in the odometry's clock), or ``(index, t, image, jpeg)`` with the
    JPEG bytes ``image`` was decoded from (a bag's ``CompressedImage``; None for other
    frames): an ``.mcap`` output with JPEG frames keeps those bytes unchanged when the image
    is perceived as decoded (no undistortion, no downscaling), so a replay of that recording
    decodes what this replay perceived. Each frame gets the odometry of
    ``table`` interpolated at ``t`` (frames outside its span are skipped) and goes to
    ``percept_fn`` (default: :class:`~trials.sim.perception.VisionPerceiver` of the camera
    ``cam`` and the landmarks of ``world``, or of the ``landmarks`` CSV file,
    :mod:`trials.recording.landmarks_file`). ``out`` (``.mcap`` or ``.csv``) is written under a
    temporary name and renamed when complete; on an error nothing is left at ``out``.
    ``settings`` go into the recording's ``settings.replay`` (with the overrides);
    ``source`` names the input in messages. ``downscale`` > 1 averages the undistorted
    frames over blocks of that many pixels a side, and the estimator and the recording get
    the smaller camera (:mod:`trials.recording.downscale`).
    """
    out = Path(out)
    check_out(out)
    n = check_downscale(downscale, cam.info.width, cam.info.height, source)
    seen = downscaled_camera(cam, n) if n > 1 else cam  # the camera of the frames perceived
    rate = float(cam.info.rate_hz)
    world_obj = None
    world_text = ""
    remembered: dict[str, tuple[float, float, float]] = {}
    if world is not None and landmarks is not None:
        raise ValueError("give either a world file or a landmarks file, not both")
    if world is not None:
        from worlds.loader import load_world

        world_obj = load_world(world)
        world_text = world_obj.source.read_text() if world_obj.source else ""
        remembered = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                      for lm in world_obj.landmarks}
    elif landmarks is not None:
        from trials.recording.landmarks_file import read_landmarks_csv

        remembered = read_landmarks_csv(landmarks)
    if percept_fn is None:
        from vision.estimator import EstimatorConfig

        config = apply_overrides(EstimatorConfig(), overrides_under(overrides or {}, "vision"),
                                 "vision")
        percept_fn = VisionPerceiver(*camera_objects(seen.info), remembered, config=config,
                                     dead_reckon=False)
    info = cam.info
    undistort = Undistorter(cam)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    recorder = None
    writer = None
    fh = None
    meta = None
    if out.suffix.lower() == ".mcap":
        recorder = McapRecorder(partial, frame_format=frame_format)
        meta = TrialMeta(
            world_name=world_obj.name if world_obj is not None else "",
            world_text=world_text, seed=0, perception="replay", physics_hz=rate,
            control_hz=rate, vehicles=[vehicle], cameras={vehicle: seen.info},
            settings={"replay": {**dict(settings or {}),
                                 **({"downscale": n} if n > 1 else {}),
                                 "overrides": dict(overrides or {}),
                                 **({"landmarks_file": str(landmarks)}
                                    if landmarks is not None else {})},
                      # what a replay of this recording needs to perceive as this replay did
                      # (trials.recording.replay.footage_of)
                      FOOTAGE_KEY: {"landmarks": {k: list(v) for k, v in remembered.items()},
                                    "overrides": dict(overrides or {})}})
    else:
        fh = open(partial, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed below
        writer = csv.DictWriter(fh, fieldnames=(*PERCEPT_CSV_COLUMNS, *REGION_CSV_COLUMNS))
        writer.writeheader()
    percepts: list[Percept] = []
    skipped = 0
    t_last = 0.0
    done = False
    try:
        for i, t, rgb, *encoded in frames:
            decoded = rgb
            if max_frames is not None and len(percepts) >= max_frames:
                break
            if rgb.shape[:2] != (info.height, info.width):
                raise ValueError(f"{source}: frame {i} is {rgb.shape[1]}x{rgb.shape[0]} px, "
                                 f"the camera says {info.width}x{info.height}")
            odo = table.at(t)
            if odo is None:
                skipped += 1
                continue
            rgb = undistort(rgb)
            if n > 1:
                rgb = average_blocks(rgb, n)
            reading = Odometry(**odo)
            percept = percept_fn(rgb, reading)
            percepts.append(percept)
            t_last = t
            if recorder is not None:
                if t < 0:
                    raise FootageError(
                        f"{source}: frame {i} is at {t:g} s, before 0 on the odometry's clock; "
                        f"an .mcap output keeps times >= 0 (MCAP's log times have no sign): "
                        f"write a .csv" + (", or start later with --t0" if "t0" in (
                            settings or {}) else ""))
                if meta is not None:  # the recording starts at the first frame (TrialMeta.t0)
                    recorder.start(replace(meta, t0=t))
                    meta = None
                recorder.odometry(t, vehicle, odo["x"], odo["y"], odo["theta"], odo["v"],
                                  odo["omega"])
                if record_frames:
                    jpeg = encoded[0] if encoded and rgb is decoded and rgb.ndim == 3 else None
                    recorder.frame(FrameSample(t, vehicle, rgb, percept, jpeg=jpeg))
                else:
                    recorder.percept(t, vehicle, percept)
            else:
                assert writer is not None
                writer.writerows(percept_rows(percept, i, regions=True))
        if not percepts:
            raise FootageError(
                f"{source}: no frame lies within the odometry's time span "
                f"{table.t[0]:.3f}-{table.t[-1]:.3f} s ({skipped} frames outside it); are the "
                f"clocks the same?" + (" (see --t0)" if "t0" in (settings or {}) else ""))
        done = True
    finally:
        if recorder is not None:
            recorder.close(TrialSummary(t_last, "replay", {"frames": len(percepts),
                                                           "skipped": skipped})
                           if done else None)
        if fh is not None:
            fh.close()
        if done:
            os.replace(partial, out)
        else:
            partial.unlink(missing_ok=True)
    if skipped:
        log.warning("%s: %d frames outside the odometry's time span were skipped", source,
                    skipped)
    return VideoReplayResult(out, len(percepts), skipped, rate, percepts)
