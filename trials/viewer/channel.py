"""The client side of a MeshCat server's ZeroMQ REQ/REP port: :class:`ZmqChannel`.

Every request has a timeout. loomlab's own server (:mod:`trials.viewer.server`) also takes a
batch -- many commands in one request, one reply (:data:`BATCH_COMMAND`); a plain MeshCat server
gets one request per command.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from trials.viewer.commands import Command, _pack
from trials.viewer.errors import ViewerDisconnected, ViewerError

#: Timeout of one request to the MeshCat server (s); the world meshes get ``START_TIMEOUT_S``.
DEFAULT_TIMEOUT_S = 1.0
START_TIMEOUT_S = 15.0
#: The ZeroMQ request of loomlab's server that carries many MeshCat commands (one reply).
BATCH_COMMAND = b"loomlab_batch"


def _expect_ok(reply: bytes, what: str) -> None:
    """Raise :class:`ViewerDisconnected` unless the server's ``reply`` to ``what`` is ``ok``."""
    if reply != b"ok":
        raise ViewerDisconnected(f"MeshCat server refused {what}: {reply[:80]!r}")


class ZmqChannel:
    """Sends commands to a MeshCat server's ZeroMQ REQ/REP port, every request with a timeout.

    Raises :class:`ViewerDisconnected` when the server does not answer within ``timeout_s``;
    the socket is then unusable (REQ/REP lost its step) and the caller should :meth:`close`.
    """

    def __init__(self, zmq_url: str, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        import zmq

        self._zmq = zmq
        self.zmq_url = zmq_url
        self.timeout_s = timeout_s
        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.REQ)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.IMMEDIATE, 1)
        self._socket.connect(zmq_url)
        self.batches = False
        self._pending_since: float | None = None
        self.sent = 0
        self.bytes_sent = 0

    def request(self, frames: Sequence[bytes], timeout_s: float | None = None) -> bytes:
        """Send ``frames`` and return the reply (raises :class:`ViewerDisconnected`)."""
        self.wait_reply(timeout_s)  # a pending asynchronous request first
        timeout_ms = int(1000 * (self.timeout_s if timeout_s is None else timeout_s))
        zmq = self._zmq
        if not self._socket.poll(timeout_ms, zmq.POLLOUT):
            raise ViewerDisconnected(f"MeshCat server {self.zmq_url} does not accept commands "
                                     f"(no answer within {timeout_ms} ms)")
        self._socket.send_multipart(list(frames), flags=zmq.NOBLOCK)
        if not self._socket.poll(timeout_ms, zmq.POLLIN):
            raise ViewerDisconnected(f"MeshCat server {self.zmq_url} did not answer within "
                                     f"{timeout_ms} ms")
        reply = self._socket.recv(flags=zmq.NOBLOCK)
        self._count(frames)
        return reply

    def _count(self, frames: Sequence[bytes]) -> None:
        self.sent += 1
        self.bytes_sent += sum(len(f) for f in frames)

    # Asynchronous requests: the message is handed to ZeroMQ's own I/O thread (no Python
    # thread, no waiting); the reply is collected later with poll_reply / wait_reply.

    @property
    def pending(self) -> bool:
        """An asynchronous request is waiting for its reply."""
        return self._pending_since is not None

    def send_async(self, frames: Sequence[bytes]) -> None:
        """Send ``frames`` without waiting (one request at a time: :meth:`poll_reply` first)."""
        zmq = self._zmq
        if self._pending_since is not None:
            raise ViewerError("a request is still waiting for its reply")
        try:
            self._socket.send_multipart(list(frames), flags=zmq.NOBLOCK)
        except zmq.Again:
            raise ViewerDisconnected(f"MeshCat server {self.zmq_url} is not connected") from None
        self._pending_since = time.monotonic()
        self._count(frames)

    def poll_reply(self) -> bytes | None:
        """The pending request's reply if it has come (``None`` if not yet, or if nothing is
        pending); raises :class:`ViewerDisconnected` once it is ``timeout_s`` overdue."""
        if self._pending_since is None:
            return None
        zmq = self._zmq
        if self._socket.poll(0, zmq.POLLIN):
            return self._take_reply()
        waited = time.monotonic() - self._pending_since
        if waited > self.timeout_s:
            raise ViewerDisconnected(f"MeshCat server {self.zmq_url} did not answer within "
                                     f"{self.timeout_s:g} s")
        return None

    def wait_reply(self, timeout_s: float | None = None) -> bytes | None:
        """Wait (at most ``timeout_s``) for the pending request's reply; ``None`` if none."""
        if self._pending_since is None:
            return None
        timeout = self.timeout_s if timeout_s is None else timeout_s
        if not self._socket.poll(int(1000 * timeout), self._zmq.POLLIN):
            raise ViewerDisconnected(f"MeshCat server {self.zmq_url} did not answer within "
                                     f"{timeout:g} s")
        return self._take_reply()

    def _take_reply(self) -> bytes:
        self._pending_since = None
        return self._socket.recv(flags=self._zmq.NOBLOCK)

    def batch_frames(self, commands: Sequence[Command]) -> list[bytes]:
        """The request frames of a batch (loomlab's server only, see :attr:`batches`)."""
        return [BATCH_COMMAND,
                _pack([[c.kind.encode(), c.path.encode(), c.body] for c in commands])]

    def web_url(self) -> str:
        """The web URL the server reports (also a liveness check); also finds out whether the
        server takes batches (loomlab's server does, a plain MeshCat server does not)."""
        url = self.request([b"url"]).decode("utf-8")
        self.batches = self.request([BATCH_COMMAND, _pack([])]) == b"ok"
        return url

    def send_batch(self, commands: Sequence[Command], timeout_s: float | None = None) -> None:
        """Send ``commands`` in one request (one command per request to a plain server)."""
        if not self.batches:
            for command in commands:
                self.send(command, timeout_s)
            return
        _expect_ok(self.request(self.batch_frames(commands), timeout_s),
                  f"a batch of {len(commands)} commands")

    def send(self, command: Command, timeout_s: float | None = None) -> None:
        _expect_ok(self.request([command.kind.encode(), command.path.encode(), command.body],
                               timeout_s), f"{command.kind} {command.path}")

    def get_scene_html(self, timeout_s: float | None = None) -> str:
        """The server's own static HTML of its current scene."""
        return self.request([b"get_scene"], timeout_s).decode("utf-8")

    def close(self) -> None:
        self._socket.close(linger=0)
        self._context.term()
