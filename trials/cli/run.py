"""``loomlab run``: the main job, a vision-in-the-loop trial in the default corridor."""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robots.odometry import OdometryError, OdometryNoiseModel
from trials.analysis.figures import plot_pair_on_map, plot_trajectory
from trials.analysis.profile import profile_table
from trials.cli.outputs import (
    OutputError,
    atomic_path,
    atomic_write_text,
    check_bag_apart,
    check_output_bag,
    check_output_dir,
    check_output_file,
)
from trials.cli.progress import ProgressBar
from trials.cli.view import add_view_arguments, view_sinks
from trials.recording.video import VideoSink
from trials.sim.background import BackgroundSink
from trials.sim.config import INTRINSICS_ERRORS, MAX_TIMEOUT_S, MOUNT_ERRORS
from trials.sim.stream import GuardedSink, TrialSink
from trials.sim.trial import (
    FOLLOWER,
    LEADER,
    PERCEPTIONS,
    Trial,
    TrialConfig,
    TrialResult,
    trial_settings,
)

log = logging.getLogger(__name__)


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"resolution must look like 320x240, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):  # TrialConfig's range, said as typed
        raise argparse.ArgumentTypeError(
            f"resolution must be 16x16 to 4096x4096 pixels, got {text!r}")
    return w, h


