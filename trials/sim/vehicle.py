"""Vehicles of a trial: a rover body, its camera and odometry, a perceiver and a controller.

A :class:`VehicleConfig` says what a vehicle is: its name, its perception (``"truth"``,
``"vision"``, ``"blind"``, a ``module:factory`` spec or a factory), its controller
(``"plan"``: what the world's plan names, ``"supervisor"``, ``"tau-balancing"``, a spec or a
factory), the vehicle it follows (``follows``, ``None`` for none), how far behind the entry
pose it starts and when it enters (``enter_s``). A vehicle that another one follows wears the
leader's colours (``robots.urdf.RoverSpec.leader()``), so a follower's vision can find it.

Factories are called once per vehicle per trial with the vehicle's :class:`VehicleContext` and
return a :class:`contract.protocols.Perceiver` or :class:`contract.protocols.Controller`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from contract.checks import check_number
from contract.percept import Percept
from contract.protocols import Controller, Perceiver
from controllers.supervisor import Supervisor, SupervisorConfig
from controllers.tau_balancing import TauBalancing, TauBalancingConfig
from robots.camera import Camera
from robots.odometry import OdometryNoise
from robots.rover import Rover
from robots.urdf import RoverSpec
from trials.sim.perception import BlindPerceiver, TruthPerceiver, VisionPerceiver
from trials.sim.plugins import PluginError, load_factory
from worlds.types import World

#: the built-in perceptions and controller, by name
PERCEPTIONS = ("truth", "vision", "blind")
CONTROLLERS = ("plan", "supervisor", "tau-balancing")

PerceiverFactory = Callable[["VehicleContext"], Perceiver]
ControllerFactory = Callable[["VehicleContext"], Controller]


class TrialConfigError(ValueError):
    """A trial or vehicle setting that is invalid; the message names it and the reason."""


def _check_choice(name: str, value: Any, builtin: tuple[str, ...]) -> None:
    if callable(value):
        return
    if not isinstance(value, str) or not (value in builtin or ":" in value):
        raise TrialConfigError(f"{name} must be one of {builtin}, a MODULE:FACTORY spec or a "
                               f"factory, got {value!r}")


@dataclass(frozen=True)
class VehicleConfig:
    """One vehicle of a trial.

    Attributes:
        name: unique name (``"follower"``, ``"leader"``, ...).
        perception: ``"truth"``, ``"vision"``, ``"blind"``, ``"module:factory"`` or a factory
            ``ctx -> Perceiver``.
        controller: ``"plan"`` (the default: the controller the world's plan names, the
            supervisor unless it says ``controller = "tau-balancing"``), ``"supervisor"`` (the
            switching supervisor with the world's plans), ``"tau-balancing"``
            (:class:`controllers.tau_balancing.TauBalancing` on the region time-to-transit),
            ``"module:factory"`` or a factory ``ctx -> Controller``.
        follows: name of the vehicle it follows (its leader plan, and the leader percept, are
            about that vehicle), ``None`` for none.
        behind_m: start distance (m) behind the drawn entry pose, along the corridor (the entry
            model's mean heading), given at scale 1 as the world file's lengths are: at the
            trial's scale ``s`` the vehicle starts ``behind_m * s`` behind, the same time
            headway at the scaled speed; every vehicle has the drawn heading.
        enter_s: the time (s) the vehicle enters the world at its start pose, at the first
            control tick at or after it (default 0). Before it enters it is not in the world:
            it has no body, no camera sees it, and it is not stepped, perceived, steered or
            logged (its log starts at its entry); a vehicle that follows it has no leader
            percept of it yet. The trial's first vehicle (the subject) enters at 0. A trial
            ends with ``"goal"`` only once every vehicle has entered and finished.
    """

    name: str
    perception: str | PerceiverFactory = "vision"
    controller: str | ControllerFactory = "plan"
    follows: str | None = None
    behind_m: float = 0.0
    enter_s: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name and self.name.replace("_", "")
                .replace("-", "").isalnum()):
            raise TrialConfigError(f"vehicle name must be letters, digits, '_' or '-', got "
                                   f"{self.name!r}")
        _check_choice(f"vehicle {self.name!r} perception", self.perception, PERCEPTIONS)
        _check_choice(f"vehicle {self.name!r} controller", self.controller, CONTROLLERS)
        if self.follows is not None and not isinstance(self.follows, str):
            raise TrialConfigError(f"vehicle {self.name!r} follows must be a vehicle name or "
                                   f"None, got {self.follows!r}")
        check_number(f"vehicle {self.name!r} behind_m", self.behind_m, error=TrialConfigError,
                     ge=0)
        check_number(f"vehicle {self.name!r} enter_s", self.enter_s, error=TrialConfigError,
                     ge=0)


def check_vehicles(vehicles: tuple[VehicleConfig, ...]) -> None:
    """Names unique, ``follows`` naming another vehicle of the trial, no one following itself."""
    if not vehicles:
        raise TrialConfigError("a trial needs at least one vehicle")
    names = [v.name for v in vehicles]
    if len(set(names)) != len(names):
        raise TrialConfigError(f"vehicle names must be unique, got {names}")
    if isinstance(vehicles[0], VehicleConfig) and vehicles[0].enter_s != 0:
        raise TrialConfigError(f"vehicle {vehicles[0].name!r} enter_s: the trial's first vehicle "
                               f"(the subject) enters at 0, got {vehicles[0].enter_s!r}")
    for v in vehicles:
        if not isinstance(v, VehicleConfig):
            raise TrialConfigError(f"vehicles must be VehicleConfig, got {v!r}")
        if v.follows is not None and (v.follows == v.name or v.follows not in names):
            raise TrialConfigError(f"vehicle {v.name!r} follows {v.follows!r}, which is not "
                                   f"another vehicle of the trial ({names})")


def spec_name(value: Any) -> str:
    """A JSON-friendly name of a perception or controller setting."""
    if isinstance(value, str):
        return value
    return f"{getattr(value, '__module__', '?')}:{getattr(value, '__qualname__', repr(value))}"


@dataclass(frozen=True)
class VehicleContext:
    """What a perceiver or controller factory may use to build its object.

    Attributes:
        name: the vehicle's name; ``follows``: the vehicle it follows (or ``None``).
        world: the loaded world (``worlds.types.World``: landmarks, plans, bounds).
        supervisor_config: the trial's strategy parameters.
        landmarks: remembered landmarks, id -> (x, y, radius) in m.
        camera: the vehicle's camera (``robots.camera.Camera``: ``intrinsics``, ``mount``),
            built when the perceiver uses one (else ``None``).
        leader_spec: the followed vehicle's ``RoverSpec`` (its size and colours), or ``None``.
        seed: the trial's seed (derive generators from it, e.g. ``default_rng([seed, 7])``).
        speed: the rovers' forward speed (m/s) in the scaled world (``TrialConfig.drive_speed``).
        optics: the vehicle camera's ``(intrinsics, mount)`` as it sits on the rover, also
            when no camera is built (the truth perceiver's region time-to-transit uses its
            image bands), or ``None``.
        calibration: the ``(intrinsics, mount)`` perception is told, the robot's calibration:
            ``optics`` unless the trial sets a calibration error
            (``TrialConfig.mount_yaw_error_deg``, ``focal_error_frac`` ...); ``None``:
            ``optics``. The built-in
            vision perceiver uses it, and so should a perceiver that works from the image
            geometry.
        vision_config: the built-in vision perceiver's estimator settings
            (``TrialConfig.vision``; ``None``: the defaults).
    """

    name: str
    follows: str | None
    world: World
    supervisor_config: SupervisorConfig
    landmarks: Mapping[str, tuple[float, float, float]]
    camera: Camera | None
    leader_spec: RoverSpec | None
    seed: int
    speed: float
    optics: tuple[Any, Any] | None = None
    calibration: tuple[Any, Any] | None = None
    vision_config: Any = None

    @property
    def remembered(self) -> dict[str, tuple[float, float]]:
        """Remembered landmark positions, id -> (x, y) in m."""
        return {k: (v[0], v[1]) for k, v in self.landmarks.items()}


def _factory(value: Any, what: str) -> Callable[[VehicleContext], Any]:
    if callable(value):
        return value
    try:
        return load_factory(value)
    except PluginError as exc:
        raise TrialConfigError(f"{what}: {exc}") from None


#: what a controller's switch event holds (``controllers.supervisor.Switch`` and the like)
SWITCH_FIELDS = ("t", "from_primitive", "to_primitive", "reason")


class _UserObject:
    """A user's perceiver or controller, guarded where it enters the trial.

    An exception raised in its code (a call, or reading an attribute such as a property)
    becomes a :class:`~trials.sim.plugins.PluginError` naming the vehicle and the object with
    the exception's message (one error line on the command line, not a loomlab bug); a
    callable attribute (``overlay`` ...) is guarded the same way when called. What it returns
    is checked by the subclasses.
    """

    def __init__(self, obj: Any, what: str) -> None:
        self._obj = obj
        self._what = what

    def __getattr__(self, name: str) -> Any:
        if name in ("_obj", "_what"):  # not set yet (a copy or an unpickling in progress)
            raise AttributeError(name)
        try:
            value = getattr(self._obj, name)
        except AttributeError:
            raise  # it has no such attribute: getattr(obj, name, default) falls back
        except Exception as exc:
            raise PluginError(f"{self._what}: reading its {name!r} raised "
                              f"{type(exc).__name__}: {exc}") from exc
        if callable(value):
            def guarded(*args: Any, _fn: Callable[..., Any] = value, **kwargs: Any) -> Any:
                return self._call(lambda: _fn(*args, **kwargs))
            return guarded
        return value

    def _call(self, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            raise PluginError(f"{self._what} raised {type(exc).__name__}: {exc}") from exc

    def _optional(self, name: str, default: Any) -> Any:
        """Attribute ``name`` of the user's object (``default`` when it has none), guarded."""
        try:
            return getattr(self._obj, name, default)
        except Exception as exc:
            raise PluginError(f"{self._what}: reading its {name!r} raised "
                              f"{type(exc).__name__}: {exc}") from exc

    def _wrong(self, what: str) -> PluginError:
        return PluginError(f"{self._what}: {what}")


def _shown(value: Any) -> str:
    """A short ``repr`` of a wrong value for an error line."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class UserPerceiver(_UserObject):
    """A user's :class:`~contract.protocols.Perceiver`, guarded (see :class:`_UserObject`):
    ``perceive`` must return a :class:`~contract.percept.Percept`."""

    @property
    def uses_camera(self) -> bool:
        return bool(self._optional("uses_camera", False))

    def perceive(self, observation: Any) -> Any:
        percept = self._call(self._obj.perceive, observation)
        if not isinstance(percept, Percept):
            raise self._wrong(f"perceive() returned {type(percept).__name__} "
                              f"{_shown(percept)}, not a contract.percept.Percept")
        return percept


class UserController(_UserObject):
    """A user's :class:`~contract.protocols.Controller`, guarded (see :class:`_UserObject`):
    the curvature must be a finite number, ``active`` (when present) a string and
    ``switches`` (when present) a sequence of events with ``t`` (a finite number),
    ``from_primitive``, ``to_primitive`` and ``reason`` (strings); each event is checked
    once, when it first appears."""

    def __init__(self, obj: Any, what: str) -> None:
        super().__init__(obj, what)
        self._checked = 0  # switch events checked so far

    def __call__(self, percept: Any) -> Any:
        u = self._call(self._obj, percept)
        return check_number(f"{self._what}: controller output (curvature, 1/m)", u,
                            error=PluginError)

    @property
    def active(self) -> str:
        mode = self._optional("active", "custom")
        if not isinstance(mode, str):
            raise self._wrong(f"its mode label 'active' must be a string, got "
                              f"{type(mode).__name__} {_shown(mode)}")
        return mode

    @property
    def switches(self) -> Sequence[Any]:
        events = self._optional("switches", ())
        if isinstance(events, str | bytes) or not isinstance(events, Sequence):
            raise self._wrong(f"its 'switches' must be a sequence of switch events, got "
                              f"{type(events).__name__} {_shown(events)}")
        for i in range(min(self._checked, len(events)), len(events)):
            self._check_switch(i, events[i])
        self._checked = len(events)
        return events

    def _check_switch(self, i: int, event: Any) -> None:
        where = f"switches[{i}] ({type(event).__name__} {_shown(event)})"
        for name in SWITCH_FIELDS:
            try:
                value = getattr(event, name)
            except AttributeError:
                raise self._wrong(f"{where} has no attribute {name!r}; a switch event has "
                                  f"{', '.join(SWITCH_FIELDS)}") from None
            except Exception as exc:
                raise self._wrong(f"{where}: reading {name!r} raised {type(exc).__name__}: "
                                  f"{exc}") from exc
            if name == "t":
                check_number(f"{self._what}: {where}.t", value, error=PluginError)
            elif not isinstance(value, str):
                raise self._wrong(f"{where}.{name} must be a string, got {_shown(value)}")


def _built(factory: Callable[[VehicleContext], Any], ctx: VehicleContext, what: str) -> Any:
    try:
        return factory(ctx)
    except Exception as exc:
        raise PluginError(f"{what} factory raised {type(exc).__name__}: {exc}") from exc


def uses_camera(perception: Any) -> bool | None:
    """Whether a perception setting needs camera frames (``None``: ask the built object)."""
    if perception in ("truth", "blind"):
        return False
    if perception == "vision":
        return True
    return None


def _region_truth(ctx: VehicleContext) -> Any:
    """Exact region time-to-transit for a world with solid obstacles (walls, boxes, meshes)
    when the camera's optics are known, else ``None``."""
    optics = ctx.optics or (None if ctx.camera is None else
                            (ctx.camera.intrinsics, ctx.camera.mount))
    if not getattr(ctx.world, "solids", ()) or optics is None:
        return None
    from trials.sim.region_truth import RegionTruth
    from worlds.geometry import WorldGeometry

    return RegionTruth(WorldGeometry(ctx.world), *optics)


def build_perceiver(perception: Any, ctx: VehicleContext) -> Perceiver:
    """The perceiver a vehicle's ``perception`` setting names."""
    if perception == "truth":
        return TruthPerceiver(ctx.remembered, regions=_region_truth(ctx))
    if perception == "blind":
        return BlindPerceiver(ctx.remembered)
    if perception == "vision":
        if ctx.camera is None:
            raise TrialConfigError(f"vehicle {ctx.name!r}: vision perception needs a camera")
        intr, mount = ctx.calibration or (ctx.camera.intrinsics, ctx.camera.mount)
        return VisionPerceiver.build(intr, mount, dict(ctx.landmarks), ctx.leader_spec,
                                     ctx.vision_config)
    what = f"vehicle {ctx.name!r} perception {spec_name(perception)}"
    obj = _built(_factory(perception, f"vehicle {ctx.name!r} perception"), ctx, what)
    if not (callable(getattr(obj, "perceive", None))):
        raise TrialConfigError(f"vehicle {ctx.name!r}: perception factory "
                               f"{spec_name(perception)} returned {obj!r}, which has no "
                               f"perceive(observation) method")
    return UserPerceiver(obj, what)


def plan_controller(world: Any) -> str:
    """The controller a world's plan names: ``"supervisor"`` unless its ``[plan]`` says
    ``controller = "tau-balancing"``."""
    return getattr(world, "controller", "supervisor")


def builtin_name(controller: Any, world: Any) -> str | None:
    """The built-in controller a vehicle's ``controller`` setting drives in ``world``
    (``"supervisor"`` or ``"tau-balancing"``, ``"plan"`` resolved), or ``None`` for a plug-in."""
    if not (isinstance(controller, str) and controller in CONTROLLERS):
        return None
    return plan_controller(world) if controller == "plan" else controller


def builtin_controller(name: str, world: Any, supervisor_config: Any, follows: bool
                       ) -> Controller:
    """A built-in controller: ``"tau-balancing"`` at the world's scale, or ``"supervisor"``
    with the world's plans (the leader plan when the vehicle ``follows`` one); ``"plan"``: the
    one the world's plan names."""
    if name == "plan":
        name = plan_controller(world)
    if name == "tau-balancing":
        return TauBalancing(TauBalancingConfig().at_scale(world.scale))
    why = world.no_supervisor_plan()
    if why is not None:
        raise TrialConfigError(f"controller 'supervisor': {why}; use --controller plan or "
                               "tau-balancing")
    return Supervisor(world.plan, world.leader_plan if follows else (), supervisor_config)


def build_controller(controller: Any, ctx: VehicleContext) -> Controller:
    """The controller a vehicle's ``controller`` setting names."""
    if controller in CONTROLLERS:
        return builtin_controller(controller, ctx.world, ctx.supervisor_config,
                                  ctx.follows is not None)
    what = f"vehicle {ctx.name!r} controller {spec_name(controller)}"
    obj = _built(_factory(controller, f"vehicle {ctx.name!r} controller"), ctx, what)
    if not callable(obj):
        raise TrialConfigError(f"vehicle {ctx.name!r}: controller factory "
                               f"{spec_name(controller)} returned {obj!r}, which is not "
                               f"callable as controller(percept) -> curvature")
    return UserController(obj, what)


@dataclass
class VehicleLog:
    """Per-tick samples of one vehicle.

    ``clearance`` is the footprint's clearance (m): the distance from the vehicle's position to
    the nearest obstacle surface, minus the radius of its own footprint
    (:meth:`trials.sim.task.CorridorTask.clearance`).
    """

    t: list[float] = field(default_factory=list)
    pose: list[tuple[float, float, float]] = field(default_factory=list)
    odom: list[tuple[float, float, float]] = field(default_factory=list)
    command: list[tuple[float, float]] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)


class Vehicle:
    """One vehicle while a trial runs: its rover, camera, perceiver, controller and log."""

    def __init__(self, config: VehicleConfig, index: int, rover: Rover | None,
                 camera: Camera | None, perceiver: Perceiver, controller: Controller,
                 noise: OdometryNoise, enter: Callable[[float], Rover] | None = None) -> None:
        self.config = config
        self.name = config.name
        self.index = index
        self.rover = rover  # None until the vehicle enters (VehicleConfig.enter_s)
        self.enter = enter  # enter(t) spawns its rover at its start pose at time t
        self.camera = camera
        self.perceiver = perceiver
        self.controller = controller
        self.noise = noise  # the odometry noise drawn for this trial
        self.follows: Vehicle | None = None  # set once every vehicle exists
        self.log = VehicleLog()
        self.percepts: list[Any] = []
        self.truth_percepts: list[Any] = []
        self.n_switches = 0
        self.u = 0.0
        self.arrived = False  # crossed the goal line
        self.finished = False  # and done its plan (trials.sim.task.plan_finish)
        self.prev_xy: tuple[float, float] | None = None

    @property
    def uses_camera(self) -> bool:
        return bool(getattr(self.perceiver, "uses_camera", False))

    @property
    def present(self) -> bool:
        """Whether the vehicle has entered the world (see ``VehicleConfig.enter_s``)."""
        return self.rover is not None
