"""The live viewer: :class:`MeshcatViewer`, a :class:`~trials.sim.stream.TrialSink` that streams a
running trial to a MeshCat viewer in the browser, at most ``rate_hz`` updates per wall-clock
second, so viewing costs the trial a bounded share of its time whatever its speed."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from trials.sim.stream import FrameSample, SwitchEvent, TrialMeta, TrialSummary, VehicleSample
from trials.viewer.channel import DEFAULT_TIMEOUT_S, START_TIMEOUT_S, ZmqChannel, _expect_ok
from trials.viewer.commands import _ROOT, Command, delete, set_object, set_property, set_transform
from trials.viewer.elements import _ray_matrix, _translation, _unit_ray
from trials.viewer.errors import ViewerError
from trials.viewer.recorder import SceneRecorder
from trials.viewer.scene import ViewOptions, _Scene, _trail_line, _VehicleState, ray_segments
from trials.viewer.server import (
    DEFAULT_HOST,
    MeshcatServer,
    start_server,
    validate_host,
    validate_zmq_url,
)

#: The viewer's one logger ("trials.viewer", the name its users and tests filter on).
log = logging.getLogger(__package__)

#: Default (and largest allowed) live update rate, updates per wall-clock second.
DEFAULT_RATE_HZ = 30.0
MAX_RATE_HZ = 60.0
_TRAIL_CHUNK = 256  # points per live trail object (only the newest chunk is re-sent)
#: Wall time (s) between live trail updates (the rover itself moves at ``rate_hz``).
TRAIL_PERIOD_S = 0.2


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
        commands = [delete(_ROOT)] + scene.setup_commands()
        for name in meta.vehicles:
            commands += self._label_commands(name, "")
        self.channel.send_batch(commands, START_TIMEOUT_S)
        self._async = self.background and getattr(self.channel, "batches", False)
        if self.web_url and self.on_url is not None:
            self.on_url(self.web_url)
        log.info("MeshCat viewer at %s", self.web_url)

    def _state(self, vehicle: str) -> _VehicleState | None:
        """The state of ``vehicle`` (``None`` before :meth:`start` or for an unknown one)."""
        return self._scene.states.get(vehicle) if self._scene is not None else None

    def _changed(self) -> None:
        self._dirty = True
        self._maybe_flush()

    def _vehicle(self, sample: VehicleSample) -> None:
        st = self._state(sample.vehicle)
        if st is None:
            return
        st.sample = sample
        if sample.mode:
            st.mode = sample.mode
        assert self._scene is not None
        self._scene.extend_trail(st.trail, sample.x, sample.y)
        self._changed()

    def _frame(self, sample: FrameSample) -> None:
        st = self._state(sample.vehicle)
        if st is not None:
            st.percept = sample.percept
            self._changed()

    def _switch(self, event: SwitchEvent) -> None:
        st = self._state(event.vehicle)
        if st is not None:
            st.mode = event.to_primitive
            self._changed()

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
        _expect_ok(reply, "an update")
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
        return scene.label_commands(f"{_ROOT}/rovers/{name}/label", name, text)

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
        out = []
        for k in range(first, last + 1):
            pts = st.trail[k * per:k * per + _TRAIL_CHUNK]
            if len(pts) >= 2:
                out.append(set_object(f"{_ROOT}/trails/{name}/{k}", _trail_line(name, pts)))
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
