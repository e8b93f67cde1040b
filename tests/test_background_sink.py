"""Background sinks: order kept, nothing dropped, waits counted, errors surfaced at the close
without costing the other sinks a record, overlays drawn beside the loop; and `loomlab run`
gets the same outputs with them."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from contract.percept import Percept
from trials.sim.background import BackgroundSink
from trials.sim.stream import FrameSample, TrialSummary
from trials.sim.trial import Trial, TrialConfig


class Slow:
    """Records every call and the thread it ran on; sleeps on frames."""

    def __init__(self, delay: float = 0.0, fail_at: int | None = None) -> None:
        self.calls: list[tuple[str, object]] = []
        self.threads: set[str] = set()
        self.delay, self.fail_at = delay, fail_at

    def _note(self, name: str, rec: object) -> None:
        self.threads.add(threading.current_thread().name)
        if self.fail_at is not None and len(self.calls) == self.fail_at:
            raise RuntimeError("encoder broke")
        self.calls.append((name, rec))

    def start(self, meta):
        self._note("start", meta)

    def vehicle(self, s):
        self._note("vehicle", s)

    def frame(self, s):
        time.sleep(self.delay)
        self._note("frame", s)

    def switch(self, e):
        self._note("switch", e)

    def close(self, summary):
        self._note("close", summary)


def _frame(i: int, draw=None) -> FrameSample:
    return FrameSample(i / 30, "follower", np.full((4, 4, 3), i, np.uint8),
                       Percept(t=i / 30, speed=1.0), None, draw)


def test_order_is_kept_and_nothing_is_dropped_when_the_queue_is_full():
    slow = Slow(delay=0.005)
    bg = BackgroundSink([slow], maxsize=2)
    bg.start("meta")
    for i in range(30):
        bg.vehicle(i)
        bg.frame(_frame(i))
    bg.close(TrialSummary(1.0, "goal", {}))
    names = [n for n, _ in slow.calls]
    assert names == ["start"] + ["vehicle", "frame"] * 30 + ["close"]
    assert [s.t for n, s in slow.calls if n == "frame"] == [i / 30 for i in range(30)]
    assert bg.waits > 0 and bg.wait_s > 0  # the loop waited rather than dropping
    assert slow.threads == {"loomlab-sinks"}


def test_the_overlay_is_drawn_in_the_worker_from_the_frame_it_belongs_to():
    slow = Slow()
    bg = BackgroundSink([slow], maxsize=4)
    seen: list[str] = []

    def draw_of(i):
        def draw():
            seen.append(threading.current_thread().name)
            return np.full((4, 4, 3), 255 - i, np.uint8)
        return draw

    for i in range(5):
        bg.frame(_frame(i, draw_of(i)))
    bg.close(None)
    overlays = [s.overlay[0, 0, 0] for n, s in slow.calls if n == "frame"]
    assert overlays == [255 - i for i in range(5)]
    assert set(seen) == {"loomlab-sinks"}


def test_a_sink_error_reaches_the_loop_at_close_and_other_sinks_get_everything(caplog):
    bad, good = Slow(fail_at=3), Slow()
    bg = BackgroundSink([bad, good], maxsize=1)
    with caplog.at_level("WARNING", logger="trials.sim.background"):
        for i in range(50):
            bg.frame(_frame(i))  # never raises: the error waits for the close
        with pytest.raises(RuntimeError, match="encoder broke"):
            bg.close(TrialSummary(2.0, "goal", {}))
    assert len(bad.calls) == 3
    assert [s.t for _, s in good.calls[:-1]] == [i / 30 for i in range(50)]
    assert good.calls[-1] == ("close", TrialSummary(2.0, "goal", {}))
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == 1 and "Slow failed in frame" in warned[0]
    assert "encoder broke" in warned[0]


def test_a_failing_overlay_leaves_that_frame_bare_and_the_others_drawn(caplog):
    """The overlay of frames 2 and 3 fails to draw: those frames reach the sink without one,
    the rest with theirs; one warning, and the first error at close."""
    slow = Slow()
    bg = BackgroundSink([slow], maxsize=2)

    def draw_of(i):
        def draw():
            if i in (2, 3):
                raise ValueError(f"overlay {i} broke")
            return np.full((4, 4, 3), 100 + i, np.uint8)
        return draw

    with caplog.at_level("WARNING", logger="trials.sim.background"):
        for i in range(6):
            bg.frame(_frame(i, draw_of(i)))
        with pytest.raises(ValueError, match="overlay 2 broke"):
            bg.close(None)
    got = [(s.t, None if s.overlay is None else int(s.overlay[0, 0, 0]), s.draw)
           for n, s in slow.calls if n == "frame"]
    assert got == [(i / 30, None if i in (2, 3) else 100 + i, None) for i in range(6)]
    assert [n for n, _ in slow.calls][-1] == "close"
    assert len(caplog.records) == 1 and "overlay" in caplog.records[0].getMessage()


def test_a_record_after_close_is_refused():
    bg = BackgroundSink([Slow()])
    bg.close(None)
    with pytest.raises(RuntimeError, match="after close"):
        bg.frame(_frame(0))


def test_a_guarded_background_sink_still_closes_its_good_sinks_in_a_trial():
    """In a trial the background sink sits behind the trial's guard: a failing sink inside
    it must not cost the other its records or its close (the summary of the trial)."""
    from trials.sim.stream import GuardedSink

    bad, good = Slow(fail_at=5), Slow()
    guarded = GuardedSink(BackgroundSink([bad, good], maxsize=2))
    result = Trial(TrialConfig(seed=0, perception="truth", timeout_s=0.5),
                   sinks=[guarded]).run()
    assert len(bad.calls) == 5
    names = [n for n, _ in good.calls]
    assert names[0] == "start" and names[-1] == "close"
    assert names.count("vehicle") == len(result.logs["follower"].t)
    assert good.calls[-1][1].outcome == result.outcome
    assert isinstance(guarded.failed, RuntimeError)  # the guard saw it, at the close


def test_a_trial_gives_background_sinks_the_same_frames_and_overlays():
    """The overlay drawn later in the worker equals the one drawn in the loop at the frame's
    own tick (it is bound to that frame's vision result, not to the latest)."""
    config = TrialConfig(seed=0, perception="vision", timeout_s=0.5, render_frames=True,
                         overlay=True)
    direct, behind = Slow(), Slow(delay=0.01)
    Trial(config, sinks=[direct]).run()
    Trial(config, sinks=[BackgroundSink([behind], maxsize=3)]).run()
    f1 = [s for n, s in direct.calls if n == "frame"]
    f2 = [s for n, s in behind.calls if n == "frame"]
    assert len(f1) == len(f2) == 16
    assert [n for n, _ in direct.calls] == [n for n, _ in behind.calls]
    for a, b in zip(f1, f2, strict=True):
        assert np.array_equal(a.rgb, b.rgb)
        assert a.overlay is not None and np.array_equal(a.overlay, b.overlay)
        assert not np.array_equal(a.overlay, a.rgb)


def test_the_trial_guard_keeps_the_overlay_deferred_for_background_sinks():
    """Trials wrap every sink in a GuardedSink; a background sink behind one still gets the
    overlay to draw (the loop does not draw it)."""
    from trials.sim.stream import GuardedSink

    assert GuardedSink(BackgroundSink([Slow()])).defers_overlay is True
    assert GuardedSink(Slow()).defers_overlay is False


def test_a_live_video_encoder_keeps_to_one_thread(tmp_path):
    from trials.recording.video import Mp4Writer

    with pytest.raises(ValueError, match="threads"):
        Mp4Writer(tmp_path / "x.mp4", 30.0, threads=0)
    w = Mp4Writer(tmp_path / "y.mp4", 30.0, threads=1)
    for i in range(3):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.close()
    assert (tmp_path / "y.mp4").stat().st_size > 0


class _Log:
    """Appends ``(name, method, record)`` to a shared list; raises on the records in
    ``fail_on`` (once each)."""

    def __init__(self, name: str, log: list, fail_on: tuple = ()) -> None:
        self.name, self.log, self.fail_on = name, log, list(fail_on)

    def _note(self, method: str, rec: object) -> None:
        if rec in self.fail_on:
            self.fail_on.remove(rec)
            raise RuntimeError(f"{self.name} broke at {rec}")
        self.log.append((self.name, method, rec))

    def start(self, meta):
        self._note("start", meta)

    def vehicle(self, s):
        self._note("vehicle", s)

    def frame(self, s):
        self._note("frame", s)

    def switch(self, e):
        self._note("switch", e)

    def close(self, summary):
        self._note("close", summary)


def _drain(bg: BackgroundSink, records: list, raised_at: list | None = None
           ) -> list[BaseException]:
    """Feed ``records`` as vehicle samples and close; the errors the loop saw, in order (and
    in ``raised_at`` the record whose call raised each)."""
    errors = []
    for r in [*records, "close"]:
        try:
            bg.close(None) if r == "close" else bg.vehicle(r)
        except RuntimeError as exc:
            errors.append(exc)
            if raised_at is not None:
                raised_at.append(r)
    return errors


def test_a_failed_sink_gets_nothing_more_and_its_error_is_raised_once():
    """A sink that raised on record 2 (and would work again) is fed nothing after it; the
    loop sees its error exactly once, at the close; the other sink gets every record and the
    close."""
    log: list = []
    bg = BackgroundSink([_Log("a", log, fail_on=(2,)), _Log("b", log)], maxsize=1)
    raised_at: list = []
    errors = _drain(bg, list(range(6)), raised_at)
    assert [str(e) for e in errors] == ["a broke at 2"] and raised_at == ["close"]
    assert [r for n, _, r in log if n == "a"] == [0, 1]
    assert [r for n, _, r in log if n == "b"] == [*range(6), None]


def test_the_first_error_is_the_one_raised():
    """Both sinks break on the same record: the loop gets the first sink's error."""
    log: list = []
    bg = BackgroundSink([_Log("a", log, fail_on=(1,)), _Log("b", log, fail_on=(1,))])
    errors = _drain(bg, [0, 1, 2])
    assert [str(e) for e in errors] == ["a broke at 1"]


def test_each_record_reaches_the_sinks_in_their_order():
    log: list = []
    bg = BackgroundSink([_Log("a", log), _Log("b", log), _Log("c", log)])
    assert _drain(bg, [0, 1]) == []
    assert [(n, r) for n, _, r in log] == [(n, r) for r in (0, 1, None) for n in "abc"]


def test_a_sink_that_got_no_record_is_still_closed():
    """Closing before any record (no worker thread started) closes every sink with the
    summary."""
    log: list = []
    summary = TrialSummary(0.0, "timeout", {})
    BackgroundSink([_Log("a", log), _Log("b", log)]).close(summary)
    assert log == [("a", "close", summary), ("b", "close", summary)]
