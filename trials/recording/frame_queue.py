"""Frames encoded beside the loop, written in the loop's order.

A recorder spends most of a tick encoding the camera frame (PNG or JPEG, about 2 ms of 2.6 ms
for a 320x240 PNG frame). OpenCV's encoder releases the GIL, so :class:`FrameQueue` runs it on
a worker thread of its own while the recorder goes on; everything else stays in the calling
thread: the messages are built, validated and serialized there at once (a bad message is
refused by the call that brought it), and only the writes that follow a frame still being
encoded wait in a queue, so the file holds the messages in exactly the order of the calls.

Only the encoding runs in the worker. Python work there (building and serializing messages)
would hold the GIL against the loop, and the loop would then wait for it at every switch
(:class:`trials.sim.background.BackgroundSink` has that cost for pure-Python sinks).

Bounded: with more than ``max_pending`` frames still being encoded, the caller waits for the
oldest (:attr:`FrameQueue.waits` counts it). An encoding that fails raises its
:class:`~trials.recording.messages.RecorderError` at the recorder's next call, or at
:meth:`FrameQueue.drain`.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

log = logging.getLogger(__name__)

Write = Callable[..., None]


class FrameQueue:
    """Encode frames on one worker thread and keep the writes in call order (module
    docstring).

    Args:
        max_pending: frames in encoding before the caller waits for the oldest (>= 1).
        threaded: False encodes in the calling thread at once (the reference the tests
            compare with, and a fallback where threads are unwanted).
    """

    def __init__(self, max_pending: int = 4, threaded: bool = True) -> None:
        if not (isinstance(max_pending, int) and max_pending >= 1):
            raise ValueError(f"max_pending must be an int >= 1, got {max_pending!r}")
        self.max_pending = max_pending
        self.threaded = threaded
        self.waits = 0  # calls that waited for an encoding to finish
        self._pool: ThreadPoolExecutor | None = None
        # writes in call order: (write, args, future or None); a future's result is the
        # write's first argument
        self._queue: deque[tuple[Write, tuple[Any, ...], Future[Any] | None]] = deque()
        self._encoding = 0  # futures in the queue

    def encode(self, fn: Callable[..., bytes], *args: Any) -> Future[bytes]:
        """Start ``fn(*args)`` (an encoder returning bytes) and return its future. The
        arguments must not change until it is done (the recorders pass a copy of the frame)."""
        if not self.threaded:
            done: Future[bytes] = Future()
            try:
                done.set_result(fn(*args))
            except BaseException as exc:  # noqa: BLE001 - raised again at its write
                done.set_exception(exc)
            return done
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="loomlab-encode")
        return self._pool.submit(fn, *args)

    @staticmethod
    def ready(data: bytes) -> Future[bytes]:
        """A future already holding ``data``: a frame that needs no encoding (a camera's own
        JPEG bytes), written in call order like the others."""
        done: Future[bytes] = Future()
        done.set_result(data)
        return done

    def write(self, write: Write, *args: Any, encoded: Future[bytes] | None = None) -> None:
        """Call ``write(*args)`` (``write(encoded.result(), *args)`` when ``encoded`` is
        given) once every write queued before it is done: now, when nothing waits."""
        if encoded is None and not self._queue:
            write(*args)
            return
        self._queue.append((write, args, encoded))
        if encoded is not None:
            self._encoding += 1
        self.pump()

    def pump(self) -> None:
        """Carry out the queued writes whose frames are encoded, in order; wait for the oldest
        frame while more than ``max_pending`` are still encoding."""
        while self._queue:
            encoded = self._queue[0][2]
            if encoded is not None and not encoded.done():
                if self._encoding <= self.max_pending:
                    return
                self.waits += 1
            self._write_oldest()

    def drain(self) -> None:
        """Wait for every frame and carry out every queued write."""
        while self._queue:
            self._write_oldest()

    def _write_oldest(self) -> None:
        """Carry out the oldest queued write (waiting for its frame); an encoder's error is
        raised here, with the write dropped and the rest left queued."""
        write, args, encoded = self._queue.popleft()
        if encoded is None:
            write(*args)
            return
        self._encoding -= 1
        write(encoded.result(), *args)

    def discard(self) -> None:
        """Drop the queued writes (an aborted recording) and stop the worker."""
        self._queue.clear()
        self._encoding = 0
        self.shutdown()

    def shutdown(self) -> None:
        """Stop the worker thread (after :meth:`drain` or :meth:`discard`)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self.waits:
            log.info("frame encoding: the recorder waited %d times for the encoder",
                     self.waits)
