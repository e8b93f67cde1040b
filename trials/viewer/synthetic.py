"""Trial streams without a simulator, for tests, benchmarks and trying the viewer:
:func:`synthetic_stream` makes one, :func:`replay` feeds one (or any list of stream records)
into a sink."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from contract.percept import Percept
from trials.sim.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSink,
    TrialSummary,
    VehicleSample,
    dispatch,
)


def replay(records: Iterable[Any], sink: TrialSink) -> TrialSink:
    """Feed stream ``records`` (TrialMeta, VehicleSample, FrameSample, SwitchEvent,
    TrialSummary, in order) into ``sink``; close it at the end (with the summary, if any)."""
    closed = False
    for r in records:
        if not isinstance(r, (TrialMeta, VehicleSample, FrameSample, SwitchEvent, TrialSummary)):
            raise ValueError(f"not a trial stream record: {type(r).__name__}")
        dispatch(sink, r)
        closed = closed or isinstance(r, TrialSummary)
    if not closed:
        sink.close(None)
    return sink


def synthetic_stream(world_name: str = "bamberger-corridor", *, duration_s: float = 10.0,
                     rate_hz: float = 30.0, speed: float = 1.0, leader: bool = True,
                     world_text: str | None = None) -> list[Any]:
    """A trial stream without a simulator, for tests, benchmarks and trying the viewer.

    The follower drives from the world's mean start along ``+x`` at ``speed`` on a gentle sine
    (0.3 m, 8 s period); a leader (if ``leader``) drives the same path 2.5 m ahead. The default
    plan's primitives take equal shares of ``duration_s``, with a :class:`SwitchEvent` at each
    change; each control tick gives a :class:`VehicleSample` per vehicle and a
    :class:`FrameSample` (a 2x2 black image) whose percept holds the exact (truth) percepts of
    every remembered landmark. ``world_text`` replaces the bundled file's text.

    Returns the records in stream order: TrialMeta, ..., TrialSummary.
    """
    from vision.geometry import truth_landmark_percept
    from worlds.loader import world_path
    from worlds.schema import parse_world

    if not (duration_s > 0 and rate_hz > 0 and speed > 0):
        raise ValueError("duration_s, rate_hz and speed must be > 0")
    text = world_text if world_text is not None else world_path(world_name).read_text("utf-8")
    world = parse_world(text, f"<{world_name}>")
    names = ["follower"] + (["leader"] if leader else [])
    cam = CameraInfo(320, 240, 160.0, 160.0, 160.0, 120.0, "forward", rate_hz,
                     (0.20, 0.0, 0.15), 0.0, 0.0)
    meta = TrialMeta(world.name, text, 0, "truth", 240.0, rate_hz, names, {"follower": cam},
                     settings={"scale": world.scale, "synthetic": True})
    plan = [str(p) for p in world.plan] or [""]
    x0, y0 = world.start.mean
    out: list[Any] = [meta]
    n = int(round(duration_s * rate_hz))
    mode = plan[0]
    amp, period = 0.3 * world.scale, 8.0

    def pose(t: float, ahead: float) -> tuple[float, float, float]:
        x = x0 + ahead + speed * t
        w = 2 * math.pi / period
        y = y0 + amp * math.sin(w * (x - x0) / speed)
        return x, y, math.atan2(amp * w / speed * math.cos(w * (x - x0) / speed), 1.0)

    for i in range(n + 1):
        t = i / rate_hz
        new_mode = plan[min(int(t / duration_s * len(plan)), len(plan) - 1)]
        if new_mode != mode:
            out.append(SwitchEvent(t, "follower", mode, new_mode, "synthetic schedule"))
            mode = new_mode
        for name in names:
            x, y, th = pose(t, 2.5 * world.scale if name == "leader" else 0.0)
            m = mode if name == "follower" else plan[0]
            out.append(VehicleSample(t, name, x, y, th, speed, 0.0, x, y, th, speed, 0.0,
                                     speed, 0.0, 0.0, 0.0, False, m))
            if name == "follower":
                h = (math.cos(th), math.sin(th))
                lms = {lm.id: truth_landmark_percept(lm.id, (x, y), h, speed, lm.position)
                       for lm in world.landmarks}
                out.append(FrameSample(t, name, np.zeros((2, 2, 3), np.uint8),
                                       Percept(t=t, speed=speed, landmarks=lms)))
    out.append(TrialSummary(n / rate_hz, "timeout", {"synthetic": True}))
    return out
