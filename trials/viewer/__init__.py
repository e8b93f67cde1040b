"""MeshCat viewing of trials: live in a browser while a trial runs, or as an animation.

Live: :class:`MeshcatViewer` is a :class:`~trials.stream.TrialSink`. At ``start`` it starts a
MeshCat server (or connects to one given by ``zmq_url``) and draws the world, the rovers with
their camera frustums and labels; during the trial it streams the rover poses, their trails,
the rays to the landmarks in use (coloured by loom) and the active primitive, at most
``rate_hz`` times per wall-clock second (default 30), so viewing costs the trial a bounded share
of its time whatever its speed.

Playback: :class:`AnimationBuilder` is a sink that keeps the stream and turns it into a MeshCat
animation (time slider, play / pause / reset in the viewer's "Animations" panel); its
:meth:`~AnimationBuilder.static_html` is one self-contained HTML file (the MeshCat JavaScript
bundle and every scene command inlined; no network access needed to open it).

What is drawn (paths under ``/meshcat``):

- ``world/ground``, ``world/landmarks/<id>/{solid,foliage}``, ``world/scenery/...``: the same
  procedural meshes as the PyBullet scene (:func:`worlds.scene.landmark_meshes`), in flat
  colours: the landmark's ``visual.colour`` (or the default colour of its texture kind);
- ``rovers/<name>``: chassis and wheels from :class:`robots.urdf.RoverSpec` (a leader -- a
  vehicle whose name starts with ``"leader"`` -- in the leader's orange with its marker panel,
  others in the follower's slate blue), the camera frustum of each camera of the vehicle
  (``TrialMeta.cameras[name]``, drawn ``frustum_m`` deep) and a label with the active primitive;
- ``trails/<name>``: the path driven so far (a light tint of the rover's colour);
- ``rays/<name>``: a ray from the camera position to each landmark of the active primitive
  (``u_d[b,c]`` -> ``b`` and ``c``; ``u_f[leader]`` -> the leader rover), coloured by its loom
  (:func:`loom_colour`): the perceived loom of the latest frame's percept, else the loom of the
  ground truth computed from the pose.

Safety: the MeshCat server listens on 127.0.0.1 unless a host is given; its ZeroMQ command port
always listens on 127.0.0.1. Every request to the server has a timeout; a viewer that cannot
start, whose server dies or that fails in any other way logs ONE warning and switches itself off
-- the trial goes on (the same contract as :class:`~trials.stream.GuardedSink`).

The server is MeshCat's own (``meshcat.servers.zmqserver``) started as a subprocess
(``python -m trials.viewer --host HOST``) with its web port bound to ``HOST`` (MeshCat itself
binds all interfaces) and a watchdog that ends it when its parent process is gone.
"""

from __future__ import annotations

import argparse
import base64
import logging
import math
import os
import re
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.percept import Percept
from trials.stream import (
    CameraInfo,
    FrameSample,
    SwitchEvent,
    TrialMeta,
    TrialSink,
    TrialSummary,
    VehicleSample,
)

log = logging.getLogger(__name__)

#: Interface the web server listens on unless the user names one.
DEFAULT_HOST = "127.0.0.1"
#: Default (and largest allowed) live update rate, updates per wall-clock second.
DEFAULT_RATE_HZ = 30.0
MAX_RATE_HZ = 60.0
#: Timeout of one request to the MeshCat server (s); the world meshes get ``START_TIMEOUT_S``.
DEFAULT_TIMEOUT_S = 1.0
START_TIMEOUT_S = 15.0
#: Frames per second of a playback animation.
ANIMATION_FPS = 30
#: Loom (1/s) at which the ray colour saturates.
LOOM_COLOUR_MAX = 2.0

#: The ZeroMQ request of loomlab's server that carries many MeshCat commands (one reply).
BATCH_COMMAND = b"loomlab_batch"

_ROOT = "/meshcat"
_ANIMATION_NODE = "/loomlab_animation"  # stored last in the server's tree (see _send_animation)
_TRAIL_CHUNK = 256  # points per live trail object (only the newest chunk is re-sent)
#: Wall time (s) between live trail updates (the rover itself moves at ``rate_hz``).
TRAIL_PERIOD_S = 0.2
#: Trial time (s) covered by one piece of an animated trail.
TRAIL_PIECE_S = 0.5


class ViewerError(ValueError):
    """A bad viewer setting (host, URL, rate, ...); the message names it and the reason."""


class ViewerDisconnected(RuntimeError):
    """The MeshCat server did not answer in time (stopped, killed or unreachable)."""


# ---------------------------------------------------------------------------------------------
# Colours


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _tint(rgb: Sequence[float], amount: float = 0.5) -> tuple[float, float, float]:
    """``rgb`` blended toward white by ``amount``."""
    return tuple(float(c) + amount * (1.0 - float(c)) for c in rgb[:3])  # type: ignore[return-value]


_LOOM_NEG = np.array([0.10, 0.55, 1.00])  # receding (lambda < 0): blue
_LOOM_ZERO = np.array([0.85, 0.85, 0.85])  # abeam or far: light grey
_LOOM_POS = np.array([0.95, 0.10, 0.60])  # approaching (lambda > 0): magenta
INVALID_RAY_RGB = (0.30, 0.30, 0.30)


def loom_colour(loom: float, valid: bool = True) -> tuple[float, float, float]:
    """Colour of a ray with loom ``loom`` (1/s): grey at 0, magenta for approach (``λ > 0``),
    blue for recession (``λ < 0``), saturated at ``|λ| = LOOM_COLOUR_MAX``; dark grey when the
    percept is invalid or not finite."""
    if not valid or not math.isfinite(loom):
        return INVALID_RAY_RGB
    s = min(abs(loom) / LOOM_COLOUR_MAX, 1.0)
    end = _LOOM_POS if loom > 0 else _LOOM_NEG
    c = (1.0 - s) * _LOOM_ZERO + s * end
    return (float(c[0]), float(c[1]), float(c[2]))


# ---------------------------------------------------------------------------------------------
# MeshCat scene elements (built on meshcat.geometry; each knows how to lower itself)


def _import_meshcat() -> Any:
    """``import meshcat`` without its pyzmq deprecation warning (it imports its server)."""
    module = sys.modules.get("meshcat")
    if module is not None:
        return module
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat.*")
        warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop is deprecated.*")
        import meshcat
    return meshcat


def _geometry_module() -> Any:
    _import_meshcat()
    import meshcat.geometry as g

    return g


