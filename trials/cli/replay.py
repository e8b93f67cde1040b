"""``loomlab replay``: a recording, or a real rover's footage, through the vision stack.

    loomlab replay run.mcap [--set vision.tracker.detector.threshold=30] [--out new.mcap]
    loomlab replay --video run.mp4 --odometry odom.csv --camera camera.yaml --out percepts.csv
    loomlab replay --bag run.bag|RUN_DIR|run.mcap --world NAME --out percepts.csv
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from contract.checks import check_number
from trials.cli.outputs import check_not_input, check_output_file
from trials.recording.downscale import MAX_DOWNSCALE
from trials.recording.footage_replay import MAX_FPS, replay_video
from trials.recording.overrides import parse_overrides
from trials.recording.replay import replay_recording


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", nargs="?", help="an .mcap recording to replay")
    parser.add_argument("--set", dest="settings", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="change a setting: vision.* (estimator) or supervisor.*, e.g. "
                             "vision.tracker.detector.threshold=30 (repeatable)")
    parser.add_argument("--out", help="write the replay to this recording (.mcap); with "
                                      "--video or --bag (where it is required): the "
                                      "percepts, .mcap or .csv")
    parser.add_argument("--frames", choices=("png", "jpeg"), default=None,
                        help="frame encoding of --out (default: the recording's; jpeg for "
                             "--video)")
    parser.add_argument("--tolerance", type=float, default=1e-9,
                        help="absolute tolerance of 'identical' (default 1e-9)")
    parser.add_argument("--vehicle", action="append", default=None,
                        help="replay only this vehicle (repeatable)")
    parser.add_argument("--json", action="store_true", help="print the reports as JSON")
    parser.add_argument("--check", action="store_true",
                        help="exit with status 3 when the replay differs from the recording")
    foot = parser.add_argument_group("real footage")
    foot.add_argument("--video", help="a video file of the rover's camera")
    foot.add_argument("--odometry", help="odometry CSV (columns t, v, omega[, x, y, theta])")
    foot.add_argument("--camera", help="camera calibration YAML (ROS camera_info format)")
    foot.add_argument("--world", help="world file whose landmarks the rover remembers")
    foot.add_argument("--landmarks", metavar="CSV",
                      help="instead of --world: the remembered landmarks as a CSV file "
                           "(id,x,y[,radius], in the odometry's frame)")
    foot.add_argument("--fps", type=float, default=None, help="override the video's frame rate")
    foot.add_argument("--t0", type=float, default=None,
                      help="time of the first frame in the odometry's clock (default: the "
                           "first odometry time)")
    foot.add_argument("--no-frames", action="store_true",
                      help="do not store the frames in an .mcap --out")
    foot.add_argument("--downscale", type=int, default=1, metavar="N",
                      help="--video and --bag: average each N x N block of pixels into one "
                           "before the estimator, whose settings suit 320x240 (a VGA camera: "
                           "2); the camera's focal lengths and principal point follow")
    bag = parser.add_argument_group("ROS bags (trials.recording.rosbag_read)")
    bag.add_argument("--bag", help="a ROS 1 .bag, a ROS 2 bag directory, or a ROS 2 .mcap/.db3")
    bag.add_argument("--image-topic", help="the camera topic (sensor_msgs/Image or "
                                           "CompressedImage; default: the only one)")
    bag.add_argument("--odom-topic", help="the odometry topic (nav_msgs/Odometry, or /tf; "
                                          "default: the only one)")
    bag.add_argument("--camera-info-topic", help="the sensor_msgs/CameraInfo topic (default: "
                                                 "the only one, or the image topic's)")
    bag.add_argument("--start", type=float, default=0.0, metavar="S",
                     help="replay from S seconds after the first frame (default 0)")
    bag.add_argument("--duration", type=float, default=None, metavar="S",
                     help="replay S seconds of frames (default: to the end)")
    bag.add_argument("--image-latency", type=float, default=0.0, metavar="S",
                     help="the camera stamps frames S seconds after their exposure: their "
                          "time is the stamp minus S (default 0)")


#: each option the modes do not all take -> (its default, the modes that take it)
_APPLIES = {
    "tolerance": (1e-9, ("recording",)), "vehicle": (None, ("recording",)),
    "json": (False, ("recording",)), "check": (False, ("recording",)),
    "odometry": (None, ("video",)), "fps": (None, ("video",)), "t0": (None, ("video",)),
    "camera": (None, ("video", "bag")), "world": (None, ("video", "bag")),
    "landmarks": (None, ("video", "bag")), "no_frames": (False, ("video", "bag")),
    "downscale": (1, ("video", "bag")),
    "image_topic": (None, ("bag",)), "odom_topic": (None, ("bag",)),
    "camera_info_topic": (None, ("bag",)), "start": (0.0, ("bag",)),
    "duration": (None, ("bag",)), "image_latency": (0.0, ("bag",)),
}
_MODES = {"recording": "a recording PATH", "video": "--video", "bag": "--bag"}


def _check_options(args: argparse.Namespace) -> str:
    """The mode (``recording``, ``video`` or ``bag``) after refusing, in one line, the options
    given that it does not take and the inputs it is given twice; ``--out`` is checked to be
    writable and none of the inputs."""
    given = [m for m, n in (("bag", args.bag), ("video", args.video), ("recording", args.path))
             if n is not None]
    if len(given) > 1:
        raise ValueError(f"give one of {', '.join(_MODES[m] for m in given)}, not several")
    mode = given[0] if given else "recording"
    wrong: dict[tuple[str, ...], list[str]] = {}  # the modes that take them -> the options
    for name, (default, modes) in _APPLIES.items():
        if mode not in modes and getattr(args, name) != default:
            wrong.setdefault(modes, []).append(f"--{name.replace('_', '-')}")
    if wrong:  # the first group in one line
        modes, names = next(iter(wrong.items()))
        raise ValueError(f"{', '.join(names)} {'applies' if len(names) == 1 else 'apply'} to "
                         f"{' and '.join(_MODES[m] for m in modes)} only")
    if args.world is not None and args.landmarks is not None:
        raise ValueError("give either --world or --landmarks, not both")
    if args.camera is not None and args.camera_info_topic is not None:
        raise ValueError("give either --camera or --camera-info-topic, not both")
    if not 1 <= args.downscale <= MAX_DOWNSCALE:
        raise ValueError(f"--downscale must be from 1 to {MAX_DOWNSCALE}, got {args.downscale}")
    check_number("--tolerance", args.tolerance, ge=0)
    if args.fps is not None:
        check_number("--fps", args.fps, gt=0, le=MAX_FPS)
    if args.t0 is not None:
        check_number("--t0 (s)", args.t0)
    if mode == "bag" and args.out is None:
        raise ValueError("--bag needs --out PERCEPTS.csv or PERCEPTS.mcap")
    if args.out is not None:
        check_output_file(args.out, "--out",
                          (".mcap",) if mode == "recording" else (".mcap", ".csv"))
        if args.out.lower().endswith(".csv") and (args.frames is not None or args.no_frames):
            raise ValueError(f"--{'frames' if args.frames is not None else 'no-frames'} "
                             f"applies to an .mcap --out only")
        bag = None if args.bag is None else Path(args.bag)
        folder = (None if bag is None else bag if bag.is_dir()  # a ROS 2 bag's storage file
                  else bag.parent if (bag.parent / "metadata.yaml").is_file() else None)
        check_not_input(args.out, "--out", {
            "recording": args.path, "--video": args.video, "--bag": args.bag,
            "--bag's folder": folder, "--odometry": args.odometry, "--camera": args.camera,
            "--world": args.world, "--landmarks": args.landmarks},
            folder_inputs=("--bag", "--bag's folder"))
    elif args.frames is not None:
        raise ValueError("--frames applies to --out only")
    return mode


def run(args: argparse.Namespace) -> int:
    overrides = parse_overrides(args.settings)
    mode = _check_options(args)
    out = sys.stdout
    if mode == "bag":
        return _replay_bag(args, overrides, out)
    if mode == "video":
        missing = [n for n in ("odometry", "camera", "out") if getattr(args, n) is None]
        if missing:
            raise ValueError("--video needs " + ", ".join(f"--{m}" for m in missing))
        res = replay_video(args.video, args.odometry, args.camera, args.out, world=args.world,
                           landmarks=args.landmarks,
                           overrides=overrides, fps=args.fps, t0=args.t0,
                           frame_format=args.frames or "jpeg",
                           record_frames=not args.no_frames, downscale=args.downscale)
        out.write(f"replayed {res.frames} frames at {res.fps:g} fps "
                  f"({res.skipped} outside the odometry skipped) -> {res.out}\n")
        return 0
    if args.path is None:
        raise ValueError("give a recording PATH, or --video with --odometry and --camera")
    res = replay_recording(args.path, overrides=overrides, out=args.out,
                           frame_format=args.frames, tolerance=args.tolerance,
                           vehicles=args.vehicle)
    if args.json:
        out.write(json.dumps({"path": str(res.path), "identical": res.identical,
                              "truncated": res.truncated, "overrides": overrides,
                              "reports": {v: r.to_dict() for v, r in res.reports.items()}})
                  + "\n")
    else:
        for v, r in res.reports.items():
            what = ("settings unchanged" if not overrides else
                    "changed: " + ", ".join(f"{k}={val}" for k, val in overrides.items()))
            out.write(f"replay of {res.path}: {v}, {r.frames} frames, recorded perception "
                      f"{r.recorded_perception or '?'}; {what}"
                      + (" (recording truncated)" if res.truncated else "") + "\n")
            out.write(r.table() + "\n")
        if res.out is not None:
            out.write(f"wrote {res.out}\n")
    return 3 if args.check and not res.identical else 0


def _replay_bag(args: argparse.Namespace, overrides: dict, out: Any) -> int:
    from trials.recording.rosbag_replay import replay_bag

    res = replay_bag(args.bag, args.out, image_topic=args.image_topic,
                     odom_topic=args.odom_topic, camera_info_topic=args.camera_info_topic,
                     camera_yaml=args.camera, world=args.world, landmarks=args.landmarks,
                     overrides=overrides,
                     frame_format=args.frames or "jpeg", record_frames=not args.no_frames,
                     start_s=args.start, duration_s=args.duration,
                     image_latency_s=args.image_latency, downscale=args.downscale)
    out.write(f"replayed {res.frames} frames of {res.image_topic} at {res.fps:.3g} Hz with "
              f"odometry {res.odometry_topic}, camera {res.camera_source}, mount "
              f"{res.camera_mount} ({res.skipped} outside the odometry skipped) -> {res.out}\n")
    return 0
