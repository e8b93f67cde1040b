"""``loomlab info PATH``: channels, message counts, duration and trial metadata of a recording.

Reads truncated recordings (a killed recorder) up to their last complete chunk and says so;
a damaged or non-MCAP file gives a one-line error (exit status 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from trials.recording.reader import Recording, open_recording, rate_text
from trials.recording.rosbag_info import META_FIELDS


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="an .mcap recording, or a ROS bag (.bag, ROS 2 directory)")
    parser.add_argument("--json", action="store_true", help="print the facts as one JSON object")
    parser.add_argument("--world", action="store_true",
                        help="also print the world file's text (a loomlab recording, or a "
                             "ROS 2 bag loomlab wrote)")


def info_dict(rec: Recording) -> dict[str, Any]:
    """The facts ``loomlab info`` prints, as JSON-ready data."""
    meta = rec.meta or {}
    return {
        "path": str(rec.path),
        "status": "complete" if rec.complete else ("truncated" if rec.truncated else "damaged"),
        "problem": rec.problem,
        "library": rec.library,
        "chunks": rec.chunks,
        "compression": sorted(rec.compression),
        "messages": rec.message_count,
        "duration_s": rec.duration_s,
        "channels": [{"topic": c.topic, "schema": c.schema, "encoding": c.message_encoding,
                      "messages": c.count, "rate_hz": round(c.rate_hz, 3),
                      "first_s": None if c.first_ns is None else c.first_ns / 1e9,
                      "last_s": None if c.last_ns is None else c.last_ns / 1e9}
                     for c in rec.channels.values()],
        "meta": {k: v for k, v in meta.items() if k not in ("world_text", "timestamp")},
        "world_text_chars": len(meta.get("world_text", "")),
        "summary": None if rec.summary is None else {
            "t": rec.summary.get("t"), "outcome": rec.summary.get("outcome"),
            "metrics": {k: v for k, v in rec.summary.get("metrics", {}).items()
                        if isinstance(v, int | float | str | bool)}},
    }


def run(args: argparse.Namespace) -> int:
    from trials.recording.rosbag_info import describe_bag, describe_text
    from trials.recording.rosbag_read import is_ros_bag

    if is_ros_bag(args.path):  # a ROS 1 or ROS 2 bag: topics, types, counts, rates
        bag = describe_bag(args.path, world_text=args.world)
        if args.world and bag["trial"] is None:
            raise ValueError(f"{args.path}: --world: this bag holds no loomlab trial metadata "
                           "(/trial/meta), so no world file")
        sys.stdout.write((json.dumps(bag) if args.json else describe_text(bag)) + "\n")
        return 0
    rec = open_recording(args.path)
    d = info_dict(rec)
    world = (rec.meta or {}).get("world_text")
    if args.world and not (isinstance(world, str) and world):
        raise ValueError(f"{args.path}: --world: this recording holds no trial metadata "
                         "(/trial/meta) with a world file")
    out = sys.stdout
    if args.json:
        if args.world:
            d["world_text"] = world
        out.write(json.dumps(d) + "\n")
        return 0
    status = d["status"] + (f" ({d['problem']})" if d["problem"] else "")
    lines = [f"file:        {d['path']}", f"status:      {status}",
             f"duration:    {d['duration_s']:.3f} s", f"messages:    {d['messages']}",
             f"chunks:      {d['chunks']} ({', '.join(d['compression'])})",
             f"written by:  {d['library']}", "", f"{'topic':32s} {'schema':28s} "
             f"{'messages':>8s} {'rate Hz':>8s} {'from s':>8s} {'to s':>8s}"]
    for c in d["channels"]:
        span = ("" if c["first_s"] is None
                else f" {c['first_s']:8.3f} {c['last_s']:8.3f}")
        lines.append(f"{c['topic']:32s} {c['schema']:28s} {c['messages']:8d} "
                     f"{rate_text(c['messages'], c['rate_hz'])}{span}")
    meta = rec.meta
    if meta:
        lines += ["", "trial:"]
        for key in META_FIELDS:
            lines.append(f"  {key + ':':12s} {meta.get(key)}")
        lines.append(f"  {'world file:':12s} {d['world_text_chars']} characters recorded")
        cams = meta.get("cameras", {})
        for name, c in cams.items():
            lines.append(f"  camera {name}: {c['width']}x{c['height']} fx={c['fx']:.1f} "
                         f"{c['mount']} {c['rate_hz']:g} Hz")
        rec_opts = meta.get("recording", {})
        if rec_opts:
            lines.append("  recording:  " + ", ".join(f"{k}={v}" for k, v in rec_opts.items()))
        versions = meta.get("versions", {})
        if versions:
            lines.append("  versions:   " + ", ".join(f"{k} {v}" for k, v in versions.items()))
        settings = meta.get("settings", {})
        if settings:
            lines.append("  settings:   " + json.dumps(settings, sort_keys=True)[:400])
    else:
        lines += ["", "trial:       no /trial/meta message"]
    if d["summary"]:
        s = d["summary"]
        lines += ["", f"summary:     {s['outcome']} at t={s['t']:.3f} s"]
        for k, v in s["metrics"].items():
            lines.append(f"  {k}: {v}")
    elif meta:
        lines += ["", "summary:     none (the trial did not end normally)"]
    if args.world:
        lines += ["", "world file:", world]
    out.write("\n".join(lines) + "\n")
    return 0
