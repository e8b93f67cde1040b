"""The trial stream's plumbing (trials.sim.stream): dispatch routes every record type to its
sink method, and a frame's deferred overlay is drawn only when it has none."""

from __future__ import annotations

import numpy as np

from contract.percept import Percept
from trials.sim.stream import (
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSummary,
    VehicleSample,
    dispatch,
)


class _Calls:
    def __init__(self) -> None:
        self.calls: list[tuple[str, object]] = []

    def start(self, meta) -> None:
        self.calls.append(("start", meta))

    def vehicle(self, sample) -> None:
        self.calls.append(("vehicle", sample))

    def frame(self, sample) -> None:
        self.calls.append(("frame", sample))

    def switch(self, event) -> None:
        self.calls.append(("switch", event))

    def close(self, summary) -> None:
        self.calls.append(("close", summary))


def _frame(overlay=None, draw=None) -> FrameSample:
    return FrameSample(0.5, "follower", np.zeros((2, 2, 3), np.uint8),
                       Percept(t=0.5, speed=1.0), overlay, draw)


def test_dispatch_hands_each_record_to_its_own_method() -> None:
    records = [TrialMeta("w", "", 0, "truth", 240.0, 30.0, ["follower"], {}),
               VehicleSample(0.0, "follower", *([0.0] * 12), 0.0, 0.0, 0.0, False, "m"),
               _frame(),
               SwitchEvent(0.5, "follower", "a", "b", "why"),
               TrialSummary(1.0, "goal", {})]
    sink = _Calls()
    for r in records:
        dispatch(sink, r)
    assert sink.calls == list(zip(["start", "vehicle", "frame", "switch", "close"], records,
                                  strict=True))


def test_a_deferred_overlay_is_drawn_only_when_there_is_none() -> None:
    drawn: list[int] = []

    def draw() -> np.ndarray:
        drawn.append(1)
        return np.ones((2, 2, 3), np.uint8)

    out = _frame(draw=draw).with_overlay()
    assert out.draw is None and out.overlay is not None and out.overlay.sum() == 12
    given = np.full((2, 2, 3), 7, np.uint8)
    kept = _frame(overlay=given, draw=draw).with_overlay()
    assert kept.overlay is given and kept.draw is None
    assert drawn == [1]  # the given overlay was not drawn over
    plain = _frame()
    assert plain.with_overlay() is plain