def _numbers(count: int, what: str) -> Callable[[str], tuple[float, ...]]:
    """An argparse type: ``count`` finite numbers separated by commas; ``what`` says which."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{what}, got {text!r}")
        return values

    return parse


def odometry_noise_arg(text: str) -> OdometryNoiseModel:
    """``--odometry-noise``: ``default``, ``none`` or ``KEY=VALUE,...``."""
    try:
        return OdometryNoiseModel.parse(text)
    except OdometryError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_noise_arguments(parser: argparse.ArgumentParser) -> None:
    """``--odometry-noise``, the camera noise options and ``--camera-file`` (``loomlab run``
    and ``loomlab gap``)."""
    d = TrialConfig()
    m = d.odometry_noise
    parser.add_argument(
        "--odometry-noise", type=odometry_noise_arg, default=m, metavar="SPEC",
        help=f"wheel-odometry noise drawn per trial: 'default' (|heading bias| "
             f"{m.omega_bias_min:g}-{m.omega_bias_max:g} rad/s, speed scale "
             f"±{m.v_scale_max * 100:g} %%, white noise), 'none' (perfect odometry), or "
             f"KEY=VALUE,... over {', '.join(OdometryNoiseModel.__dataclass_fields__)}")
    parser.add_argument("--pixel-noise", type=float, default=d.pixel_std, metavar="STD",
                        help=f"camera pixel noise, intensity std of 255 ({d.pixel_std:g}; 0: "
                             f"noise-free images)")
    parser.add_argument("--blur-exposure", type=float, default=d.blur_exposure_s, metavar="S",
                        help="camera motion blur: exposure time in s averaged over sub-frame "
                             "renders (0: off)")
    parser.add_argument("--blur-samples", type=int, default=d.blur_samples, metavar="N",
                        help=f"sub-frame renders per blurred frame ({d.blur_samples})")
    parser.add_argument("--brightness-jitter", type=float, default=d.brightness_jitter,
                        metavar="STD", help="std of a per-frame brightness gain around 1 (0: off)")
    parser.add_argument("--latency-frames", type=int, default=d.latency_frames, metavar="N",
                        help="camera latency: each frame is the one captured N frames ago (0)")
    parser.add_argument("--camera-jpeg", type=int, default=d.jpeg_quality, metavar="Q",
                        help="the camera streams JPEG at quality Q (1-100), as a USB camera "
                             "streaming MJPEG does: perception sees the decoded frames, and "
                             "JPEG recordings keep the camera's bytes (0: raw pixels)")
    parser.add_argument("--camera-file", type=Path, default=None, metavar="CAMERA.yaml",
                        help="the simulated camera from a ROS camera_info YAML (size, focal "
                             "lengths, principal point, forward mount with its pitch, yaw "
                             "offset and roll); replaces --resolution")
    parser.add_argument("--mount-error", default=(0.0, 0.0, 0.0),
                        type=_numbers(3, "mount error must be three finite numbers "
                                         "YAW,PITCH,ROLL in degrees"),
                        metavar="YAW,PITCH,ROLL",
                        help="camera calibration error, degrees: the camera as mounted is "
                             "turned left, pitched down and rolled (left side up) by this much "
                             "from the mount perception is told (0,0,0)")
    parser.add_argument("--focal-error", type=float, default=0.0, metavar="FRAC",
                        help="camera calibration error: the focal lengths are 1 + FRAC times "
                             "those perception is told (0)")
    parser.add_argument("--principal-error", default=(0.0, 0.0),
                        type=_numbers(2, "principal point error must be two numbers DX,DY in "
                                         "px"),
                        metavar="DX,DY",
                        help="camera calibration error: the principal point is DX px right "
                             "and DY px down of the one perception is told (0,0)")


def noise_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`TrialConfig` fields of the noise and camera options (``add_noise_arguments``)."""
    out: dict[str, Any] = {
        "odometry_noise": args.odometry_noise, "pixel_std": args.pixel_noise,
        "blur_exposure_s": args.blur_exposure, "blur_samples": args.blur_samples,
        "brightness_jitter": args.brightness_jitter, "latency_frames": args.latency_frames,
        "jpeg_quality": args.camera_jpeg,
        **dict(zip(MOUNT_ERRORS, args.mount_error, strict=True)),
        **dict(zip(INTRINSICS_ERRORS, (args.focal_error, *args.principal_error), strict=True))}
    if getattr(args, "camera_file", None) is not None:
        from trials.sim.camera_file import camera_file_settings

        out.update(camera_file_settings(args.camera_file))
    return out


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab run``."""
    d = TrialConfig()
    parser.add_argument("--world", default=d.world, help=f"world name or file ({d.world})")
    parser.add_argument("--seed", type=int, default=d.seed,
                        help=f"seed of everything random ({d.seed})")
    parser.add_argument("--perception", choices=PERCEPTIONS, default=d.perception,
                        help="percepts from camera frames (vision), from geometry (truth), or "
                             "from memory and odometry alone (blind, the ablation)")
    parser.add_argument("--perceiver", default=None, metavar="MODULE:FACTORY",
                        help="the follower's own perceiver: FACTORY(ctx) in MODULE (or FILE.py) "
                             "returns an object with perceive(observation) -> Percept; "
                             "replaces --perception (docs/trials.md, 'Vehicles')")
    parser.add_argument("--controller", default=None, metavar="NAME|MODULE:FACTORY",
                        help="the follower's controller: supervisor (the switching supervisor "
                             "with the world's plans), tau-balancing (the region "
                             "time-to-transit law), or your own: FACTORY(ctx) in MODULE (or "
                             "FILE.py) returns a callable percept -> curvature (1/m); default: "
                             "what the world's plan names (the supervisor unless it says "
                             "controller = \"tau-balancing\")")
    parser.add_argument("--leader", action=argparse.BooleanOptionalAction, default=False,
                        help="add a marked leader rover ahead of the follower")
    parser.add_argument("--duration", type=float, default=d.timeout_s,
                        help=f"timeout in simulated seconds ({d.timeout_s:g})")
    parser.add_argument("--resolution", type=_resolution, default=(d.width, d.height),
                        help="camera resolution WxH (320x240)")
    parser.add_argument("--speed", type=float, default=d.speed,
                        help="rover speed at scale 1, m/s (1); a trial drives at speed x scale, "
                        "at most the rovers' top speed, 1.5 m/s (wheel radius 0.05 m x wheel "
                        "speed limit 30 rad/s): a faster one is refused")
    parser.add_argument("--scale", type=float, default=d.scale, help="world scale (1)")
    parser.add_argument("--no-entry-noise", action="store_true",
                        help="start at the mean entry pose instead of a random one")
    add_noise_arguments(parser)
    parser.add_argument("--no-video", action="store_true", help="do not write camera.mp4")
    parser.add_argument("--out", type=Path, default=Path("out/run"),
                        help="output folder (out/run)")
    add_view_arguments(parser)
    parser.add_argument("--record", type=Path, default=None, metavar="PATH.mcap",
                        help="record the trial to MCAP (see loomlab info/replay/export)")
    parser.add_argument("--record-frames", choices=("png", "jpeg"), default=None,
                        help="frame encoding of --record: png (lossless, exact replay; the "
                             "default) or jpeg")
    parser.add_argument("--profile", action="store_true",
                        help="print the time per stage (render, vision, control, physics, "
                             "sinks) per control tick, median and p95")
    parser.add_argument("--record-format", choices=("mcap", "ros2"), default="mcap",
                        help="--record as loomlab MCAP (default) or as a ROS 2 bag directory "
                             "(MCAP storage, standard messages, for ros2 bag play)")
    add_set_argument(parser)


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (``loomlab run`` and ``loomlab gap``; :func:`with_sets`)."""
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="change a setting of the vision estimator (vision.GROUP.FIELD, "
                             "e.g. vision.loom.fit_window_s=0.6, the keys of loomlab replay "
                             "--set) or of the strategy (supervisor.FIELD, e.g. "
                             "supervisor.safety_radius=0.4); repeatable (docs/trials.md)")


