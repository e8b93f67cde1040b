"""The switching supervisor: the integrated strategy of the paper's Section 4.2 (docs/math.md).

The supervisor holds two plans of motion primitives over remembered features, as the world
file gives them: the default plan (no leader, e.g. ``u_c[pole] -> u_d[b,c] -> u_d[c,d] -> ...``)
and the leader plan (``u_f[leader] -> u_d[b,c] -> ...``). Each control tick it takes one
:class:`~contract.percept.Percept` and returns the curvature of the active primitive.
It reads percepts only: no poses, no simulator.

Rules, checked in this order every tick:

1. **Leader present** (at the head of a plan only): a leader exists when its percept is valid,
   it is ahead (``r_x > 0``) and within the intersubjective distance. Then the head of the
   leader plan (``u_f``) is active, else the head of the default plan.
2. **Collision course** (while following): if the straight-line prediction passes a
   remembered feature closer than ``safety_radius`` within ``horizon_s``, the supervisor
   switches to environment-cue control. Which primitive is a reading of the paper's "it
   switches to ``u_d`` or ``u_c`` when it is on a collision course" (``collision_target``):
   ``"next"`` (the default) takes the next primitive of the leader plan; ``"feature"`` takes
   the default plan's primitive of the feature on the collision course (the first one whose
   first feature it is, e.g. ``u_c[pole]``; the next of the leader plan when there is none)
   and goes on with the default plan after it, without going back to the leader while that
   primitive lasts.
3. **Nearest feature along x_f**: the next primitive becomes active when one of its new
   features is closer along ``x_f`` than the current primitive's reference (the leader's
   ``r_x`` for ``u_f``, the first feature for ``u_d``), comparing ``v |τ|``. This is the
   paper's "from ``u_f[leader]`` to ``u_d[b,c]`` when ``b`` is closer than the leader" and
   "from ``u_d[b,c]`` to ``u_d[c,d]`` when ``d`` is closer than ``b``".
   A circled feature stays abeam (``τ ≈ 0``), so that comparison would never end ``u_c``: the
   supervisor (an assumption of loomlab, not the paper's) leaves ``u_c[O]`` once ``O`` is
   abeam or behind (``|η_O| >= 90° - exit_angle_deg``) and the circle has turned the vehicle
   onto the next primitive: the direction ``ψ`` of the next chord (``u_d``, its second feature
   ahead) or the bearing of the next feature (``u_c``) is no more than ``exit_angle_deg``
   beyond the heading in the direction the circle still turns (``side·ψ <= exit_angle``), so
   circling on would only turn away from it.

While the active law's percepts are missing (a vision drop-out), the last command is held.
Every switch is logged (``logging``) and kept in :attr:`Supervisor.switches`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from contract.checks import check_number
from contract.percept import Percept
from controllers.laws import (
    Circling,
    DistanceMaintenance,
    Following,
    SteeringLaw,
    perceived_position,
)

log = logging.getLogger(__name__)


class PrimitiveLike(Protocol):
    """What the supervisor needs of a plan entry (``worlds.types.Primitive`` fits)."""

    law: str
    landmarks: tuple[str, ...]
    side: int


#: rule 2's readings: the leader plan's next primitive, or the feature's own primitive
COLLISION_TARGETS = ("next", "feature")


@dataclass(frozen=True)
class SupervisorConfig:
    """Parameters of the strategy and of the laws it builds (lengths in m at the world's scale).

    Attributes:
        following_gain: ``k`` of ``u_f`` (1/m).
        circling_radius: ``R`` of ``u_c`` (m).
        distance_offset: ``D`` of ``u_d`` (m).
        intersubjective_distance: a leader farther than this is ignored (m; 10 m for bats).
        safety_radius: collision course when a feature's predicted pass is closer (m).
        horizon_s: look-ahead of the collision check (s).
        exit_angle_deg: alignment that ends a circling primitive (degrees, see rule 3).
        collision_target: rule 2's primitive, ``"next"`` or ``"feature"`` (module docstring).
        length_scale: the world's scale ``s``: the laws' own gains, their scale-1 defaults
            (``u_c``'s ``k_eta`` in 1/m, ``u_d``'s ``k_psi`` in 1/m and ``k_e`` in 1/m²),
            are divided by ``s`` (``k_e`` by ``s²``), so a world at scale ``s`` is steered
            as the scale-1 world is (the fields above are given at the world's scale).
    """

    following_gain: float = 1.0
    circling_radius: float = 2.0
    distance_offset: float = 1.0
    intersubjective_distance: float = 10.0
    safety_radius: float = 0.5
    horizon_s: float = 1.5
    exit_angle_deg: float = 20.0
    collision_target: str = "next"
    length_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("following_gain", "circling_radius", "distance_offset",
                     "intersubjective_distance", "safety_radius", "horizon_s",
                     "exit_angle_deg", "length_scale"):
            check_number(f"SupervisorConfig.{name}", getattr(self, name), gt=0)
        if self.collision_target not in COLLISION_TARGETS:
            raise ValueError(f"SupervisorConfig.collision_target must be one of "
                             f"{', '.join(map(repr, COLLISION_TARGETS))}, got "
                             f"{self.collision_target!r}")


@dataclass(frozen=True)
class Switch:
    """One change of the active primitive."""

    t: float
    from_primitive: str
    to_primitive: str
    reason: str


def _label(p: PrimitiveLike) -> str:
    return f"{p.law}[{','.join(p.landmarks)}]"


@dataclass
class _Stage:
    plan: str  # "default" or "leader"
    index: int


@dataclass
class Supervisor:
    """Runs a plan of primitives on percepts (see the module docstring).

    Args:
        plan: the default plan (at least one primitive).
        leader_plan: the plan with a leader; empty disables following.
        config: strategy parameters.
    """

    plan: Sequence[PrimitiveLike]
    leader_plan: Sequence[PrimitiveLike] = ()
    config: SupervisorConfig = field(default_factory=SupervisorConfig)
    switches: list[Switch] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        if not self.plan:
            raise ValueError("Supervisor plan is empty: give at least one primitive")
        for name, plan in (("plan", self.plan), ("leader_plan", self.leader_plan)):
            for i, p in enumerate(plan):
                if p.law not in ("u_c", "u_d", "u_f"):
                    raise ValueError(f"{name}[{i}] has unknown law {p.law!r}")
                if p.law == "u_f" and (name == "plan" or i != 0):
                    raise ValueError(f"{name}[{i}]: u_f may only head the leader plan")
        if self.leader_plan and self.leader_plan[0].law != "u_f":
            raise ValueError("leader_plan must start with u_f[leader]")
        self._plans = {"default": list(self.plan), "leader": list(self.leader_plan)}
        self._laws = {key: [self._make_law(p) for p in plan] for key, plan in self._plans.items()}
        self._stage = _Stage("default", 0)
        self._last_u = 0.0
        self._started = False
        # the default-plan primitive a collision course led to (rule 2, "feature"): rule 1
        # does not hand it back to the leader
        self._avoiding: _Stage | None = None

    # -- public -----------------------------------------------------------------------------

    @property
    def active(self) -> str:
        """The active primitive, e.g. ``"u_d[b,c]"``."""
        return _label(self._current())

    @property
    def law(self) -> SteeringLaw:
        """The active law object."""
        return self._laws[self._stage.plan][self._stage.index]

    def __call__(self, percept: Percept) -> float:
        """Curvature (1/m) for this tick; updates the active primitive first."""
        self._update(percept)
        law = self.law
        if law.ready(percept):
            self._last_u = law(percept)
        return self._last_u

    # -- rules ------------------------------------------------------------------------------

    def _make_law(self, p: PrimitiveLike) -> SteeringLaw:
        c = self.config
        if p.law == "u_f":
            return Following(k=c.following_gain)
        s = c.length_scale
        if p.law == "u_c":
            return Circling(p.landmarks[0], side=p.side, radius=c.circling_radius,
                            k_eta=1.0 / s)
        return DistanceMaintenance(p.landmarks[0], p.landmarks[1], side=p.side,
                                   offset=c.distance_offset, k_psi=1.5 / s, k_e=0.5 / s**2)

    def _current(self) -> PrimitiveLike:
        return self._plans[self._stage.plan][self._stage.index]

    def _switch(self, t: float, stage: _Stage, reason: str) -> None:
        before = self.active
        self._stage = stage
        self._avoiding = None
        event = Switch(t, before, self.active, reason)
        self.switches.append(event)
        log.info("t=%.3f s: %s -> %s (%s)", t, event.from_primitive, event.to_primitive, reason)

    def leader_present(self, percept: Percept) -> bool:
        """A valid leader ahead (``r_x > 0``) within the intersubjective distance."""
        leader = percept.leader
        return (leader is not None and leader.valid and leader.r_x > 0.0
                and leader.range <= self.config.intersubjective_distance)

    def _distance_along(self, percept: Percept, landmark_id: str) -> float | None:
        lm = percept.landmark(landmark_id)
        return None if lm is None else abs(percept.speed * lm.time_to_transit)

    def _reference_distance(self, percept: Percept, p: PrimitiveLike) -> float | None:
        if p.law == "u_f":
            leader = percept.leader
            return leader.r_x if leader is not None and leader.valid else None
        return self._distance_along(percept, p.landmarks[0])

    def collision_course(self, percept: Percept) -> str | None:
        """The id of a remembered feature on a collision course, or ``None``."""
        reach = percept.speed * self.config.horizon_s
        for lm in percept.landmarks.values():
            if not lm.valid:
                continue
            pos = perceived_position(lm, percept.speed)
            if pos is None:
                continue
            a, c = pos
            if 0.0 < a <= reach and abs(c) < self.config.safety_radius:
                return lm.id
        return None

    def _update(self, percept: Percept) -> None:
        t = percept.t
        stage = self._stage
        has_leader_plan = bool(self._plans["leader"])
        # 1. leader present, at the head of a plan
        if stage.index == 0 and has_leader_plan and self._avoiding != stage:
            present = self.leader_present(percept)
            if present and stage.plan == "default":
                self._switch(t, _Stage("leader", 0), "leader ahead within "
                             f"{self.config.intersubjective_distance:g} m")
            elif not present and stage.plan == "leader" and self._started:
                self._switch(t, _Stage("default", 0), "no leader ahead")
        self._started = True
        stage = self._stage
        plan = self._plans[stage.plan]
        current = plan[stage.index]
        # 2. collision course while following
        if current.law == "u_f" and stage.index + 1 < len(plan):
            hit = self.collision_course(percept)
            if hit is not None:
                target = self._feature_stage(hit)
                self._switch(t, target or _Stage(stage.plan, stage.index + 1),
                             f"collision course with {hit}")
                self._avoiding = target
                return
        # 3. nearest feature along x_f (or alignment, to leave a circle)
        if stage.index + 1 < len(plan):
            nxt = plan[stage.index + 1]
            reason = (self._circle_done(percept, current, stage.plan, stage.index + 1)
                      if current.law == "u_c" else self._nearer(percept, current, nxt))
            if reason is not None:
                self._switch(t, _Stage(stage.plan, stage.index + 1), reason)

    def _feature_stage(self, feature: str) -> _Stage | None:
        """Rule 2's ``"feature"`` target: the default plan's first primitive whose first
        feature is ``feature`` (None with ``"next"``, or when the plan has none)."""
        if self.config.collision_target != "feature":
            return None
        for i, p in enumerate(self._plans["default"]):
            if p.landmarks[0] == feature:
                return _Stage("default", i)
        return None

    def _nearer(self, percept: Percept, current: PrimitiveLike, nxt: PrimitiveLike
                ) -> str | None:
        ref = self._reference_distance(percept, current)
        new_ids = [i for i in nxt.landmarks if i not in current.landmarks]
        dists = [(d, i) for i in new_ids if (d := self._distance_along(percept, i)) is not None]
        if ref is None or not dists:
            return None
        d, i = min(dists)
        if d >= ref:
            return None
        ref_name = "leader" if current.law == "u_f" else current.landmarks[0]
        return f"{i} closer than {ref_name} along x_f ({d:.2f} m < {ref:.2f} m)"

    def _circle_done(self, percept: Percept, current: PrimitiveLike, plan: str, index: int
                     ) -> str | None:
        circled = percept.landmark(current.landmarks[0])
        limit = math.radians(self.config.exit_angle_deg)
        if circled is None or abs(circled.bearing) < math.pi / 2 - limit:
            return None  # not abeam yet
        law = self._laws[plan][index]
        if isinstance(law, DistanceMaintenance):
            chord = law.chord(percept)
            far_end = percept.landmark(law.landmarks[-1])
            ahead = far_end is not None and far_end.time_to_transit > 0
            if chord is None or not ahead or current.side * chord[0] > limit:
                return None
            return (f"{current.landmarks[0]} passed and chord {','.join(law.landmarks)} "
                    f"at {math.degrees(chord[0]):+.1f} deg from heading")
        target = percept.landmark(law.landmarks[0])
        if (target is None or target.time_to_transit <= 0
                or current.side * target.bearing > limit):
            return None
        return f"{current.landmarks[0]} passed and {target.id} ahead"