def _buffer_mesh(vertices: np.ndarray, normals: np.ndarray | None, faces: np.ndarray) -> Any:
    """A MeshCat BufferGeometry with positions, optional normals and triangle indices."""
    g = _geometry_module()

    class _BufferMesh(g.Geometry):
        def lower(self, object_data: dict) -> dict:
            attrs = {"position": g.pack_numpy_array(np.asarray(vertices, np.float32).T)}
            if normals is not None:
                attrs["normal"] = g.pack_numpy_array(np.asarray(normals, np.float32).T)
            return {"uuid": self.uuid, "type": "BufferGeometry",
                    "data": {"attributes": attrs,
                             "index": g.pack_numpy_array(np.asarray(faces, np.uint32).T)}}

    return _BufferMesh()


def _solid(vertices: np.ndarray, normals: np.ndarray | None, faces: np.ndarray,
           rgb: Sequence[float]) -> Any:
    g = _geometry_module()
    material = g.MeshLambertMaterial(color=_rgb_int(rgb))
    return g.Mesh(_buffer_mesh(vertices, normals, faces), material)


def _lines(points: np.ndarray, colours: np.ndarray | Sequence[float], *, segments: bool) -> Any:
    """A line strip (``segments=False``) or pairs of points (``True``); one colour or one per
    point."""
    g = _geometry_module()
    pts = np.asarray(points, np.float32).reshape(-1, 3)
    col = np.asarray(colours, np.float32)
    if col.ndim == 1:
        col = np.broadcast_to(col[:3], pts.shape)
    geom = g.PointsGeometry(pts.T.copy(), np.ascontiguousarray(col.T, np.float32))
    mat = g.LineBasicMaterial(vertexColors=True)
    return (g.LineSegments if segments else g.Line)(geom, mat)


def _text_sprite(text: str, *, size_m: float) -> Any:
    """A text label that always faces the viewer (a three.js Sprite with MeshCat's ``_text``
    canvas texture, 256x256 px, the text centred), ``size_m`` wide."""
    g = _geometry_module()
    texture = g.GenericTexture({"type": "_text", "text": text, "font_size": 44,
                                "font_face": "sans-serif"})
    material = g.GenericMaterial(map=texture, transparent=True, depthTest=False)
    material._type = "SpriteMaterial"

    class _Sprite(g.Object):
        _type = "Sprite"

        def lower(self) -> dict:
            data = {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [],
                    "materials": [], "textures": [], "images": [],
                    "object": {"uuid": self.uuid, "type": "Sprite",
                               "material": self.material.uuid, "renderOrder": 10,
                               "matrix": [size_m, 0, 0, 0, 0, size_m, 0, 0, 0, 0, 1, 0,
                                          0, 0, 0, 1]}}
            self.material.lower_in_object(data)
            return data

    return _Sprite(g.Box([0, 0, 0]), material)


def _unit_ray() -> Any:
    """A white segment from the origin to (1, 0, 0) (coloured by its material's colour)."""
    return _lines(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), (1.0, 1.0, 1.0), segments=True)


def _ray_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The transform that lays :func:`_unit_ray` from ``a`` to ``b`` (at ``a``'s height)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    m = _translation(float(a[0]), float(a[1]), float(a[2]), math.atan2(d[1], d[0]))
    m[:3, 0] *= max(math.hypot(d[0], d[1]), 1e-6)
    return m


def _translation(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], float)


# ---------------------------------------------------------------------------------------------
# Commands and the channels that carry them


@dataclass(frozen=True)
class Command:
    """One MeshCat command: the ZeroMQ frames ``(type, path, msgpack body)``."""

    kind: str
    path: str
    body: bytes


def _pack(lowered: dict) -> bytes:
    import umsgpack

    return umsgpack.packb(lowered)


def set_object(path: str, obj: Any) -> Command:
    """``set_object`` of a meshcat Object (or camera) at ``path``."""
    _import_meshcat()
    from meshcat.commands import SetObject
    from meshcat.path import Path as McPath

    return Command("set_object", path, _pack(SetObject(obj, path=McPath(_split(path))).lower()))


def set_transform(path: str, matrix: np.ndarray) -> Command:
    """``set_transform`` (a 4x4 homogeneous matrix) at ``path``."""
    body = {"type": "set_transform", "path": path,
            "matrix": [float(v) for v in np.asarray(matrix, float).T.flatten()]}
    return Command("set_transform", path, _pack(body))


def set_property(path: str, key: str, value: Any) -> Command:
    """``set_property`` ``key = value`` at ``path`` (e.g. ``visible``, ``position``)."""
    body = {"type": "set_property", "path": path, "property": key, "value": value}
    return Command("set_property", path, _pack(body))


def _split(path: str) -> tuple[str, ...]:
    return tuple(p for p in path.split("/") if p)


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
        self.sent += 1
        self.bytes_sent += sum(len(f) for f in frames)
        return reply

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
        self.sent += 1
        self.bytes_sent += sum(len(f) for f in frames)

    def poll_reply(self) -> bytes | None:
        """The pending request's reply if it has come (``None`` if not yet, or if nothing is
        pending); raises :class:`ViewerDisconnected` once it is ``timeout_s`` overdue."""
        if self._pending_since is None:
            return None
        zmq = self._zmq
        if self._socket.poll(0, zmq.POLLIN):
            self._pending_since = None
            return self._socket.recv(flags=zmq.NOBLOCK)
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
        reply = self.request(self.batch_frames(commands), timeout_s)
        if reply != b"ok":
            raise ViewerDisconnected(f"MeshCat server refused a batch of {len(commands)} "
                                     f"commands: {reply[:80]!r}")

    def send(self, command: Command, timeout_s: float | None = None) -> None:
        reply = self.request([command.kind.encode(), command.path.encode(), command.body],
                             timeout_s)
        if reply != b"ok":
            raise ViewerDisconnected(f"MeshCat server refused {command.kind} {command.path}: "
                                     f"{reply[:80]!r}")

    def get_scene_html(self, timeout_s: float | None = None) -> str:
        """The server's own static HTML of its current scene."""
        return self.request([b"get_scene"], timeout_s).decode("utf-8")

    def close(self) -> None:
        self._socket.close(linger=0)
        self._context.term()