def with_sets(config: TrialConfig, items: list[str], command: str = "loomlab run"
              ) -> TrialConfig:
    """``config`` with the ``--set`` items applied (:func:`parse_run_sets`)."""
    sets = parse_run_sets(items, command)
    if not sets:
        return config
    from trials.batch.keys import apply

    return apply(config, sets)


def parse_run_sets(items: list[str], command: str = "loomlab run") -> dict[str, Any]:
    """``--set KEY=VALUE`` items -> ``{key: value}``, each value checked against its setting
    (:mod:`trials.batch.keys`); raises ``SweepKeyError`` naming a malformed item."""
    from trials.batch.keys import SweepKeyError, parse_value
    from trials.recording.overrides import SETTING_ROOTS  # those of loomlab replay --set

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SweepKeyError(f"--set {item!r}: expected KEY=VALUE, e.g. "
                                f"vision.loom.fit_window_s=0.6")
        if key.partition(".")[0] not in SETTING_ROOTS or "." not in key:
            raise SweepKeyError(f"--set {key}: {command} sets vision.* and supervisor.* "
                                f"settings (the others have options of their own)")
        if key in out:
            raise SweepKeyError(f"--set {key}: given twice")
        out[key] = parse_value(key, text)
    return out


def config_from_args(args: argparse.Namespace) -> TrialConfig:
    """The :class:`TrialConfig` the arguments describe."""
    from contract.checks import check_number

    check_number("--duration (s)", args.duration, gt=0,  # named as typed, not as timeout_s
                 le=MAX_TIMEOUT_S)
    w, h = args.resolution
    settings = {"width": w, "height": h, **noise_settings(args)}
    config = TrialConfig(world=args.world, seed=args.seed,
                         perception=getattr(args, "perceiver", None) or args.perception,
                         controller=getattr(args, "controller", None) or "plan",
                         leader=args.leader, timeout_s=args.duration, speed=args.speed,
                         scale=args.scale, entry_noise=not args.no_entry_noise,
                         render_frames=not args.no_video, overlay=not args.no_video,
                         **settings)
    config = with_sets(config, getattr(args, "sets", []))
    if config.vision is not None and config.perception != "vision":
        from trials.batch.keys import SweepKeyError

        raise SweepKeyError(f"--set vision.*: the settings of the vision estimator, and "
                            f"perception {config.perception!r} runs none (give --perception "
                            f"vision)")
    return config


