"""``loomlab replay``: a recording, or a real rover's footage, through the vision stack.

    loomlab replay run.mcap [--set vision.tracker.detector.threshold=30] [--out new.mcap]
    loomlab replay --video run.mp4 --odometry odom.csv --camera camera.yaml --out percepts.csv
"""

from __future__ import annotations

import argparse
import json
import sys

from trials.recording.footage_replay import replay_video
from trials.recording.replay import parse_overrides, replay_recording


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
    foot.add_argument("--fps", type=float, default=None, help="override the video's frame rate")
    foot.add_argument("--t0", type=float, default=None,
                      help="time of the first frame in the odometry's clock (default: the "
                           "first odometry time)")
    foot.add_argument("--no-frames", action="store_true",
                      help="do not store the frames in an .mcap --out")


def run(args: argparse.Namespace) -> int:
    overrides = parse_overrides(args.settings)
    out = sys.stdout
    if args.video is not None:
        missing = [n for n in ("odometry", "camera", "out") if getattr(args, n) is None]
        if missing:
            raise ValueError("--video needs " + ", ".join(f"--{m}" for m in missing))
        if args.path is not None:
            raise ValueError("give either a recording PATH or --video, not both")
        res = replay_video(args.video, args.odometry, args.camera, args.out, world=args.world,
                           overrides=overrides, fps=args.fps, t0=args.t0,
                           frame_format=args.frames or "jpeg",
                           record_frames=not args.no_frames)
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
