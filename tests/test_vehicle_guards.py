"""A user's perceiver or controller where it enters a trial (trials.sim.vehicle), without
running one: each way of breaking the protocol is a PluginError or TrialConfigError naming
the vehicle, the plug-in and the reason; the built-in controllers a setting names; and the
checks of a VehicleConfig.

tests/test_vehicles.py checks the same errors end to end on the command line, one each.
"""

from __future__ import annotations

import copy
import math
import threading
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from controllers.supervisor import Supervisor, SupervisorConfig
from controllers.tau_balancing import TauBalancing, TauBalancingConfig
from trials.sim.plugins import PluginError
from trials.sim.vehicle import (
    TrialConfigError,
    UserController,
    UserPerceiver,
    VehicleConfig,
    build_controller,
    build_perceiver,
    builtin_controller,
    builtin_name,
)
from worlds.loader import load_world

WHAT = "vehicle 'a' controller my_mod:make"


class Event:
    """A switch event with the four fields a trial reads; ``**fields`` overrides them."""

    def __init__(self, **fields: Any) -> None:
        self.t, self.from_primitive, self.to_primitive, self.reason = 0.5, "a", "b", "why"
        for k, v in fields.items():
            setattr(self, k, v)


class Steer:
    """A controller with ``switches``; it steers straight."""

    def __init__(self, switches: Any = ()) -> None:
        self.switches = switches

    def __call__(self, percept: Any) -> float:
        return 0.0


def _switches_error(switches: Any) -> str:
    with pytest.raises(PluginError) as info:
        _ = UserController(Steer(switches), WHAT).switches
    text = str(info.value)
    assert text.startswith(f"{WHAT}: "), text
    return text


@pytest.mark.parametrize("u", [math.nan, math.inf, "0.1", True, None])
def test_a_curvature_that_is_not_a_finite_number_names_the_controller(u: Any) -> None:
    with pytest.raises(PluginError, match=f"^{WHAT}: controller output \\(curvature, 1/m\\) "
                                          f"must be a finite number"):
        UserController(lambda percept: u, WHAT)(None)


def test_a_numpy_curvature_is_taken_as_a_float() -> None:
    u = UserController(lambda percept: np.float32(0.25), WHAT)(None)
    assert u == 0.25 and type(u) is float


@pytest.mark.parametrize(("switches", "shown"), [
    (None, "got NoneType None"), (b"u_c", "got bytes b'u_c'"), ({Event()}, "got set"),
    (iter([Event()]), "got list_iterator")])
def test_switches_that_are_not_a_sequence_of_events_are_refused(switches: Any,
                                                                shown: str) -> None:
    text = _switches_error(switches)
    assert "'switches' must be a sequence of switch events" in text and shown in text, text


@pytest.mark.parametrize(("event", "reason"), [
    (Event(t="soon"), "switches[0] (Event <"),
    (Event(t="soon"), ".t must be a finite number, got 'soon'"),
    (Event(t=math.nan), ".t must be a finite number, got nan"),
    (Event(to_primitive=3), ".to_primitive must be a string, got 3"),
])
def test_a_switch_event_with_a_wrong_field_is_named(event: Event, reason: str) -> None:
    assert reason in _switches_error([event])


def test_a_switch_event_without_a_field_names_the_missing_one() -> None:
    for missing in ("t", "from_primitive", "to_primitive", "reason"):
        event = Event()
        delattr(event, missing)
        assert f"has no attribute {missing!r}" in _switches_error([event]), missing


def test_a_switch_event_whose_field_raises_is_named() -> None:
    class Lazy:
        t, from_primitive, to_primitive = 0.5, "a", "b"

        @property
        def reason(self) -> str:
            raise RuntimeError("not decided")

    text = _switches_error([Lazy()])
    assert "switches[0]" in text and "reading 'reason' raised RuntimeError: not decided" in text


def test_only_new_switch_events_are_checked_and_each_when_it_appears() -> None:
    events = [Event()]
    ctrl = UserController(Steer(events), WHAT)
    assert ctrl.switches == events
    events.append(Event(reason=None))
    with pytest.raises(PluginError, match=r"switches\[1\] .*\.reason must be a string"):
        _ = ctrl.switches


class Perceiver:
    uses_camera = False

    def perceive(self, observation: Any) -> Any:
        return observation

    def overlay(self, rgb: Any) -> Any:
        if rgb is None:
            raise ValueError("no image")
        return rgb


def test_a_missing_attribute_falls_back_and_a_method_is_guarded() -> None:
    """``getattr(wrapped, name, default)`` falls back for an attribute the user's object does
    not have (how a trial asks for optional methods); a method it has is called through, and
    its exception becomes a PluginError naming the plug-in."""
    p = UserPerceiver(Perceiver(), "vehicle 'a' perception my_mod:make")
    assert getattr(p, "overlay_later", None) is None and not hasattr(p, "reset")
    assert p.overlay("rgb") == "rgb"
    with pytest.raises(PluginError, match="^vehicle 'a' perception my_mod:make raised "
                                          "ValueError: no image$"):
        p.overlay(None)