class SceneRecorder:
    """Collects commands in a scene tree with the MeshCat server's semantics (a ``set_object``
    replaces the object and clears its properties; a ``delete`` removes the subtree) and writes
    the scene as one self-contained HTML file (:meth:`static_html`)."""

    def __init__(self) -> None:
        _import_meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.animation: bytes | None = None
        self.sent = 0

    def send(self, command: Command, timeout_s: float | None = None) -> None:
        _import_meshcat()
        from meshcat.servers.tree import SceneTree, find_node

        self.sent += 1
        path = list(_split(command.path))
        if command.kind == "set_animation":
            self.animation = command.body
            return
        node = find_node(self.tree, path)
        if command.kind == "set_object":
            node.object, node.properties = command.body, []
        elif command.kind == "set_transform":
            node.transform = command.body
        elif command.kind == "set_property":
            node.properties.append(command.body)
        elif command.kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"unknown MeshCat command {command.kind!r}")

    def send_batch(self, commands: Sequence[Command], timeout_s: float | None = None) -> None:
        for command in commands:
            self.send(command, timeout_s)

    def bodies(self) -> list[bytes]:
        """Every command body in replay order: per node object, properties, transform; the
        animation last (it binds to objects that must exist)."""
        _import_meshcat()
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def static_html(self, title: str = "loomlab") -> str:
        """One HTML file holding MeshCat's JavaScript bundle and every command (base64), which
        opens offline: it loads nothing from the network."""
        return static_html(self.bodies(), title=title)

    def close(self) -> None:
        pass


def _viewer_js() -> str:
    """MeshCat's JavaScript bundle (the file its server serves, ``viewer/dist/main.min.js``)."""
    meshcat = _import_meshcat()

    return Path(meshcat.__file__).with_name("viewer").joinpath("dist", "main.min.js").read_text(
        encoding="utf-8")


