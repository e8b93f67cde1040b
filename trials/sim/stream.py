"""The trial stream: what a running trial tells its observers (sinks).

A trial emits, in time order: one :class:`TrialMeta` at the start, a :class:`VehicleSample`
per vehicle per control tick, a :class:`FrameSample` per camera frame, a
:class:`SwitchEvent` per change of primitive, and one :class:`TrialSummary` at the end.
Sinks (recorder, MeshCat viewer, metrics) implement :class:`TrialSink`; they only observe.

:class:`GuardedSink` wraps a sink so that its failure never changes or stops a trial: the
first exception is logged as one warning and the sink is switched off.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from contract.percept import Percept

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraInfo:
    """Pinhole intrinsics and mount of a vehicle's camera (for calibration records)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    mount: str = "forward"  # forward | left | right
    rate_hz: float = 30.0
    #: camera pose in the vehicle body frame: (x ahead, y left, z up) in m, and the yaw of the
    #: optical axis from x (left positive), its pitch (down positive) and the roll about it
    #: (robots.camera_model.body_from_camera), deg
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0


@dataclass(frozen=True)
class TrialMeta:
    """Everything needed to reproduce a trial: world file text, seed, settings, versions.

    ``t0`` (s) is when the recording starts: its metadata, calibrations and static transforms
    are stamped with it. A trial starts at 0; a replay of real footage at its first frame,
    whose time is the robot's clock (a real bag's Unix time), so that the recording spans the
    footage and not the years since 1970."""

    world_name: str
    world_text: str
    seed: int
    perception: str  # "truth" | "vision" | "replay"
    physics_hz: float
    control_hz: float
    vehicles: Sequence[str]
    cameras: Mapping[str, CameraInfo]
    versions: Mapping[str, str] = field(default_factory=dict)
    settings: Mapping[str, Any] = field(default_factory=dict)
    t0: float = 0.0


@dataclass(frozen=True)
class VehicleSample:
    """State of one vehicle at one control tick."""

    t: float
    vehicle: str
    x: float
    y: float
    theta: float
    v: float
    omega: float
    odom_x: float
    odom_y: float
    odom_theta: float
    odom_v: float
    odom_omega: float
    cmd_v: float
    cmd_u: float
    wheel_left: float  # commanded wheel angular velocity, rad/s
    wheel_right: float
    saturated: bool
    mode: str  # active primitive, e.g. "u_d[b,c]"
    odom_t: float | None = None  # the odometry reading's own clock (s), when it differs from t


@dataclass(frozen=True)
class FrameSample:
    """One camera frame, the percept computed from it, and an optional debug overlay.

    ``draw``, when given, draws the overlay later (bound to this frame's vision result), so a
    sink running beside the loop (:class:`trials.sim.background.BackgroundSink`) can draw it
    off the critical path; :meth:`with_overlay` resolves it.

    ``jpeg`` holds the camera's own bytes when it streams JPEG (``rgb`` is decoded from them,
    :attr:`robots.camera.Frame.jpeg`): a recorder writing JPEG frames keeps them unchanged.
    """

    t: float
    vehicle: str
    rgb: np.ndarray  # (H, W, 3) uint8
    percept: Percept
    overlay: np.ndarray | None = None
    draw: Callable[[], np.ndarray] | None = field(default=None, compare=False, repr=False)
    jpeg: bytes | None = field(default=None, repr=False)

    def with_overlay(self) -> FrameSample:
        """This sample with its deferred overlay drawn (itself when there is none to draw)."""
        if self.draw is None:
            return self
        return replace(self, overlay=self.draw() if self.overlay is None else self.overlay,
                       draw=None)


@dataclass(frozen=True)
class SwitchEvent:
    """A change of the active primitive of one vehicle."""

    t: float
    vehicle: str
    from_primitive: str
    to_primitive: str
    reason: str


@dataclass(frozen=True)
class TrialSummary:
    """The end of a trial: why it ended and its metrics (JSON-ready values)."""

    t: float
    outcome: str  # "goal" | "collision" | "out_of_bounds" | "timeout"
    metrics: Mapping[str, Any]


class TrialSink(Protocol):
    """An observer of the trial stream. Every method may be a no-op."""

    def start(self, meta: TrialMeta) -> None: ...
    def vehicle(self, sample: VehicleSample) -> None: ...
    def frame(self, sample: FrameSample) -> None: ...
    def switch(self, event: SwitchEvent) -> None: ...
    def close(self, summary: TrialSummary | None) -> None: ...


class GuardedSink:
    """Forwards to ``sink`` until it raises once; then logs one warning and drops the rest."""

    def __init__(self, sink: TrialSink, name: str | None = None) -> None:
        self.sink = sink
        self.name = name or type(sink).__name__
        self.failed: BaseException | None = None

    @property
    def defers_overlay(self) -> bool:
        """Whether the sink draws deferred overlays itself (a background sink does)."""
        return bool(getattr(self.sink, "defers_overlay", False))

    def _call(self, method: str, *args: Any) -> None:
        if self.failed is not None:
            return
        try:
            getattr(self.sink, method)(*args)
        except Exception as exc:  # noqa: BLE001 - a sink must never stop a trial
            self.failed = exc
            log.warning("%s failed in %s (%s: %s); the trial goes on without it",
                        self.name, method, type(exc).__name__, exc)

    def start(self, meta: TrialMeta) -> None:
        self._call("start", meta)

    def vehicle(self, sample: VehicleSample) -> None:
        self._call("vehicle", sample)

    def frame(self, sample: FrameSample) -> None:
        self._call("frame", sample)

    def switch(self, event: SwitchEvent) -> None:
        self._call("switch", event)

    def close(self, summary: TrialSummary | None) -> None:
        self._call("close", summary)


def dispatch(sink: TrialSink, record: object) -> None:
    """Hand one stream record to the sink method that takes it: :class:`TrialMeta` to
    ``start``, :class:`VehicleSample` to ``vehicle``, :class:`FrameSample` to ``frame``,
    :class:`SwitchEvent` to ``switch``, :class:`TrialSummary` to ``close``."""
    if isinstance(record, TrialMeta):
        sink.start(record)
    elif isinstance(record, VehicleSample):
        sink.vehicle(record)
    elif isinstance(record, FrameSample):
        sink.frame(record)
    elif isinstance(record, SwitchEvent):
        sink.switch(record)
    elif isinstance(record, TrialSummary):
        sink.close(record)
    else:
        raise TypeError(f"not a trial stream record: {type(record).__name__}")
