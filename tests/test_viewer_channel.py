"""The viewer's ZeroMQ channel (trials.viewer.channel) against a bare REP socket standing in for
a server: a refused command raises, an asynchronous request is not overdue before its timeout
and is after it, and a reply that comes is collected. No MeshCat server, no browser."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
import zmq

from trials.viewer import ViewerDisconnected
from trials.viewer.channel import ZmqChannel
from trials.viewer.commands import set_property


class _Server:
    """A REP socket on a free localhost port that answers the first ``answers`` requests (all
    by default) with ``reply`` and the rest not at all."""

    def __init__(self, reply: bytes, answers: int | None = None) -> None:
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.REP)
        self.socket.setsockopt(zmq.LINGER, 0)
        port = self.socket.bind_to_random_port("tcp://127.0.0.1")
        self.url = f"tcp://127.0.0.1:{port}"
        self.reply = reply
        self.answers = answers
        self.requests: list[list[bytes]] = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            if self.socket.poll(20, zmq.POLLIN):
                self.requests.append(self.socket.recv_multipart())
                if self.answers is None or len(self.requests) <= self.answers:
                    self.socket.send(self.reply)

    def close(self) -> None:
        self._stop.set()
        self.thread.join()
        self.socket.close(linger=0)
        self.context.term()


@contextmanager
def _connected(reply: bytes, *, answers: int | None = None, timeout_s: float = 2.0
               ) -> Iterator[tuple[_Server, ZmqChannel]]:
    """A stand-in server and a channel to it, both closed afterwards."""
    server = _Server(reply, answers)
    channel = ZmqChannel(server.url, timeout_s=timeout_s)
    try:
        yield server, channel
    finally:
        channel.close()
        server.close()


def test_a_command_the_server_refuses_raises() -> None:
    with _connected(b"error: no such path") as (server, channel):
        with pytest.raises(ViewerDisconnected, match="refused"):
            channel.send(set_property("/meshcat/x", "visible", False))
        assert len(server.requests) == 1


def test_an_accepted_command_returns_and_is_counted() -> None:
    with _connected(b"ok") as (server, channel):
        channel.send(set_property("/meshcat/x", "visible", False))
        assert channel.sent == 1 and channel.bytes_sent == sum(map(len, server.requests[0]))


def test_an_unanswered_request_is_overdue_only_after_its_timeout() -> None:
    """Within the timeout poll_reply says "not yet" (None); past it, it raises."""
    with _connected(b"ok", answers=1, timeout_s=0.3) as (server, channel):
        assert channel.request([b"url"]) == b"ok"  # connected
        channel.send_async([b"url"])
        assert channel.pending
        assert channel.poll_reply() is None
        time.sleep(0.4)
        with pytest.raises(ViewerDisconnected, match="did not answer"):
            channel.poll_reply()


def test_a_reply_that_comes_is_collected() -> None:
    with _connected(b"ok") as (server, channel):
        assert channel.request([b"url"]) == b"ok"  # connected
        channel.send_async([b"url"])
        deadline = time.monotonic() + 2.0
        reply = None
        while reply is None and time.monotonic() < deadline:
            reply = channel.poll_reply()
            time.sleep(0.01)
        assert reply == b"ok" and not channel.pending
