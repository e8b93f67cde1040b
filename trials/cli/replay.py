"""``loomlab replay``: a recording, or a real rover's footage, through the vision stack.

    loomlab replay run.mcap [--set vision.tracker.detector.threshold=30] [--out new.mcap]
    loomlab replay --video run.mp4 --odometry odom.csv --camera camera.yaml --out percepts.csv
    loomlab replay --bag run.bag|RUN_DIR|run.mcap --world NAME --out percepts.csv
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from trials.cli.outputs import check_output_file
from trials.recording.downscale import MAX_DOWNSCALE
from trials.recording.footage_replay import replay_video
from trials.recording.overrides import parse_overrides
from trials.recording.replay import replay_recording


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", nargs="?", help="an .mcap recording to replay")
    parser.add_argument("--set", dest="settings", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="change a setting: vision.* (estimator) or supervisor.*, e.g. "
                             "vision.tracker.detector.threshold=30 (repeatable)")
    parser.add_argument("--out", help="write the replay to this recording (.mcap); with "
                                      "--video: .mcap or .csv")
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


def run(args: argparse.Namespace) -> int:
    overrides = parse_overrides(args.settings)
    if args.out is not None:
        footage = args.video is not None or args.bag is not None
        check_output_file(args.out, "--out", (".mcap", ".csv") if footage else (".mcap",))
    out = sys.stdout
    if args.world is not None and args.landmarks is not None:
        raise ValueError("give either --world or --landmarks, not both")
    if args.landmarks is not None and args.bag is None and args.video is None:
        raise ValueError("--landmarks applies to --video and --bag only")
    if not 1 <= args.downscale <= MAX_DOWNSCALE:
        raise ValueError(f"--downscale must be from 1 to {MAX_DOWNSCALE}, got {args.downscale}")
    if args.bag is not None:
        return _replay_bag(args, overrides, out)
    given = [f"--{n.replace('_', '-')}" for n, default in
             (("start", 0.0), ("duration", None), ("image_latency", 0.0))
             if getattr(args, n) != default]
    if given:
        raise ValueError(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} to "
                         "--bag only")
    if args.downscale != 1 and args.video is None:
        raise ValueError("--downscale applies to --video and --bag only")
    if args.video is not None:
        missing = [n for n in ("odometry", "camera", "out") if getattr(args, n) is None]
        if missing:
            raise ValueError("--video needs " + ", ".join(f"--{m}" for m in missing))
        if args.path is not None:
            raise ValueError("give either a recording PATH or --video, not both")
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

    if args.out is None:
        raise ValueError("--bag needs --out PERCEPTS.csv or PERCEPTS.mcap")
    for other, what in (("path", "a recording PATH"), ("video", "--video"),
                        ("odometry", "--odometry")):
        if getattr(args, other) is not None:
            raise ValueError(f"give either --bag or {what}, not both")
    if args.camera is not None and args.camera_info_topic is not None:
        raise ValueError("give either --camera or --camera-info-topic, not both")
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
