"""The two protocols a trial's vehicles plug in: a :class:`Perceiver` and a :class:`Controller`.

Each control tick, a vehicle's perceiver turns an :class:`Observation` (the time, the
vehicle's odometry, its camera frame when it has one, and the true states the simulator knows)
into a :class:`~contract.percept.Percept`; its controller turns the percept into a curvature
``u`` (1/m) at the trial's constant speed. The switching supervisor
(:class:`controllers.supervisor.Supervisor`) is the default controller; the vision estimator,
the exact geometry and the blind ablation are the built-in perceivers
(:mod:`trials.sim.perception`). A custom controller is any callable ``percept -> u``::

    def make(ctx):                     # ctx: trials.sim.vehicle.VehicleContext
        return lambda percept: 0.25    # a constant curvature, 1/m

and plugs in from Python (``VehicleConfig(controller=make)``) or from the command line
(``loomlab run --controller my_module:make``). See docs/trials.md, "Vehicles".

A perceiver meant for real hardware must not read :attr:`Observation.me` or
:attr:`Observation.leader`: they are the simulator's ground truth, there for the ideal
("truth") perceiver and for evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from contract.percept import Percept


@dataclass(frozen=True)
class VehicleState:
    """True planar state of a vehicle: position (m), unit heading, speed (m/s), yaw rate
    (rad/s)."""

    position: np.ndarray
    heading: np.ndarray
    speed: float
    yaw_rate: float = 0.0


@dataclass(frozen=True)
class Observation:
    """What a vehicle's perceiver receives at one control tick.

    Attributes:
        t: trial time, s.
        odometry: the vehicle's odometry reading (``robots.odometry.Odometry``: ``t``, ``x``,
            ``y``, ``theta``, ``v``, ``omega``), noisy like wheel odometry.
        frame: the camera frame (``robots.camera.Frame``, ``.rgb`` an H×W×3 ``uint8`` image)
            when the perceiver uses a camera (:attr:`Perceiver.uses_camera`), else ``None``.
        me: the vehicle's true state (ground truth).
        leader: the true state of the vehicle it follows, ``None`` when it follows none.
    """

    t: float
    odometry: Any
    frame: Any
    me: VehicleState
    leader: VehicleState | None = None


@runtime_checkable
class Perceiver(Protocol):
    """Turns observations into percepts, one per control tick.

    ``uses_camera`` says whether the simulator must render the vehicle's camera for it (a
    camera frame costs milliseconds). Perceivers may keep state between ticks; a new trial
    builds new ones.
    """

    uses_camera: bool

    def perceive(self, observation: Observation) -> Percept:
        """The percept of this tick."""
        ...


@runtime_checkable
class Controller(Protocol):
    """Turns a percept into a curvature ``u`` (1/m), one call per control tick.

    Optional attributes a trial reads when present: ``active`` (a label of the current mode,
    logged as the vehicle's mode; default ``"custom"``) and ``switches`` (a growing sequence of
    events with ``t``, ``from_primitive``, ``to_primitive`` and ``reason``, as
    :class:`controllers.supervisor.Supervisor` keeps).
    """

    def __call__(self, percept: Percept) -> float:
        """The curvature for this tick."""
        ...


def controller_mode(controller: Controller) -> str:
    """The mode label a trial logs for ``controller``."""
    return str(getattr(controller, "active", "custom"))


def controller_switches(controller: Controller) -> Sequence[Any]:
    """The switch events ``controller`` has logged so far (empty when it keeps none)."""
    return getattr(controller, "switches", ())
