"""A synthetic trial stream for the recording tests, and the child process of the SIGKILL test.

The stream is what a trial emits (trials/sim/stream.py): a TrialMeta with the bundled corridor's
world text, vehicle samples of a follower driving straight at 30 Hz, 320x240 frames of seeded
noise with percepts from :func:`pixel_percept` (a deterministic function of the frame and the
odometry, so a replay can be checked exactly), and a switch every 2 s.

Run as a script, it records such a stream endlessly and, after every flushed chunk, writes the
number of durable messages to stdout (one integer per line), until it is killed.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from contract.percept import Percept
from trials.sim.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSummary,
    VehicleSample,
)
from vision.geometry import truth_landmark_percept
from worlds.loader import world_path

LANDMARKS = {"pole": (6.0, 0.5), "b": (9.0, 1.6), "c": (12.0, 1.4)}
CAMERA = CameraInfo(320, 240, 160.0, 160.0, 159.5, 119.5, "forward", 30.0, (0.2, 0.0, 0.15))


def meta(seed: int = 0) -> TrialMeta:
    """Trial metadata with the bundled corridor's world file text."""
    text = world_path("bamberger-corridor").read_text()
    return TrialMeta(world_name="bamberger-corridor", world_text=text, seed=seed,
                     perception="vision", physics_hz=240.0, control_hz=30.0,
                     vehicles=["follower"], cameras={"follower": CAMERA},
                     versions={"loomlab": "test"},
                     settings={"speed": 1.0, "leader": False, "hfov_deg": 90.0,
                               "tuple": (1, 2), "path": Path("/x")})


def pixel_percept(rgb: np.ndarray, odo: object) -> Percept:
    """Percepts of LANDMARKS from the odometry pose, with the loom and support perturbed by the
    frame's pixels (so any change of a pixel changes the percept)."""
    t, v, w = float(odo.t), float(odo.v), float(odo.omega)  # type: ignore[attr-defined]
    x, y, th = float(odo.x), float(odo.y), float(odo.theta)  # type: ignore[attr-defined]
    mean = float(rgb.astype(np.float64).mean())
    lms = {}
    for lid, xy in LANDMARKS.items():
        lm = truth_landmark_percept(lid, (x, y), (math.cos(th), math.sin(th)), v, xy)
        lms[lid] = type(lm)(lm.id, lm.bearing, lm.time_to_transit, lm.loom + 1e-3 * mean,
                            lm.lateral, lm.valid, int(mean) % 50, lm.reason)
    return Percept(t=t, speed=v, yaw_rate=w, landmarks=lms)


class _Odo:
    def __init__(self, **kw: float) -> None:
        self.__dict__.update(kw)


def stream(seconds: float, seed: int = 0, rate_hz: float = 30.0, frames_every: int = 1,
           size: tuple[int, int] = (320, 240)) -> Iterator[object]:
    """Vehicle samples at ``rate_hz``, a frame every ``frames_every`` ticks, switches every 2 s
    (in trial order: switch, vehicle sample, frame)."""
    rng = np.random.default_rng(seed)
    w, h = size
    base = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
    n = int(round(seconds * rate_hz))
    mode = "u_c[pole]"
    modes = ["u_c[pole]", "u_d[b,c]", "u_d[c,d]"]
    for k in range(n):
        t = k / rate_hz
        x, y, th = 1.0 + t, 0.1 * math.sin(0.3 * t), 0.03 * math.cos(0.3 * t)
        if k and k % int(2 * rate_hz) == 0:
            new = modes[(k // int(2 * rate_hz)) % 3]
            yield SwitchEvent(t, "follower", mode, new, f"test switch at {t:.2f}")
            mode = new
        u = 0.05 * math.sin(t)
        yield VehicleSample(t, "follower", x, y, th, 1.0, u, x + 1e-3, y, th, 1.0, u, 1.0, u,
                            9.0 - u, 9.0 + u, k % 7 == 0, mode)
        if k % frames_every == 0:
            noise = rng.integers(0, 24, size=(h, w, 1), dtype=np.uint8)
            rgb = np.roll(base, k, axis=1) // 2 + noise
            odo = _Odo(t=t, v=1.0, omega=u, x=x + 1e-3, y=y, theta=th)
            yield FrameSample(t, "follower", rgb, pixel_percept(rgb, odo))


def feed(sink: object, items: Iterator[object]) -> int:
    """Send stream items to a sink; returns the number sent."""
    n = 0
    for item in items:
        if isinstance(item, VehicleSample):
            sink.vehicle(item)  # type: ignore[attr-defined]
        elif isinstance(item, FrameSample):
            sink.frame(item)  # type: ignore[attr-defined]
        elif isinstance(item, SwitchEvent):
            sink.switch(item)  # type: ignore[attr-defined]
        n += 1
    return n


def record(path: str | Path, seconds: float, **options: object) -> object:
    """Record ``seconds`` of the stream to ``path`` with a closed file; returns the recorder."""
    from trials.recording.recorder import McapRecorder

    rec = McapRecorder(path, **options)  # type: ignore[arg-type]
    rec.start(meta())
    feed(rec, stream(seconds))
    rec.close(TrialSummary(seconds, "timeout", {"time_s": seconds}))
    return rec


def _child(path: str) -> None:  # pragma: no cover - runs in the SIGKILL test's subprocess
    from trials.recording.recorder import McapRecorder

    rec = McapRecorder(path, chunk_size=64 * 1024, flush_interval_s=0.2)
    rec.start(meta())
    reported = -1
    k = 0
    while True:
        for item in stream(2.0, seed=k):
            feed(rec, iter([_shift(item, 2.0 * k)]))
            if rec.messages_flushed != reported:
                reported = rec.messages_flushed
                sys.stdout.write(f"{reported}\n")
                sys.stdout.flush()
        k += 1


def _shift(item: object, dt: float) -> object:
    from dataclasses import replace

    if isinstance(item, FrameSample):
        return replace(item, t=item.t + dt, percept=replace(item.percept, t=item.t + dt))
    return replace(item, t=item.t + dt)  # type: ignore[type-var]


if __name__ == "__main__":  # pragma: no cover
    _child(sys.argv[1])