def static_html(bodies: Iterable[bytes], title: str = "loomlab") -> str:
    """A self-contained HTML page that replays MeshCat command ``bodies`` (msgpack) in order.

    The MeshCat bundle is inlined and the commands are decoded synchronously from base64, so the
    page needs no server and no network.
    """
    commands = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in bodies)
    safe_title = re.sub(r"[<>&\"]", "", title)
    js = _viewer_js().replace("</script", "<\\/script")
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{safe_title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var loomlabCommands = [
{commands}
];
for (var i = 0; i < loomlabCommands.length; i++) {{
  var s = atob(loomlabCommands[i]);
  var bytes = new Uint8Array(s.length);
  for (var j = 0; j < s.length; j++) bytes[j] = s.charCodeAt(j);
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


# ---------------------------------------------------------------------------------------------
# The MeshCat server subprocess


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
    roots = [str(Path(__file__).resolve().parents[2]),  # the repository (trials/viewer/..)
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


# ---------------------------------------------------------------------------------------------
# What the scene shows


def _world_from_meta(meta: TrialMeta) -> Any:
    """The :class:`worlds.schema.World` of a trial, at the trial's scale."""
    from worlds.loader import load_world
    from worlds.schema import parse_world

    scale = meta.settings.get("scale") if isinstance(meta.settings, Mapping) else None
    scale = float(scale) if isinstance(scale, int | float) and scale > 0 else None
    if meta.world_text:
        return parse_world(meta.world_text, f"<world {meta.world_name} of the trial>", scale)
    return load_world(meta.world_name, scale=scale)


def _mesh_colour(colour: Sequence[float] | None, texture: str) -> tuple[float, float, float]:
    from worlds.textures import DEFAULT_COLOURS

    return tuple(colour) if colour is not None else DEFAULT_COLOURS[texture]  # type: ignore


def world_commands(world: Any) -> list[Command]:
    """The ground, landmarks and scenery of ``world`` as MeshCat objects: the PyBullet scene's
    procedural meshes (:func:`worlds.scene.landmark_meshes`) in flat colours."""
    from worlds import meshes
    from worlds.scene import landmark_meshes

    cmds: list[Command] = []
    b, s = world.bounds, world.scale
    margin = 30.0 * s  # as worlds.scene's ground
    xr, yr = (b.x_min - margin, b.x_max + margin), (b.y_min - margin, b.y_max + margin)
    ground = meshes.ground_grid(xr, yr, cell_m=max(xr[1] - xr[0], yr[1] - yr[0]), tile_m=1.0)
    g_rgb = _mesh_colour(world.ground.colour, world.ground.texture)
    cmds.append(set_object(f"{_ROOT}/world/ground",
                           _solid(ground.vertices, ground.normals, ground.faces, g_rgb)))
    for lm in world.landmarks:
        solid, foliage = landmark_meshes(lm)
        base = f"{_ROOT}/world/landmarks/{lm.id}"
        rgb = _mesh_colour(lm.visual.colour, lm.visual.texture)
        cmds.append(set_object(f"{base}/solid", _solid(solid.vertices, solid.normals,
                                                       solid.faces, rgb)))
        if foliage is not None:
            f_rgb = _mesh_colour(lm.visual.foliage_colour, "foliage")
            cmds.append(set_object(f"{base}/foliage", _solid(foliage.vertices, foliage.normals,
                                                             foliage.faces, f_rgb)))
        cmds.append(set_transform(base, _translation(lm.position[0], lm.position[1])))
    # Scenery: merged per part and colour (fewer, larger objects).
    groups: dict[tuple[str, tuple[float, ...]], list[Any]] = {}
    for lm in world.scenery:
        solid, foliage = landmark_meshes(lm)
        off = (lm.position[0], lm.position[1], 0.0)
        rgb = _mesh_colour(lm.visual.colour, lm.visual.texture)
        groups.setdefault(("solid", rgb), []).append(solid.transformed(off))
        if foliage is not None:
            f_rgb = _mesh_colour(lm.visual.foliage_colour, "foliage")
            groups.setdefault(("foliage", f_rgb), []).append(foliage.transformed(off))
    for k, ((part, rgb), parts) in enumerate(sorted(groups.items())):
        m = meshes.merge(parts)
        cmds.append(set_object(f"{_ROOT}/world/scenery/{part}{k}",
                               _solid(m.vertices, m.normals, m.faces, rgb)))
    return cmds


def is_leader(name: str) -> bool:
    """Whether the vehicle ``name`` is drawn as the leader (its name starts with "leader")."""
    return name.lower().startswith("leader")


def rover_commands(name: str) -> list[Command]:
    """The rover body of vehicle ``name`` (chassis, wheels, the leader's marker panel) in its
    body frame, from :class:`robots.urdf.RoverSpec`."""
    from robots.urdf import WHEEL_RGBA, RoverSpec

    g = _geometry_module()
    spec = RoverSpec.leader() if is_leader(name) else RoverSpec()
    base = f"{_ROOT}/rovers/{name}"
    length, width, height = spec.chassis_size
    chassis = g.Mesh(g.Box([length, width, height]),
                     g.MeshLambertMaterial(color=_rgb_int(spec.chassis_rgba)))
    cmds = [set_object(f"{base}/body/chassis", chassis),
            set_transform(f"{base}/body/chassis",
                          _translation(spec.chassis_offset_x, 0.0, spec.chassis_z))]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        wheel = g.Mesh(g.Cylinder(spec.wheel_width, spec.wheel_radius),  # three.js: axis y
                       g.MeshLambertMaterial(color=_rgb_int(WHEEL_RGBA)))
        cmds += [set_object(f"{base}/body/{side}_wheel", wheel),
                 set_transform(f"{base}/body/{side}_wheel",
                               _translation(0.0, sign * spec.track_width / 2, spec.wheel_radius))]
    if spec.marker_panel:
        mx, my, mz = spec.marker_size
        top = spec.chassis_clearance + height
        x = spec.chassis_offset_x - 0.5 * length + 0.5 * mx + 0.01
        panel = g.Mesh(g.Box([mx, my, mz]), g.MeshLambertMaterial(color=_rgb_int(spec.marker_rgba)))
        cmds += [set_object(f"{base}/body/marker", panel),
                 set_transform(f"{base}/body/marker", _translation(x, 0.0, top + 0.5 * mz))]
    return cmds


def rover_rgb(name: str) -> tuple[float, float, float]:
    """The chassis colour of vehicle ``name``."""
    from robots.urdf import FOLLOWER_RGBA, LEADER_RGBA

    rgba = LEADER_RGBA if is_leader(name) else FOLLOWER_RGBA
    return (rgba[0], rgba[1], rgba[2])


FRUSTUM_RGB = (0.95, 0.80, 0.10)


def camera_rotation(info: CameraInfo) -> np.ndarray:
    """Body-from-camera rotation (columns: the OpenCV camera axes X right, Y down, Z optical in
    the body frame) for ``info``'s yaw and pitch (``pitch_deg > 0`` looks down), as
    :attr:`robots.camera.CameraMount.rotation`."""
    psi, phi = math.radians(info.yaw_deg), math.radians(info.pitch_deg)
    z_c = np.array([math.cos(phi) * math.cos(psi), math.cos(phi) * math.sin(psi), -math.sin(phi)])
    x_c = np.array([math.sin(psi), -math.cos(psi), 0.0])
    return np.column_stack((x_c, np.cross(z_c, x_c), z_c))


def frustum_points(info: CameraInfo, depth_m: float) -> np.ndarray:
    """The camera frustum as 16 segment end points (8 segments: apex to the 4 image corners at
    ``depth_m`` along the optical axis, and the far rectangle), in the body frame."""
    corners_px = [(0.0, 0.0), (info.width, 0.0), (info.width, info.height), (0.0, info.height)]
    rot = camera_rotation(info)
    apex = np.asarray(info.offset_m, float)
    far = [apex + depth_m * rot @ np.array([(u - info.cx) / info.fx, (v - info.cy) / info.fy, 1.0])
           for u, v in corners_px]
    pts = []
    for i in range(4):
        pts += [apex, far[i], far[i], far[(i + 1) % 4]]
    return np.array(pts)


def cameras_of(meta: TrialMeta, vehicle: str) -> list[CameraInfo]:
    """The cameras of ``vehicle`` in ``meta.cameras``: keys equal to the vehicle name or
    starting with ``"<name>/"``; with a single vehicle every camera is its own."""
    out = []
    for key, info in meta.cameras.items():
        if key == vehicle or key.startswith(vehicle + "/") or len(meta.vehicles) == 1:
            out.append(info)
    return out


_PRIMITIVE_RE = re.compile(r"^\s*u_[a-z]+\s*\[([^\]]*)\]")


def targets_of(mode: str) -> tuple[str, ...]:
    """The features a primitive label uses: ``"u_d[b,c]"`` -> ``("b", "c")``; ``()`` when the
    label is not ``LAW[id, ...]``."""
    m = _PRIMITIVE_RE.match(mode or "")
    if not m:
        return ()
    return tuple(a.strip() for a in m.group(1).split(",") if a.strip())


@dataclass
class _VehicleState:
    """What the viewer knows of one vehicle."""

    name: str
    camera_z: float
    sample: VehicleSample | None = None
    percept: Percept | None = None
    mode: str = ""
    trail: list[tuple[float, float]] = field(default_factory=list)


def ray_segments(world: Any, states: Mapping[str, _VehicleState], name: str,
                 percept_max_age_s: float = 1.0) -> list[tuple[str, np.ndarray, np.ndarray,
                                                              tuple[float, float, float]]]:
    """Rays of vehicle ``name``: ``(target id, start xyz, end xyz, rgb)`` per feature of its
    active primitive that the world (a landmark) or the trial (``leader``) knows."""
    from vision.geometry import truth_landmark_percept, truth_leader_percept

    st = states[name]
    smp = st.sample
    if smp is None:
        return []
    heading = (math.cos(smp.theta), math.sin(smp.theta))
    z = st.camera_z
    percept = st.percept
    if percept is not None and abs(percept.t - smp.t) > percept_max_age_s:
        percept = None
    landmarks = {lm.id: lm for lm in world.landmarks}
    out = []
    for target in targets_of(st.mode):
        if target in landmarks:
            xy = landmarks[target].position
            lp = percept.landmarks.get(target) if percept is not None else None
            if lp is None:
                lp = truth_landmark_percept(target, (smp.x, smp.y), heading, smp.v, xy)
            colour = loom_colour(lp.loom, lp.valid)
        else:
            other = next((s for s in states.values() if s.name != name and is_leader(s.name)
                          and s.sample is not None), None) if target == "leader" else None
            if other is None or other.sample is None:
                continue
            o = other.sample
            xy = (o.x, o.y)
            lead = percept.leader if percept is not None else None
            if lead is None:
                lead = truth_leader_percept((smp.x, smp.y), heading, smp.v, xy,
                                            (math.cos(o.theta), math.sin(o.theta)), o.v)
            colour = loom_colour(lead.virtual_loom, lead.valid and lead.virtual_loom_valid)
        out.append((target, np.array([smp.x, smp.y, z]), np.array([xy[0], xy[1], z]), colour))
    return out


@dataclass(frozen=True)
class ViewOptions:
    """How the scene is drawn.

    Attributes:
        eye, target: the browser camera position and the point it looks at (world m); ``None``
            places it over the world's open side, looking at the middle of the world.
        fov_deg: vertical field of view of the browser camera.
        frustum_m: depth of the drawn camera frustums (m, times the world scale).
        trail_step_m: a trail point is added when the rover has moved this far (m, times the
            world scale).
        label_m: width of the primitive label (m, times the world scale).
        background: top and bottom colours of the background gradient.
    """

    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    fov_deg: float = 50.0
    frustum_m: float = 1.0
    trail_step_m: float = 0.05
    label_m: float = 2.5
    background: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.62, 0.74, 0.88), (0.93, 0.95, 0.97))

    def __post_init__(self) -> None:
        for name in ("fov_deg", "frustum_m", "trail_step_m", "label_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ViewerError(f"ViewOptions.{name} must be a number > 0, got {v!r}")
        for name in ("eye", "target"):
            v = getattr(self, name)
            if v is not None and (len(v) != 3 or not all(math.isfinite(float(c)) for c in v)):
                raise ViewerError(f"ViewOptions.{name} must be 3 finite numbers, got {v!r}")
        if not 1.0 <= self.fov_deg <= 170.0:
            raise ViewerError(f"ViewOptions.fov_deg must be in [1, 170], got {self.fov_deg!r}")


def default_camera(world: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(eye, target)``: over the open side (``-y``) of the world, looking at its middle."""
    b = world.bounds
    target = np.array([(b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, 0.0])
    span = max(b.x_max - b.x_min, b.y_max - b.y_min)
    eye = target + np.array([-0.1 * span, -0.55 * span, 0.75 * span])
    return eye, target


def camera_commands(world: Any, options: ViewOptions) -> list[Command]:
    """Browser camera, background; MeshCat's grid and axes hidden."""
    g = _geometry_module()
    eye0, target0 = default_camera(world)
    eye = np.asarray(options.eye if options.eye is not None else eye0, float)
    target = np.asarray(options.target if options.target is not None else target0, float)
    rel = eye - target
    far = 20.0 * float(np.linalg.norm(rel)) + 100.0
    top, bottom = options.background
    return [
        set_object("/Cameras/default/rotated",
                   g.PerspectiveCamera(fov=options.fov_deg, aspect=4 / 3, near=0.02, far=far)),
        # MeshCat's orbit controls always look at the origin: the scene is moved instead, so
        # that ``target`` sits at the origin. The camera's "rotated" frame is y-up: world
        # (x, y, z) -> (x, z, -y).
        set_transform(_ROOT, _translation(*(-target))),
        set_property("/Cameras/default/rotated/<object>", "position",
                     [float(rel[0]), float(rel[2]), float(-rel[1])]),
        set_property("/Grid", "visible", False),
        set_property("/Axes", "visible", False),
        set_property("/Background", "top_color", list(top)),
        set_property("/Background", "bottom_color", list(bottom)),
    ]


class _Scene:
    """The static part of a trial's scene and the per-vehicle state (shared by the live viewer
    and the animation builder)."""

    def __init__(self, meta: TrialMeta, options: ViewOptions) -> None:
        self.meta = meta
        self.options = options
        self.world = _world_from_meta(meta)
        self.scale = float(self.world.scale)
        self.states: dict[str, _VehicleState] = {}
        for name in meta.vehicles:
            cams = cameras_of(meta, name)
            z = float(cams[0].offset_m[2]) if cams else 0.15
            self.states[name] = _VehicleState(name, z)

    def setup_commands(self) -> list[Command]:
        cmds = camera_commands(self.world, self.options) + world_commands(self.world)
        depth = self.options.frustum_m * self.scale
        for name in self.meta.vehicles:
            cmds += rover_commands(name)
            for k, info in enumerate(cameras_of(self.meta, name)):
                cmds.append(set_object(f"{_ROOT}/rovers/{name}/frustum/{k}",
                                       _lines(frustum_points(info, depth), FRUSTUM_RGB,
                                              segments=True)))
        return cmds

    def label(self, name: str, text: str) -> Any:
        return _text_sprite(f"{name}: {text}" if text else name,
                            size_m=self.options.label_m * self.scale)

    @property
    def label_height(self) -> float:
        return 0.45 * self.options.label_m * self.scale + 0.3


# ---------------------------------------------------------------------------------------------
# The live viewer


class MeshcatViewer:
    """A trial sink that streams the trial to a MeshCat viewer in the browser.

    Args:
        zmq_url: the ZeroMQ URL of a running MeshCat server (``tcp://127.0.0.1:6000``);
            ``None`` starts a server subprocess at :meth:`start` and stops it at :meth:`close`.
        host: the interface the started server's web page listens on (127.0.0.1 by default;
            ``0.0.0.0`` for every interface).
        rate_hz: the most live updates per wall-clock second (0 < rate <= 60; default 30).
        timeout_s: timeout of each request to the server; the world meshes at the start get
            ``START_TIMEOUT_S``.
        options: how the scene is drawn.
        on_url: called with the viewer's web URL once the world is drawn (e.g. to print it).
        channel: where commands go instead of a server (a :class:`SceneRecorder`, for tests).
        background: send each update as one asynchronous request, handed to ZeroMQ's I/O
            thread, and collect its reply at a later call: the trial never waits for the
            server, and an update is skipped while the previous one is unanswered. Needs
            loomlab's own server (batches); default: True with a server, False with a given
            ``channel`` (every request waited for: deterministic, for tests). With a plain
            MeshCat server (``zmq_url`` of ``meshcat-server``) every command is a request,
            waited for.
        clock: the wall clock used for rate limiting (``time.monotonic``).

    Contract: no method ever raises. The first failure (the server cannot start, does not
    answer within the timeout, or anything else) logs one warning; the viewer then stops its
    server and ignores the rest of the stream (:attr:`failed` holds the exception).
    """

    def __init__(self, zmq_url: str | None = None, *, host: str = DEFAULT_HOST,
                 rate_hz: float = DEFAULT_RATE_HZ, timeout_s: float = DEFAULT_TIMEOUT_S,
                 options: ViewOptions | None = None,
                 on_url: Callable[[str], None] | None = None,
                 channel: Any | None = None, background: bool | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if zmq_url is not None:
            validate_zmq_url(zmq_url)
        validate_host(host)
        if not (isinstance(rate_hz, int | float) and 0 < rate_hz <= MAX_RATE_HZ):
            raise ViewerError(f"view rate_hz must be in (0, {MAX_RATE_HZ:g}], got {rate_hz!r}")
        if not (isinstance(timeout_s, int | float) and 0 < timeout_s <= 60):
            raise ViewerError(f"view timeout_s must be in (0, 60], got {timeout_s!r}")
        self.zmq_url = zmq_url
        self.host = host
        self.rate_hz = float(rate_hz)
        self.timeout_s = float(timeout_s)
        self.options = options or ViewOptions()
        self.on_url = on_url
        self.clock = clock
        self.channel = channel
        self.background = channel is None if background is None else bool(background)
        self.server: MeshcatServer | None = None
        self.web_url: str | None = None
        self.failed: BaseException | None = None
        self.updates = 0  # updates sent
        self.skipped = 0  # updates skipped while the previous one was still being sent
        #: wall time spent inside the sink's methods, s, and in :meth:`start` (server start,
        #: world meshes) alone
        self.busy_s = 0.0
        self.start_s = 0.0
        self._scene: _Scene | None = None
        self._last_flush: float | None = None
        self._last_trail: float | None = None
        self._dirty = False
        self._labels: dict[str, str] = {}
        self._trail_sent: dict[str, int] = {}  # trail points already sent
        self._rays: dict[str, dict[str, list]] = {}
        self._async = False  # updates are asynchronous requests (see ``background``)
        self._closed = False

    # -- the guard -------------------------------------------------------------------------

    def _guarded(self, what: str, fn: Callable[[], None]) -> None:
        if self.failed is not None or self._closed:
            return
        t0 = time.perf_counter()
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - a viewer must never stop a trial
            self.failed = exc
            log.warning("MeshCat viewer failed in %s (%s: %s); the trial goes on without it",
                        what, type(exc).__name__, exc)
            self._shutdown()
        finally:
            self.busy_s += time.perf_counter() - t0

    def _shutdown(self) -> None:
        channel, self.channel = self.channel, None
        if channel is not None:
            try:
                channel.close()
            except Exception:  # noqa: BLE001
                log.debug("closing the viewer channel failed", exc_info=True)
        if self.server is not None:
            try:
                self.server.stop()
            except Exception:  # noqa: BLE001
                log.debug("stopping the MeshCat server failed", exc_info=True)

    # -- TrialSink -------------------------------------------------------------------------

    def start(self, meta: TrialMeta) -> None:
        busy = self.busy_s
        self._guarded("start", lambda: self._start(meta))
        self.start_s = self.busy_s - busy

    def vehicle(self, sample: VehicleSample) -> None:
        self._guarded("vehicle", lambda: self._vehicle(sample))

    def frame(self, sample: FrameSample) -> None:
        self._guarded("frame", lambda: self._frame(sample))

    def switch(self, event: SwitchEvent) -> None:
        self._guarded("switch", lambda: self._switch(event))

    def close(self, summary: TrialSummary | None) -> None:
        self._guarded("close", lambda: self._close(summary))
        self._closed = True
        self._shutdown()

    def flush(self) -> None:
        """Send the latest state now (not rate limited) and wait until it is sent (at most
        ``timeout_s``). Like every method it never raises."""
        def work() -> None:
            self._dispatch(self._update(final=True), wait=True)
            self._collect(wait=True)

        self._guarded("flush", work)

    # -- implementation --------------------------------------------------------------------

    def _start(self, meta: TrialMeta) -> None:
        scene = _Scene(meta, self.options)  # validates the world before starting anything
        if self.channel is None:
            if self.zmq_url is None:
                self.server = start_server(self.host)
                self.zmq_url = self.server.zmq_url
            self.channel = ZmqChannel(self.zmq_url, self.timeout_s)
            self.web_url = self.channel.web_url()
        self._scene = scene
        commands = [Command("delete", _ROOT, _pack({"type": "delete", "path": _ROOT}))]
        commands += scene.setup_commands()
        for name in meta.vehicles:
            commands += self._label_commands(name, "")
        self.channel.send_batch(commands, START_TIMEOUT_S)
        self._async = self.background and getattr(self.channel, "batches", False)
        if self.web_url and self.on_url is not None:
            self.on_url(self.web_url)
        log.info("MeshCat viewer at %s", self.web_url)

    def _vehicle(self, sample: VehicleSample) -> None:
        scene = self._scene
        if scene is None or sample.vehicle not in scene.states:
            return
        st = scene.states[sample.vehicle]
        st.sample = sample
        if sample.mode:
            st.mode = sample.mode
        step = self.options.trail_step_m * scene.scale
        if not st.trail or math.dist(st.trail[-1], (sample.x, sample.y)) >= step:
            st.trail.append((sample.x, sample.y))
        self._dirty = True
        self._maybe_flush()

    def _frame(self, sample: FrameSample) -> None:
        scene = self._scene
        if scene is None or sample.vehicle not in scene.states:
            return
        scene.states[sample.vehicle].percept = sample.percept
        self._dirty = True
        self._maybe_flush()

    def _switch(self, event: SwitchEvent) -> None:
        scene = self._scene
        if scene is None or event.vehicle not in scene.states:
            return
        scene.states[event.vehicle].mode = event.to_primitive
        self._dirty = True
        self._maybe_flush()

    def _close(self, summary: TrialSummary | None) -> None:
        if self._scene is None:
            return
        batch = self._update(final=True) if self._dirty else []
        if summary is not None:
            for name, st in self._scene.states.items():
                batch += self._label_commands(
                    name, f"{st.mode} | {summary.outcome} at {summary.t:.1f} s")
        self._dispatch(batch, wait=True)
        self._collect(wait=True)

    def _maybe_flush(self) -> None:
        now = self.clock()
        if self._last_flush is not None and now - self._last_flush < 1.0 / self.rate_hz:
            return
        if self._async and not self._collect(wait=False):
            self.skipped += 1  # the previous update is not answered yet
            return
        self._last_flush = now
        self._dispatch(self._update())

    def _collect(self, wait: bool) -> bool:
        """Collect the reply of the pending asynchronous update; True when none is pending.
        Raises :class:`ViewerDisconnected` when it is overdue or the server refused it."""
        channel = self.channel
        if not self._async or channel is None or not channel.pending:
            return True
        reply = channel.wait_reply() if wait else channel.poll_reply()
        if reply is None:
            return False
        if reply != b"ok":
            raise ViewerDisconnected(f"MeshCat server refused an update: {reply[:80]!r}")
        return True

    def _dispatch(self, batch: list[Command], wait: bool = False) -> None:
        if not batch or self.channel is None:
            return
        if self._async:
            if wait:
                self._collect(wait=True)
            self.channel.send_async(self.channel.batch_frames(batch))
        else:
            self.channel.send_batch(batch)

    def _update(self, final: bool = False) -> list[Command]:
        """The commands of one live update; the bookkeeping assumes they are all sent."""
        scene = self._scene
        if scene is None or not self._dirty:
            return []
        self._dirty = False
        self.updates += 1
        now = self.clock()
        trails = final or self._last_trail is None or now - self._last_trail >= TRAIL_PERIOD_S
        if trails:
            self._last_trail = now
        batch: list[Command] = []
        for name, st in scene.states.items():
            if st.sample is None:
                continue
            batch.append(set_transform(f"{_ROOT}/rovers/{name}",
                                       _translation(st.sample.x, st.sample.y, 0.0,
                                                    st.sample.theta)))
            if self._labels.get(name) != st.mode:
                batch += self._label_commands(name, st.mode)
            if trails:
                batch += self._trail_commands(name, st)
            batch += self._ray_commands(name)
        return batch

    def _label_commands(self, name: str, text: str) -> list[Command]:
        scene = self._scene
        assert scene is not None
        self._labels[name] = text
        path = f"{_ROOT}/rovers/{name}/label"
        return [set_object(path, scene.label(name, text)),
                set_transform(path, _translation(0.0, 0.0, scene.label_height))]

    def _trail_commands(self, name: str, st: _VehicleState) -> list[Command]:
        """The trail in objects of ``_TRAIL_CHUNK`` points (sharing their end points); only the
        chunks with new points are sent."""
        n = len(st.trail)
        sent = self._trail_sent.get(name, 0)
        if n < 2 or sent == n:
            return []
        per = _TRAIL_CHUNK - 1
        first = max(0, (sent - 1) // per) if sent else 0
        last = (n - 2) // per
        rgb = _tint(rover_rgb(name))
        out = []
        for k in range(first, last + 1):
            pts = st.trail[k * per:k * per + _TRAIL_CHUNK]
            if len(pts) >= 2:
                xyz = np.column_stack([np.asarray(pts), np.full(len(pts), 0.02)])
                out.append(set_object(f"{_ROOT}/trails/{name}/{k}",
                                      _lines(xyz, rgb, segments=False)))
        self._trail_sent[name] = n
        return out

    def _ray_commands(self, name: str) -> list[Command]:
        """Rays as unit segments, one per feature (made once), placed, turned and stretched by
        their transform; the colour is sent only when it changes (by 1/64 or more)."""
        scene = self._scene
        assert scene is not None
        state = self._rays.setdefault(name, {})  # target -> [visible, colour key]
        out = []
        used = set()
        for target, a, b, rgb in ray_segments(scene.world, scene.states, name):
            used.add(target)
            path = f"{_ROOT}/rays/{name}/{target}"
            st = state.get(target)
            if st is None:
                out.append(set_object(path, _unit_ray()))
                st = state[target] = [True, None]
            elif not st[0]:
                out.append(set_property(path, "visible", True))
                st[0] = True
            key = tuple(int(round(64 * c)) for c in rgb)
            if key != st[1]:
                out.append(set_property(path, "color", [*rgb, 1.0]))
                st[1] = key
            out.append(set_transform(path, _ray_matrix(a, b)))
        for target, st in state.items():
            if st[0] and target not in used:
                out.append(set_property(f"{_ROOT}/rays/{name}/{target}", "visible", False))
                st[0] = False
        return out

    def static_html(self) -> str:
        """The current live scene as one HTML file (with a :class:`SceneRecorder` channel)."""
        if not isinstance(self.channel, SceneRecorder):
            raise ViewerError("static_html needs the viewer to record into a SceneRecorder; "
                              "use AnimationBuilder for a recording")
        return self.channel.static_html()


# ---------------------------------------------------------------------------------------------
# Playback: the stream as a MeshCat animation


class AnimationBuilder:
    """A trial sink that keeps the stream (poses, percepts, modes; not the images) and builds a
    MeshCat animation of it at ``fps`` frames per second of trial time.

    The animation holds: each rover's pose; its trail, growing as it drives; the rays of its
    active primitive with their loom colours (each ray shown only while its feature is in use);
    the label of the active primitive. :meth:`commands` gives the MeshCat commands,
    :meth:`static_html` one self-contained HTML file, :meth:`send_to` sends them to a server.
    """

    def __init__(self, options: ViewOptions | None = None, fps: int = ANIMATION_FPS) -> None:
        if not (isinstance(fps, int) and 1 <= fps <= 120):
            raise ViewerError(f"animation fps must be an integer in [1, 120], got {fps!r}")
        self.options = options or ViewOptions()
        self.fps = fps
        self.meta: TrialMeta | None = None
        self.summary: TrialSummary | None = None
        self.samples: dict[str, list[VehicleSample]] = {}
        self.percepts: dict[str, list[Percept]] = {}

    # -- TrialSink -------------------------------------------------------------------------

    def start(self, meta: TrialMeta) -> None:
        self.meta = meta
        self.samples = {name: [] for name in meta.vehicles}
        self.percepts = {name: [] for name in meta.vehicles}

    def vehicle(self, sample: VehicleSample) -> None:
        self.samples.setdefault(sample.vehicle, []).append(sample)

    def frame(self, sample: FrameSample) -> None:
        self.add_percept(sample.vehicle, sample.percept)

    def add_percept(self, vehicle: str, percept: Percept) -> None:
        """A percept without its frame (e.g. read from a recording)."""
        self.percepts.setdefault(vehicle, []).append(percept)

    def switch(self, event: SwitchEvent) -> None:
        pass  # the modes come with the vehicle samples

    def close(self, summary: TrialSummary | None) -> None:
        self.summary = summary

    # -- building --------------------------------------------------------------------------

    def commands(self, play: bool = True) -> list[Command]:
        """Every command of the scene and the animation (the ``set_animation`` last).

        Raises:
            ValueError: no :class:`TrialMeta` or no vehicle sample was seen.
        """
        _import_meshcat()
        from meshcat.animation import Animation
        from meshcat.path import Path as McPath

        if self.meta is None:
            raise ValueError("the stream has no trial metadata (TrialMeta), nothing to show")
        names = [n for n in self.meta.vehicles if self.samples.get(n)]
        if not names:
            raise ValueError("the stream has no vehicle samples, nothing to animate")
        scene = _Scene(self.meta, self.options)
        cmds = scene.setup_commands()
        t0 = min(self.samples[n][0].t for n in names)
        t1 = max(self.samples[n][-1].t for n in names)
        n_frames = int(math.floor((t1 - t0) * self.fps + 1e-9)) + 1
        frame_t = t0 + np.arange(n_frames) / self.fps
        anim = Animation(default_framerate=self.fps)

        def clip(path: str) -> Any:
            return anim.at_frame(_PathVis(McPath(_split(path))), 0).get_clip()

        # Per vehicle and frame: the index of the latest sample at or before the frame.
        index = {}
        for n in names:
            ts = np.array([s.t for s in self.samples[n]])
            index[n] = np.clip(np.searchsorted(ts, frame_t + 1e-9, side="right") - 1, 0,
                               len(ts) - 1)
        for n in names:
            samples = self.samples[n]
            c = clip(f"{_ROOT}/rovers/{n}")
            for k, i in enumerate(index[n]):
                s = samples[i]
                c.set_property(k, "position", "vector3", [s.x, s.y, 0.0])
                c.set_property(k, "quaternion", "quaternion",
                               [0.0, 0.0, math.sin(s.theta / 2), math.cos(s.theta / 2)])
            cmds += self._trail(n, samples, index[n], clip, scene)
            cmds += self._labels(n, samples, index[n], clip, scene)
        cmds += self._rays(names, index, clip, scene)
        cmds += _first_frame(anim)
        cmds.append(Command("set_animation", _ANIMATION_NODE, _pack({
            "type": "set_animation", "path": "", "animations": anim.lower(),
            "options": {"play": bool(play), "repetitions": 1}})))
        return cmds

    def _trail(self, name: str, samples: list[VehicleSample], index: np.ndarray,
               clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """The path in pieces of ``TRAIL_PIECE_S`` of trial time, each shown from the frame its
        first point is reached (three.js cannot animate a line's drawn length)."""
        step = self.options.trail_step_m * scene.scale
        pts: list[tuple[float, float]] = []
        upto = np.zeros(len(samples), int)  # trail points reached at sample i
        for i, s in enumerate(samples):
            if not pts or math.dist(pts[-1], (s.x, s.y)) >= step:
                pts.append((s.x, s.y))
            upto[i] = len(pts)
        if len(pts) < 2:
            return []
        reached = upto[index]  # per frame
        per_piece = max(1, int(round(TRAIL_PIECE_S * self.fps)))
        rgb = _tint(rover_rgb(name))
        cmds = []
        start = 0  # first point of the next piece
        for j, k0 in enumerate(range(0, len(index), per_piece)):
            k1 = min(k0 + per_piece, len(index)) - 1
            end = int(reached[k1])
            if end - start < 1:
                continue
            piece = pts[max(start - 1, 0):end]
            if len(piece) < 2:
                continue
            path = f"{_ROOT}/trails/{name}/{j}"
            xyz = np.array([(x, y, 0.02) for x, y in piece])
            cmds.append(set_object(path, _lines(xyz, rgb, segments=False)))
            c = clip(path)
            if k0 > 0:
                c.set_property(0, "visible", "boolean", False)
            c.set_property(k0, "visible", "boolean", True)
            start = end
        return cmds

    def _labels(self, name: str, samples: list[VehicleSample], index: np.ndarray,
                clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """One label per primitive the vehicle used, visible while it is active."""
        modes = [samples[i].mode for i in index]
        cmds = []
        for j, mode in enumerate(dict.fromkeys(modes)):
            path = f"{_ROOT}/rovers/{name}/labels/{j}"
            cmds += [set_object(path, scene.label(name, mode)),
                     set_transform(path, _translation(0.0, 0.0, scene.label_height))]
            c = clip(path)
            prev = None
            for k, m in enumerate(modes):
                on = m == mode
                if on != prev:
                    c.set_property(k, "visible", "boolean", on)
                    prev = on
        return cmds

    def _rays(self, names: Sequence[str], index: Mapping[str, np.ndarray],
              clip: Callable[[str], Any], scene: _Scene) -> list[Command]:
        """Per (vehicle, feature) a unit segment along x, placed, turned and stretched from the
        camera to the feature, coloured by loom, visible while the feature is in use."""
        cmds: list[Command] = []
        percept_t = {n: np.array([p.t for p in self.percepts.get(n, [])]) for n in names}
        rays: dict[tuple[str, str], dict[int, tuple]] = {}
        n_frames = len(next(iter(index.values())))
        for k in range(n_frames):
            for n in names:
                st = scene.states[n]
                st.sample = self.samples[n][index[n][k]]
                st.mode = st.sample.mode
                pts = percept_t[n]
                j = int(np.searchsorted(pts, st.sample.t + 1e-9, side="right")) - 1
                st.percept = self.percepts[n][j] if j >= 0 else None
            for n in names:
                for target, a, b, rgb in ray_segments(scene.world, scene.states, n):
                    rays.setdefault((n, target), {})[k] = (a, b, rgb)
        for (n, target), frames in rays.items():
            path = f"{_ROOT}/rays/{n}/{target}"
            cmds.append(set_object(path, _unit_ray()))
            c = clip(path)
            prev = None
            for k in range(n_frames):
                on = k in frames
                if on != prev:
                    c.set_property(k, "visible", "boolean", on)
                    prev = on
                if not on:
                    continue
                a, b, rgb = frames[k]
                d = b - a
                yaw = math.atan2(d[1], d[0])
                c.set_property(k, "position", "vector3", [float(v) for v in a])
                c.set_property(k, "quaternion", "quaternion",
                               [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
                c.set_property(k, "scale", "vector3",
                               [max(float(np.hypot(d[0], d[1])), 1e-6), 1.0, 1.0])
                c.set_property(k, "material.color", "color", list(rgb))
        return cmds

    def static_html(self, play: bool = True) -> str:
        """The animation as one self-contained HTML file (opens offline)."""
        rec = SceneRecorder()
        for cmd in self.commands(play=play):
            rec.send(cmd)
        title = f"loomlab {self.meta.world_name}" if self.meta else "loomlab"
        return rec.static_html(title=title)

    def send_to(self, channel: Any, play: bool = True) -> None:
        """Send the scene and the animation to ``channel`` (a :class:`ZmqChannel`)."""
        cmds = [Command("delete", _ROOT, _pack({"type": "delete", "path": _ROOT}))]
        channel.send_batch(cmds + self.commands(play=play), START_TIMEOUT_S)


def _first_frame(anim: Any) -> list[Command]:
    """Static commands that show the animation's frame 0 (seen before "play" is pressed)."""
    cmds = []
    for path, clip in anim.clips.items():
        p = path.lower()
        for name, track in clip.tracks.items():
            if not track.frames or track.frames[0] != 0:
                continue
            value = track.values[0]
            if name == "material.color":
                cmds.append(set_property(p, "color", [*value, 1.0]))
            elif name in ("position", "quaternion", "scale", "visible"):
                cmds.append(set_property(p, name, value))
    return cmds


class _PathVis:
    """The minimal stand-in for a ``meshcat.Visualizer`` that ``Animation.at_frame`` needs."""

    def __init__(self, path: Any) -> None:
        self.path = path


def replay(records: Iterable[Any], sink: TrialSink) -> TrialSink:
    """Feed stream ``records`` (TrialMeta, VehicleSample, FrameSample, SwitchEvent,
    TrialSummary, in order) into ``sink``; close it at the end (with the summary, if any)."""
    summary = None
    closed = False
    for r in records:
        if isinstance(r, TrialMeta):
            sink.start(r)
        elif isinstance(r, VehicleSample):
            sink.vehicle(r)
        elif isinstance(r, FrameSample):
            sink.frame(r)
        elif isinstance(r, SwitchEvent):
            sink.switch(r)
        elif isinstance(r, TrialSummary):
            summary = r
            sink.close(r)
            closed = True
        else:
            raise ValueError(f"not a trial stream record: {type(r).__name__}")
    if not closed:
        sink.close(summary)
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


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="MeshCat server for loomlab (see trials.viewer)")
    parser.add_argument("--host", default=DEFAULT_HOST)
    parser.add_argument("--parent-pid", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        serve(validate_host(args.host), args.parent_pid)
    except KeyboardInterrupt:
        pass
    return 0
