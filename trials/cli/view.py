"""``loomlab view PATH.mcap``: a recorded trial as a MeshCat animation in the browser.

Without ``--html`` it starts a MeshCat server (on 127.0.0.1 unless ``--host`` is given), loads
the animation, prints the URL and serves until Ctrl-C. With ``--html out.html`` it writes one
self-contained HTML file instead (MeshCat's JavaScript and the whole scene inlined: it opens
offline, by double-click or ``file://``), and exits.

The viewer's "Open Controls" panel has the animation controls under "Animations / default":
``play``, ``pause``, ``reset``, the ``time`` slider and ``timeScale`` (playback speed).

The recording is read with :mod:`trials.recording.reader` (truncated files up to their last complete
chunk); only the pose, mode, percept and metadata channels are decoded, not the images.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from contract.percept import percept_from_dict
from trials.sim.stream import TrialMeta, TrialSummary, VehicleSample
from trials.viewer import (
    DEFAULT_HOST,
    AnimationBuilder,
    ViewOptions,
    ZmqChannel,
    start_server,
    validate_host,
)

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab view``."""
    parser.add_argument("path", type=Path, help="a recording (.mcap) of `loomlab run --record`")
    parser.add_argument("--html", type=Path, default=None, metavar="OUT.html",
                        help="write a self-contained HTML file (opens offline) and exit")
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help="interface the viewer listens on (127.0.0.1; 0.0.0.0 = every one)")
    parser.add_argument("--paused", action="store_true",
                        help="start at the first frame instead of playing")


def load_recording(path: str | os.PathLike, builder: AnimationBuilder | None = None
                   ) -> AnimationBuilder:
    """An :class:`AnimationBuilder` holding a recording's poses, modes and percepts.

    Raises:
        FileNotFoundError: no such file.
        ValueError (``trials.recording.reader.RecordingError``): not a loomlab recording,
            damaged, without vehicle poses, or without a world to draw.
    """
    from trials.recording.reader import open_recording
    from trials.recording.ticks import meta_from_dict

    path = Path(path)
    rec = open_recording(path)  # names a missing file, a folder or a ROS bag as such
    meta = meta_from_dict(rec.require_meta())
    if not meta.world_text and not meta.world_name:
        from trials.recording.reader import RecordingError

        raise RecordingError(f"{path}: the recording names no world to draw (a replay of real "
                             "footage made without --world, e.g. with --landmarks); replay it "
                             "with --world FILE to view it, or export it (export --csv, "
                             "--video, --ros2)")
    b = builder or AnimationBuilder()
    b.start(meta)
    n = 0
    for record in _records(rec, meta):
        if isinstance(record, VehicleSample):
            b.vehicle(record)
            n += 1
        else:
            b.add_percept(*record)
    if n == 0:
        raise ValueError(f"{path}: the recording holds no vehicle odometry, nothing to show")
    s = rec.summary
    b.close(None if not isinstance(s, dict) else
            TrialSummary(float(s.get("t", 0.0)), str(s.get("outcome", "")),
                         dict(s.get("metrics") or {})))
    if rec.truncated:
        log.warning("%s is truncated (%s); showing it up to its last complete chunk", path,
                    rec.problem)
    return b


def _records(rec: Any, meta: TrialMeta) -> Iterator[Any]:
    """Vehicle samples (from ``/V/odometry``, with the mode of ``/V/mode``) and
    ``(vehicle, Percept)`` pairs (from ``/V/percept``), in file order."""
    topics = [f"/{v}/{k}" for v in meta.vehicles for k in ("odometry", "mode", "percept")]
    modes: dict[str, str] = {}
    pending: dict[str, VehicleSample] = {}  # a tick's sample waits for its mode message
    for msg in rec.messages(topics):
        vehicle, kind = msg.topic.strip("/").split("/", 1)
        d = msg.data if isinstance(msg.data, dict) else {}
        if kind == "mode":
            modes[vehicle] = str(d.get("mode", ""))
            if vehicle in pending and abs(pending[vehicle].t - msg.t) < 1e-9:
                pending[vehicle] = replace(pending[vehicle], mode=modes[vehicle])
            continue
        if vehicle in pending and abs(pending[vehicle].t - msg.t) > 1e-9:
            yield pending.pop(vehicle)
        if kind == "odometry":
            if vehicle in pending:
                yield pending.pop(vehicle)
            pose = d.get("truth") or d.get("odometry")
            odo = d.get("odometry") or pose
            if not isinstance(pose, dict):
                continue
            try:
                pending[vehicle] = VehicleSample(
                    msg.t, vehicle, float(pose["x"]), float(pose["y"]), float(pose["theta"]),
                    float(pose.get("v", 0.0)), float(pose.get("omega", 0.0)),
                    float(odo["x"]), float(odo["y"]), float(odo["theta"]),
                    float(odo.get("v", 0.0)), float(odo.get("omega", 0.0)),
                    0.0, 0.0, 0.0, 0.0, False, modes.get(vehicle, ""))
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"{rec.path}: bad odometry message on {msg.topic} at "
                                 f"t={msg.t:.3f} s ({exc})") from None
        elif kind == "percept" and isinstance(d.get("percept"), dict):
            yield (vehicle, percept_from_dict(d["percept"]))
    yield from pending.values()


def run(args: argparse.Namespace) -> int:
    """Write the HTML file, or serve the animation until Ctrl-C."""
    validate_host(args.host)
    if args.html is not None:
        from trials.cli.outputs import check_output_file

        check_output_file(args.html, "--html", (".html", ".htm"))
    builder = load_recording(args.path, AnimationBuilder(ViewOptions()))
    play = not args.paused
    if args.html is not None:
        from trials.cli.outputs import atomic_write_text

        out = atomic_write_text(args.html, builder.static_html(play=play))
        sys.stdout.write(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, opens offline)\n")
        return 0
    server = start_server(args.host)
    channel = ZmqChannel(server.zmq_url)
    try:
        builder.send_to(channel, play=play)
        sys.stdout.write(f"MeshCat viewer: {server.web_url}  (Ctrl-C to stop)\n")
        sys.stdout.flush()
        while server.alive():
            time.sleep(0.5)
        log.warning("the MeshCat server ended")
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        channel.close()
        server.stop()


# -- the live viewer's options of `loomlab run` ----------------------------------------------


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """``--view``, ``--view-url`` and ``--view-host`` (for ``loomlab run``)."""
    g = parser.add_argument_group("live MeshCat viewer")
    g.add_argument("--view", action="store_true",
                   help="start a MeshCat server and stream the trial to it (prints the URL)")
    g.add_argument("--view-url", default=None, metavar="tcp://HOST:PORT",
                   help="stream to a running MeshCat server's ZeroMQ URL instead")
    g.add_argument("--view-host", default=None, metavar="HOST",
                   help="interface the started viewer listens on (127.0.0.1; 0.0.0.0 = every "
                        "one); implies --view")


def view_sinks(args: argparse.Namespace) -> list[Any]:
    """The live viewer sink the arguments ask for (``[]`` without ``--view``)."""
    from trials.viewer import MeshcatViewer, validate_zmq_url

    url = getattr(args, "view_url", None)
    host = getattr(args, "view_host", None)
    if not (getattr(args, "view", False) or url or host):
        return []
    if url:
        validate_zmq_url(url)

    def announce(web_url: str) -> None:
        sys.stdout.write(f"MeshCat viewer: {web_url}\n")
        sys.stdout.flush()

    return [MeshcatViewer(url, host=validate_host(host or DEFAULT_HOST), on_url=announce)]