def summary_table(result: TrialResult) -> str:
    """A short, aligned table of the trial's metrics."""
    m = result.metrics
    rows: list[tuple[str, Any]] = [
        ("world", result.world.name),
        ("perception", result.config.subject_perception),
        ("seed", result.config.seed),
        ("outcome", result.outcome + (f" ({result.collided_with})" if result.collided_with
                                      else "")),
        ("time", f"{m['time_s']:.2f} s"),
        ("path length", f"{m['path_length_m']:.2f} m"),
        ("min clearance", f"{m['min_clearance_m']:.2f} m"),
        ("real-time factor", f"{m['rtf']:.2f}"),
    ]
    n = m.get("odometry_noise") or {}
    if any(n.values()):
        rows.append(("odometry noise", f"heading bias {n['omega_bias']:+.3f} rad/s, speed scale "
                                       f"{n['v_scale']:+.1%}"))
    if m.get("vision_share") is not None:
        rows.append(("vision share", f"{m['vision_share']:.2f} of {m['ticks_in_view']} ticks "
                                     f"with the active landmarks in view"))
    if m.get("tau_measurements"):
        rows.append(("tau median rel. error",
                     f"{m['tau_median_rel_err']:.3f} ({m['tau_measurements']} measurements)"))
    rows.append(("switches", ""))
    for s in result.switches:
        rows.append((f"  t={s.t:6.2f} s {s.vehicle}", f"{s.from_primitive} -> {s.to_primitive}"
                     f"  ({s.reason})"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run(args: argparse.Namespace, extra_sinks: list[TrialSink] | None = None) -> int:
    """Run the trial, write its outputs into ``args.out`` and print the summary."""
    config = config_from_args(args)
    record, record_format = getattr(args, "record", None), getattr(args, "record_format", "mcap")
    if record is None:
        given = [o for o, v in (("--record-frames", getattr(args, "record_frames", None)),
                                ("--record-format", None if record_format == "mcap"
                                 else record_format)) if v is not None]
        if given:
            raise ValueError(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} "
                             "to --record only")
    elif record_format == "ros2":
        check_bag_apart(record, "--record", {"--out": args.out})
    out = check_output_dir(args.out, "--out")  # every output is checked before the trial
    if record is not None:
        if getattr(args, "record_format", "mcap") == "ros2":
            check_output_bag(args.record, "--record")
        else:
            check_output_file(args.record, "--record", (".mcap",))
    sinks: list[TrialSink] = list(extra_sinks or [])
    sinks += view_sinks(args)
    recorder = None
    video = out / "camera.mp4"
    heavy: list[TrialSink] = []  # encoders: run beside the loop (trials.sim.background)
    video_sink = VideoSink(video, FOLLOWER) if config.render_frames else None
    if video_sink is not None:
        heavy.append(video_sink)
    if getattr(args, "record", None) is not None:  # the MCAP recorder (trials.recording.recorder)
        from dataclasses import replace

        from trials.recording.recorder import McapRecorder

        config = replace(config, render_frames=True)  # a recording needs the camera frames
        frames = args.record_frames or "png"
        if getattr(args, "record_format", "mcap") == "ros2":
            from trials.recording.ros2_writer import Ros2BagRecorder

            recorder = _Watched(Ros2BagRecorder(args.record, frame_format=frames))
            name = "Ros2BagRecorder"
        else:
            recorder = _Watched(McapRecorder(args.record, frame_format=frames))
            name = "McapRecorder"
        heavy.append(GuardedSink(recorder, name))  # type: ignore[arg-type]
    background = GuardedSink(BackgroundSink(heavy), "BackgroundSink") if heavy else None
    if background is not None:
        sinks.append(background)
    bar = ProgressBar("loomlab run")
    result = Trial(config, sinks=sinks, progress=bar).run()
    bar.close()
    # a sink the trial dropped was never closed: its video is discarded, not left half-written
    video_ok = video_sink is None or video_sink.written
    if video_sink is not None and not video_ok:
        video_sink.abort()
    files = write_outputs(result, out, video if video_sink is not None and video_ok else None)
    stale = [p.name for p in (out / name for name in RUN_FILES) if p.exists() and p not in files]
    if stale:  # kept as they were (never deleted), but they are not this run's
        log.warning("%s in %s: from an earlier run, not written by this one", ", ".join(stale),
                    out)
    record_ok = recorder is None or (recorder.failed is None and Path(args.record).exists())
    if recorder is not None and record_ok:
        files.append(Path(args.record))
    print(summary_table(result))  # noqa: T201 - command output
    if getattr(args, "profile", False):
        print("\n" + profile_table(result))  # noqa: T201
    print("\noutputs:\n" + "\n".join(f"  {p}" for p in files))  # noqa: T201
    problems = []
    failed = background.failed if background is not None else None
    why = "" if failed is None else f" ({type(failed).__name__}: {failed})"
    if not video_ok:
        problems.append(f"{video}: not written, the camera sinks failed{why}")
    elif failed is not None and video_sink is not None:  # the video's own errors: not video_ok
        problems.append(f"{video}: written, but some frames lack the vision overlay, which "
                        f"failed to draw{why}")
    if not record_ok:
        why = "" if recorder.failed is None else (
            f": the recorder failed ({type(recorder.failed).__name__}: {recorder.failed})")
        problems.append(f"--record {args.record}: not written completely{why}")
    if problems:
        raise OutputError("; ".join(problems))
    return 0


class _Watched:
    """A sink that remembers the first error of the sink it forwards to (and re-raises it,
    so the trial's guard logs it and drops the sink as usual)."""

    def __init__(self, sink: Any) -> None:
        self.sink = sink
        self.failed: BaseException | None = None

    def __getattr__(self, name: str) -> Any:
        target = getattr(self.sink, name)
        if not callable(target):
            return target

        def call(*args: Any, **kwargs: Any) -> Any:
            try:
                return target(*args, **kwargs)
            except Exception as exc:
                if self.failed is None:
                    self.failed = exc
                raise

        return call


#: the files ``loomlab run`` may write into ``--out``
RUN_FILES = ("results.json", "trajectory.png", "follower.png", "camera.mp4")


def write_outputs(result: TrialResult, out: Path, video: Path | None) -> list[Path]:
    """results.json, trajectory.png and (with a leader) follower.png; returns every file."""
    files = []
    results = {
        "config": trial_settings(result.config, result.supervisor),
        "metrics": result.metrics,
        "vehicles": {name: {k: v for k, v in m.items() if k != "switches"}
                     for name, m in result.vehicle_metrics.items()},
        "trajectory": {name: {"t": log.t, "pose": log.pose, "mode": log.mode}
                       for name, log in result.logs.items()},
    }
    files.append(atomic_write_text(out / "results.json",
                                   json.dumps(results, indent=1, default=str)))
    with atomic_path(out / "trajectory.png") as tmp:
        plot_trajectory(result, tmp)
    files.append(out / "trajectory.png")
    if LEADER in result.logs:
        with atomic_path(out / "follower.png") as tmp:
            plot_pair_on_map(result, tmp)
        files.append(out / "follower.png")
    if video is not None and video.exists():
        files.append(video)
    return files