def test_a_guarded_object_can_be_copied() -> None:
    """A copy (``copy.copy`` looks attributes up on an instance not yet initialised) is a
    guarded object of the same plug-in, not an endless recursion through ``__getattr__``
    (copied in a thread so that such a recursion fails the test rather than hanging it)."""
    copies: list[Any] = []
    worker = threading.Thread(target=lambda: copies.append(
        copy.copy(UserController(Steer([Event()]), WHAT))), daemon=True)
    worker.start()
    worker.join(timeout=5.0)
    assert copies, "copy.copy of a UserController did not return"
    (c,) = copies
    assert c(None) == 0.0 and len(c.switches) == 1


def test_a_perceiver_whose_uses_camera_raises_is_named() -> None:
    class Broken(Perceiver):
        @property
        def uses_camera(self) -> bool:
            raise KeyError("camera")

    with pytest.raises(PluginError, match="reading its 'uses_camera' raised KeyError"):
        _ = UserPerceiver(Broken(), "vehicle 'a' perception my_mod:make").uses_camera


CTX = SimpleNamespace(name="a", follows=None)


def test_a_factory_that_returns_the_wrong_object_is_refused_where_it_is_built() -> None:
    """A perception factory's object without ``perceive`` and a controller factory's object
    that cannot be called are refused naming the vehicle, the factory and the object."""
    def no_perceive(ctx: Any) -> Any:
        return object()

    def number(ctx: Any) -> Any:
        return 3

    with pytest.raises(TrialConfigError, match="vehicle 'a': perception factory .*no_perceive "
                                               "returned <object .*no perceive\\(observation\\)"):
        build_perceiver(no_perceive, CTX)
    with pytest.raises(TrialConfigError, match="vehicle 'a': controller factory .*number "
                                               "returned 3, which is not callable"):
        build_controller(number, CTX)


def test_a_spec_that_cannot_be_loaded_names_the_vehicle() -> None:
    with pytest.raises(TrialConfigError, match="^vehicle 'a' controller: loomlab_no_mod:make: "
                                               "no module named 'loomlab_no_mod'$"):
        build_controller("loomlab_no_mod:make", CTX)
    with pytest.raises(TrialConfigError, match="^vehicle 'a' perception: loomlab_no_mod:make"):
        build_perceiver("loomlab_no_mod:make", CTX)


@pytest.fixture(scope="module")
def worlds() -> dict[str, Any]:
    """A world whose plan runs the supervisor, one whose plan says tau balancing (its
    ``[plan] controller``), and the latter at scale 2."""
    return {"supervisor": load_world("bamberger-corridor"),
            "tau": load_world("wall-corridor"), "tau x2": load_world("wall-corridor", scale=2.0)}


def test_builtin_name_resolves_plan_by_the_world(worlds: dict[str, Any]) -> None:
    assert builtin_name("plan", worlds["supervisor"]) == "supervisor"
    assert builtin_name("plan", worlds["tau"]) == "tau-balancing"
    for name in ("supervisor", "tau-balancing"):
        assert builtin_name(name, worlds["tau"]) == builtin_name(name, worlds["supervisor"]) \
            == name
    for plugin in ("my_mod:make", "plan.py:make", TauBalancing):
        assert builtin_name(plugin, worlds["supervisor"]) is None


def test_builtin_controller_builds_what_the_world_says(worlds: dict[str, Any]) -> None:
    """``"plan"`` is tau balancing in a world whose plan says so, at the world's scale (its
    curvatures divided by the scale); the supervisor gets the leader plan only when the vehicle
    follows one."""
    cfg = SupervisorConfig()
    tau = builtin_controller("plan", worlds["tau x2"], cfg, False)
    assert isinstance(tau, TauBalancing)
    assert tau.config.max_curvature == pytest.approx(TauBalancingConfig().max_curvature / 2)
    assert tau.config.k_m == pytest.approx(TauBalancingConfig().k_m / 2)
    world = worlds["supervisor"]
    assert world.leader_plan
    alone = builtin_controller("plan", world, cfg, False)
    follower = builtin_controller("supervisor", world, cfg, True)
    assert isinstance(alone, Supervisor) and tuple(alone.leader_plan) == ()
    assert tuple(follower.leader_plan) == tuple(world.leader_plan)


@pytest.mark.parametrize("name", ["rover-1", "r_2", "A-b_3"])
def test_vehicle_names_take_letters_digits_dash_and_underscore(name: str) -> None:
    assert VehicleConfig(name, "truth").name == name


@pytest.mark.parametrize("name", ["", "a b", "a.b", "a/b", 3])
def test_other_vehicle_names_are_refused(name: Any) -> None:
    with pytest.raises(TrialConfigError, match="vehicle name must be letters"):
        VehicleConfig(name, "truth")


@pytest.mark.parametrize(("fields", "named"), [
    ({"follows": 3}, "'a' follows must be a vehicle name or None, got 3"),
    ({"behind_m": -0.5}, "'a' behind_m must be a finite number >= 0"),
    ({"behind_m": math.nan}, "'a' behind_m must be a finite number >= 0"),
    ({"enter_s": -1.0}, "'a' enter_s must be a finite number >= 0"),
    ({"enter_s": math.inf}, "'a' enter_s must be a finite number >= 0"),
])
def test_a_vehicle_setting_out_of_range_is_refused_by_name(fields: dict[str, Any],
                                                          named: str) -> None:
    with pytest.raises(TrialConfigError) as info:
        VehicleConfig("a", "truth", **fields)
    assert named in str(info.value)
