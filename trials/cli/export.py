"""``loomlab export PATH --video out.mp4 --csv DIR``: camera stream with overlay, CSV tables."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trials.cli.outputs import (
    check_bag_apart,
    check_not_input,
    check_output_bag,
    check_output_dir,
    check_output_file,
)
from trials.recording.export import MAX_VIDEO_FPS, MIN_VIDEO_FPS, export_csv, export_video
from trials.recording.reader import open_recording


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an .mcap recording")
    parser.add_argument("--video", metavar="OUT.mp4",
                        help="write the camera stream with the percept overlay (H.264 mp4)")
    parser.add_argument("--csv", metavar="DIR",
                        help="write trajectory.csv, percepts.csv and switches.csv into DIR")
    parser.add_argument("--vehicle", default=None, help="whose camera (default: the first)")
    parser.add_argument("--no-overlay", action="store_true", help="the raw frames only")
    parser.add_argument("--ros2", metavar="OUT_DIR",
                        help="write the recording as a ROS 2 bag (MCAP storage, CDR messages)")
    parser.add_argument("--fps", type=float, default=None,
                        help="video frame rate (default: the camera's rate)")


def run(args: argparse.Namespace) -> int:
    from contract.checks import check_number

    if args.video is None and args.csv is None and args.ros2 is None:
        raise ValueError("nothing to do: give --video OUT.mp4, --csv DIR and/or --ros2 DIR")
    if args.video is None:
        given = [o for o, v in (("--vehicle", args.vehicle), ("--fps", args.fps),
                                ("--no-overlay", args.no_overlay or None)) if v is not None]
        if given:
            raise ValueError(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} "
                             "to --video only" + (" (--csv and --ros2 write every vehicle)"
                                                  if "--vehicle" in given else ""))
    if args.fps is not None:
        check_number("--fps", args.fps, ge=MIN_VIDEO_FPS, le=MAX_VIDEO_FPS)
    inputs = {"recording": args.path}
    if args.ros2 is not None:
        check_bag_apart(args.ros2, "--ros2", {"--csv": args.csv, "--video": args.video})
    if args.video is not None:
        check_output_file(args.video, "--video", (".mp4",))
        check_not_input(args.video, "--video", inputs)
    if args.csv is not None:
        check_output_dir(args.csv, "--csv")
        for table in ("trajectory", "percepts", "switches"):  # the files it writes
            check_not_input(Path(args.csv) / f"{table}.csv", "--csv", inputs)
    if args.ros2 is not None:
        check_output_bag(args.ros2, "--ros2")
        check_not_input(args.ros2, "--ros2", inputs, replaces_folder=True)
    rec = open_recording(args.path)
    out = sys.stdout
    if args.video is not None:
        v = export_video(rec, args.video, vehicle=args.vehicle, overlay=not args.no_overlay,
                         fps=args.fps)
        out.write(f"wrote {v.path}: {v.frames} frames of {v.vehicle} at {v.fps:g} fps\n")
    if args.csv is not None:
        c = export_csv(rec, args.csv)
        out.write(f"wrote {c.trajectory} ({c.rows['trajectory']} rows), {c.percepts} "
                  f"({c.rows['percepts']} rows), {c.switches} ({c.rows['switches']} rows)\n")
    if args.ros2 is not None:
        from trials.recording.ros2_export import export_ros2

        out.write(f"wrote the ROS 2 bag {export_ros2(rec, args.ros2)}\n")
    return 0
