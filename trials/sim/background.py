"""Trial sinks run beside the loop: overlay drawing and encoding off the critical path.

A :class:`BackgroundSink` forwards the trial stream to its sinks from one worker thread, in
the order the loop produced it, through a bounded queue. The heavy work of the main job's
sinks (drawing the vision overlay, H.264 and PNG encoding) is NumPy, OpenCV and the ffmpeg
process, which release the GIL, so on a machine with a second core the loop does not wait for
it. Nothing is dropped: when the queue is full the loop waits for the worker, and the waits
are counted (:attr:`BackgroundSink.waits`, :attr:`BackgroundSink.wait_s`) and logged at the
end.

The overlay of a frame is drawn in the worker when the loop hands over a frame with a deferred
overlay (:attr:`trials.sim.stream.FrameSample.draw`, bound to that frame's vision result).

Errors: a sink that raises in the worker gets nothing more, and a warning names it at once; the
other sinks go on, get every record and are closed. A frame whose deferred overlay fails to draw
is handed over without it (a warning says so, once). The first error is raised again in the
loop's thread by :meth:`BackgroundSink.close`, after every other sink is closed, so the trial
(or its guard) sees that the background sinks failed without losing what the others wrote.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from trials.sim.stream import FrameSample, TrialMeta, TrialSink, TrialSummary

log = logging.getLogger(__name__)

_STOP = object()


class BackgroundSink:
    """Run ``sinks`` in one worker thread (see the module docstring).

    Args:
        sinks: the sinks to feed, in order.
        maxsize: records the queue holds before the loop waits (>= 1).
    """

    defers_overlay = True  # the loop may hand over frames whose overlay is still to be drawn

    def __init__(self, sinks: Sequence[TrialSink], maxsize: int = 16) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize!r}")
        self.sinks = list(sinks)
        self.maxsize = maxsize
        self.waits = 0  # records for which the loop waited on a full queue
        self.wait_s = 0.0  # the loop's total time waiting (s)
        self._queue: queue.Queue[Any] = queue.Queue(maxsize)
        self._error: BaseException | None = None
        self._failed: set[int] = set()
        self._overlay_failed = False
        self._thread: threading.Thread | None = None
        self._closed = False

    # --- the loop's side -------------------------------------------------------------------

    def _put(self, method: str, record: Any) -> None:
        if self._closed:
            raise RuntimeError(f"BackgroundSink.{method} after close")
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="loomlab-sinks", daemon=True)
            self._thread.start()
        try:
            self._queue.put_nowait((method, record))
        except queue.Full:
            t0 = time.perf_counter()
            self._queue.put((method, record))
            self.waits += 1
            self.wait_s += time.perf_counter() - t0

    def start(self, meta: TrialMeta) -> None:
        self._put("start", meta)

    def vehicle(self, sample: Any) -> None:
        self._put("vehicle", sample)

    def frame(self, sample: FrameSample) -> None:
        self._put("frame", sample)

    def switch(self, event: Any) -> None:
        self._put("switch", event)

    def close(self, summary: TrialSummary | None) -> None:
        """Hand over the end, wait until the worker has fed every record, then close."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            self._queue.put(("close", summary))
            self._queue.put(_STOP)
            self._thread.join()
        else:
            self._deliver("close", summary)
        if self.waits:
            log.info("background sinks: the loop waited %d times (%.2f s in all) for a full "
                     "queue of %d; no record was dropped", self.waits, self.wait_s, self.maxsize)
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    # --- the worker ------------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            self._deliver(*item)

    def _deliver(self, method: str, record: Any) -> None:
        if method == "frame" and isinstance(record, FrameSample):
            try:
                record = record.with_overlay()
            except Exception as exc:  # noqa: BLE001 - raised in the loop's thread at close
                if not self._overlay_failed:
                    log.warning("background sinks: drawing a frame's overlay failed (%s: %s); "
                                "frames go on without the overlays that fail",
                                type(exc).__name__, exc)
                self._overlay_failed = True
                self._error = self._error or exc
                record = replace(record, draw=None)
        for i, sink in enumerate(self.sinks):
            if i in self._failed:
                continue
            try:
                getattr(sink, method)(record)
            except Exception as exc:  # noqa: BLE001 - raised in the loop's thread at close
                self._failed.add(i)
                log.warning("background sinks: %s failed in %s (%s: %s); it gets nothing more, "
                            "the other sinks go on", getattr(sink, "name", type(sink).__name__),
                            method, type(exc).__name__, exc)
                if self._error is None:
                    self._error = exc
