"""The MeshCat server: loomlab runs MeshCat's own (``meshcat.servers.zmqserver``) as a
subprocess (``python -m trials.viewer --host HOST``, see :func:`start_server`) with its web port
bound to ``HOST`` (MeshCat itself binds all interfaces), its ZeroMQ command port on 127.0.0.1,
batches of commands in one request (:data:`~trials.viewer.channel.BATCH_COMMAND`) and a
watchdog that ends it when its parent process is gone."""

from __future__ import annotations

import argparse
import logging
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trials.viewer.channel import BATCH_COMMAND, START_TIMEOUT_S
from trials.viewer.commands import _import_meshcat
from trials.viewer.errors import ViewerDisconnected, ViewerError

#: The viewer's one logger ("trials.viewer", the name its users and tests filter on).
log = logging.getLogger(__package__)

#: Interface the web server listens on unless the user names one.
DEFAULT_HOST = "127.0.0.1"


def validate_host(host: str) -> str:
    """``host`` if it is a plausible interface name or address (no scheme, port or spaces)."""
    if not isinstance(host, str) or not re.fullmatch(r"[A-Za-z0-9.\-:\[\]]{1,253}", host) \
            or host.count(":") == 1:
        raise ViewerError(f"view host must be an address or host name like 127.0.0.1, "
                          f"got {host!r}")
    return host


def validate_zmq_url(url: str) -> str:
    """``url`` if it is a MeshCat ZeroMQ URL ``tcp://HOST:PORT``."""
    m = re.fullmatch(r"tcp://([A-Za-z0-9.\-\[\]:*]+):(\d{1,5})", url or "")
    if not m or not 0 < int(m.group(2)) < 65536:
        raise ViewerError(f"view URL must be a MeshCat ZeroMQ URL like tcp://127.0.0.1:6000, "
                          f"got {url!r}")
    return url


@dataclass
class MeshcatServer:
    """A MeshCat server subprocess started by :func:`start_server`."""

    process: subprocess.Popen
    zmq_url: str
    web_url: str
    host: str

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout_s: float = 3.0) -> None:
        """Terminate the server (idempotent)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout_s)
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()


def start_server(host: str = DEFAULT_HOST, timeout_s: float = START_TIMEOUT_S) -> MeshcatServer:
    """Start a MeshCat server subprocess whose web page listens on ``host`` only.

    Ports: the first free ZeroMQ port from 6000 (always on 127.0.0.1) and web port from 7000,
    as MeshCat chooses them.

    Raises:
        ViewerError: a bad ``host``.
        ViewerDisconnected: the server did not report its URLs within ``timeout_s``.
    """
    validate_host(host)
    meshcat = _import_meshcat()

    env = dict(os.environ)
    roots = [str(Path(__file__).resolve().parents[2]),  # the repository root
             str(Path(meshcat.__file__).resolve().parent.parent)]
    env["PYTHONPATH"] = os.pathsep.join(roots + [env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    cmd = [sys.executable, "-u", "-m", "trials.viewer", "--host", host,
           "--parent-pid", str(os.getpid())]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    found: dict[str, str] = {}

    def read() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode("utf-8", "replace").strip()
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    found[key] = line.split("=", 1)[1]
            if len(found) < 2:
                continue
            log.debug("meshcat server: %s", line)

    reader = threading.Thread(target=read, name="meshcat-server-output", daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout_s
    while len(found) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    if len(found) < 2:
        code = proc.poll()
        if code is None:
            proc.kill()
            proc.wait()
        raise ViewerDisconnected(
            "the MeshCat server did not start "
            + (f"(it exited with code {code})" if code is not None else f"within {timeout_s} s"))
    return MeshcatServer(proc, found["zmq_url"], found["web_url"], host)


class _Replies:
    """Stands in for the server's REP socket while a batch runs: collects the replies."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def send(self, data: bytes, *args: Any, **kwargs: Any) -> None:
        self.sent.append(bytes(data))


def serve(host: str = DEFAULT_HOST, parent_pid: int | None = None) -> None:
    """Run a MeshCat server in this process (what :func:`start_server` runs): the web page on
    ``host``, the ZeroMQ port on 127.0.0.1; end when the process ``parent_pid`` is gone."""
    import tornado.ioloop
    import umsgpack
    from meshcat.servers import zmqserver

    class Bridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen

            def listen_on_host(port: int, **kwargs: Any) -> Any:
                return listen(port, address=host, **kwargs)

            app.listen = listen_on_host
            return app

        def setup_zmq(self, url: str) -> Any:
            return super().setup_zmq(re.sub(r"^tcp://[^:]+:", "tcp://127.0.0.1:", url))

        def handle_zmq(self, frames: list[bytes]) -> None:
            if frames[0] != BATCH_COMMAND:
                return super().handle_zmq(frames)
            # One request, many MeshCat commands, one reply: MeshCat's own handler runs each
            # command with its replies collected instead of sent.
            socket, replies = self.zmq_socket, _Replies()
            self.zmq_socket = replies
            try:
                for kind, path, body in umsgpack.unpackb(frames[1]) if len(frames) > 1 else []:
                    if kind.decode() not in zmqserver.MESHCAT_COMMANDS:
                        replies.send(b"error: batches hold scene commands only")
                        break
                    super().handle_zmq([kind, path, body])
            except Exception as exc:  # noqa: BLE001 - answer the client, keep serving
                replies.send(f"error: bad batch ({type(exc).__name__}: {exc})".encode())
            finally:
                self.zmq_socket = socket
            bad = [r for r in replies.sent if r != b"ok"]
            socket.send(bad[0] if bad else b"ok")

    bridge = Bridge(host=host)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    if parent_pid is not None:
        def watchdog() -> None:
            if os.getppid() != parent_pid:
                tornado.ioloop.IOLoop.current().stop()

        tornado.ioloop.PeriodicCallback(watchdog, 500).start()
    bridge.run()


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trials.viewer",
                                     description="MeshCat server for loomlab (see trials.viewer)")
    parser.add_argument("--host", default=DEFAULT_HOST)
    parser.add_argument("--parent-pid", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        serve(validate_host(args.host), args.parent_pid)
    except KeyboardInterrupt:
        pass
    return 0
