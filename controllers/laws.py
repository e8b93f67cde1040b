"""Steering laws: a :class:`~contract.percept.Percept` in, a curvature ``u`` (1/m) out.

Every law is a callable object, ``u = law(percept)``, with its gains as validated constructor
arguments. ``law.ready(percept)`` tells whether the percept holds what the law needs; when it
does not (missing or invalid landmark or leader, zero speed) ``law(percept)`` returns ``0.0``
(fly straight) — the supervisor decides what to do about it.

Laws read perceived quantities only (bearings, time-to-transit, loom, the leader's relative
heading, the vehicle's own speed and yaw rate), never positions.

- :class:`Following`: ``u_f = -k sin α`` (the paper's eq. 6, Theorem 2).
- :class:`ClassicalPursuit`, :class:`ConstantBearing`, :class:`MotionCamouflage`: the pursuit
  baselines of Section 3.4 in the feedback forms of docs/math.md (after Wei, Justh and
  Krishnaprasad 2009).
- :class:`DistanceMaintenance` (``u_d``) and :class:`Circling` (``u_c``): **reconstructions**.
  The paper takes them from earlier work whose formulas are not given; these are the forms of
  loomlab's docs/math.md, built only from time-to-transit.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

from contract.angles import wrap_angle
from contract.checks import check_number
from contract.percept import LandmarkPercept, LeaderPercept, Percept

#: Bearings within this margin (rad) of abeam are not used to compute ``a tan η``.
ABEAM_MARGIN = 0.1


def _positive(name: str, value: float) -> float:
    return check_number(name, value, gt=0)


def _side(value: int) -> int:
    if value not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {value!r}")
    return int(value)


def perceived_position(lm: LandmarkPercept, speed: float) -> tuple[float, float] | None:
    """Body coordinates ``(a, c)`` of a landmark from its percept (docs/math.md, u_d):
    ``a = v τ``; ``c`` is the measured lateral distance where given, else ``a tan η`` for a
    landmark ahead and not near abeam. ``None`` when neither applies."""
    a = speed * lm.time_to_transit
    if lm.lateral is not None:
        return a, lm.lateral
    if abs(lm.bearing) < math.pi / 2 - ABEAM_MARGIN and lm.time_to_transit > 0.0:
        return a, a * math.tan(lm.bearing)
    return None


class SteeringLaw(ABC):
    """A percept in, a curvature out (see the module docstring)."""

    #: landmark ids the law needs (empty for leader-based laws)
    landmarks: tuple[str, ...] = ()

    @abstractmethod
    def ready(self, percept: Percept) -> bool:
        """True when ``percept`` holds everything the law needs."""

    @abstractmethod
    def _curvature(self, percept: Percept) -> float: ...

    def __call__(self, percept: Percept) -> float:
        """Curvature ``u`` (1/m, positive left); ``0.0`` when not :meth:`ready`."""
        if not self.ready(percept):
            return 0.0
        return float(self._curvature(percept))


class _LeaderLaw(SteeringLaw):
    needs_speed = False

    def ready(self, percept: Percept) -> bool:
        leader = percept.leader
        if leader is None or not leader.valid:
            return False
        return percept.speed > 0.0 or not self.needs_speed

    @staticmethod
    def _leader(percept: Percept) -> LeaderPercept:
        assert percept.leader is not None
        return percept.leader


class Following(_LeaderLaw):
    """``u_f = k x_l · y_f = -k sin α`` (eq. 6). With a straight-flying leader ahead and equal
    speeds, ``V = 1 - x_l · x_f`` decreases (``V' = -k (x_l·y_f)^2``) and ``α -> 0``."""

    def __init__(self, k: float = 1.0) -> None:
        self.k = _positive("k", k)

    def _curvature(self, percept: Percept) -> float:
        return -self.k * math.sin(self._leader(percept).alpha)


class ClassicalPursuit(_LeaderLaw):
    """Classical pursuit: ``u = (β' + μ r̂·y_f) / v`` drives the heading-to-baseline angle to 0.
    ``β'`` (line-of-sight rate) is the leader's body bearing rate plus the own yaw rate."""

    needs_speed = True

    def __init__(self, mu: float = 1.0) -> None:
        self.mu = _positive("mu", mu)

    def _curvature(self, percept: Percept) -> float:
        leader = self._leader(percept)
        los_rate = leader.bearing_rate + percept.yaw_rate
        return (los_rate + self.mu * math.sin(leader.bearing)) / percept.speed


class ConstantBearing(_LeaderLaw):
    """Constant bearing: ``u = (β' + μ sin(β - θ_f - φ)) / v`` drives the heading-to-baseline
    angle (the leader's body bearing ``β - θ_f``) to ``φ``."""

    needs_speed = True

    def __init__(self, phi: float = math.radians(30.0), mu: float = 1.0) -> None:
        self.phi = check_number("phi", phi, gt=-math.pi / 2, lt=math.pi / 2)
        self.mu = _positive("mu", mu)

    def _curvature(self, percept: Percept) -> float:
        leader = self._leader(percept)
        los_rate = leader.bearing_rate + percept.yaw_rate
        return (los_rate + self.mu * math.sin(leader.bearing - self.phi)) / percept.speed


class MotionCamouflage(_LeaderLaw):
    """Motion camouflage (CATD) as proportional navigation: ``u = μ β' / v`` with ``μ > 1``
    drives the line-of-sight rate ``β'`` to 0 (constant baseline direction)."""

    needs_speed = True

    def __init__(self, mu: float = 5.0) -> None:
        self.mu = check_number("mu", mu, gt=1)

    def _curvature(self, percept: Percept) -> float:
        leader = self._leader(percept)
        return self.mu * (leader.bearing_rate + percept.yaw_rate) / percept.speed


class DistanceMaintenance(SteeringLaw):
    """``u_d[O1, O2]`` — a **reconstruction** (docs/math.md), not the paper's own formula.

    Keeps a lateral offset ``D`` from the chord through two remembered landmarks on side
    ``side`` (+1 left, -1 right), flying parallel to it. From the percepts,
    ``p_i = (a_i, c_i) = (v τ_i, c_i)`` (see :func:`perceived_position`), the chord direction
    ``ψ = atan2(c_2 - c_1, a_2 - a_1)`` and the signed distance to the chord line
    ``e = (a_2 c_1 - a_1 c_2) / |p_2 - p_1|`` (positive: line on the left) give

        u_d = k_psi sin ψ + k_e (e - side·D).

    Linearised in arc length the offset error obeys ``e'' + k_psi e' + k_e e = 0``, so the
    defaults (``k_psi = 1.5`` 1/m, ``k_e = 0.5`` 1/m²) are slightly over-damped at any speed.
    """

    def __init__(self, first: str, second: str, side: int, offset: float = 1.0,
                 k_psi: float = 1.5, k_e: float = 0.5) -> None:
        if first == second:
            raise ValueError(
                f"DistanceMaintenance needs two different landmarks, got {first!r} twice")
        self.landmarks = (first, second)
        self.side = _side(side)
        self.offset = _positive("offset", offset)
        self.k_psi = _positive("k_psi", k_psi)
        self.k_e = _positive("k_e", k_e)

    def _points(self, percept: Percept) -> tuple[tuple[float, float], tuple[float, float]] | None:
        lm1, lm2 = (percept.landmark(i) for i in self.landmarks)
        if lm1 is None or lm2 is None or percept.speed <= 0.0:
            return None
        p1 = perceived_position(lm1, percept.speed)
        p2 = perceived_position(lm2, percept.speed)
        if p1 is None or p2 is None or math.dist(p1, p2) < 1e-9:
            return None
        return p1, p2

    def ready(self, percept: Percept) -> bool:
        return self._points(percept) is not None

    def chord(self, percept: Percept) -> tuple[float, float] | None:
        """``(ψ, e)``: the chord's direction in the body frame and the signed distance to it."""
        points = self._points(percept)
        if points is None:
            return None
        (a1, c1), (a2, c2) = points
        psi = math.atan2(c2 - c1, a2 - a1)
        e = (a2 * c1 - a1 * c2) / math.hypot(a2 - a1, c2 - c1)
        return psi, e

    def _curvature(self, percept: Percept) -> float:
        chord = self.chord(percept)
        assert chord is not None
        psi, e = chord
        return self.k_psi * math.sin(psi) + self.k_e * (e - self.side * self.offset)


class Circling(SteeringLaw):
    """``u_c[O]`` — a **reconstruction** (docs/math.md), not the paper's own formula.

    Keeps landmark ``O`` abeam on side ``side`` (+1 left, -1 right) at radius ``R``:

        u_c = side/R + k_eta wrap(η - side·π/2) + k_rho side (1/R - 1/ρ),

    with the range ``ρ = hypot(v τ, c)`` when the lateral distance ``c`` is perceived (side
    camera), else ``ρ = v τ / cos η`` for a landmark ahead. Near abeam
    ``η - side·π/2 ≈ -side v τ / ρ``: the middle term is time-to-transit feedback. Linearised in
    arc length, the errors obey ``ε'' + k_eta ε' + (1 + k_rho) ε / R² = 0``; the defaults
    (``k_eta = 1`` 1/m, ``k_rho = 1``) are well damped for ``R`` of 1 to 3 m. For other radii
    choose ``k_eta ≈ 1.4 sqrt(1 + k_rho) / R``.
    """

    def __init__(self, landmark: str, side: int, radius: float = 2.0, k_eta: float = 1.0,
                 k_rho: float = 1.0) -> None:
        self.landmarks = (landmark,)
        self.side = _side(side)
        self.radius = _positive("radius", radius)
        self.k_eta = _positive("k_eta", k_eta)
        self.k_rho = _positive("k_rho", k_rho)

    def perceived_range(self, percept: Percept) -> float | None:
        """Range ``ρ`` to the landmark from its percept, or ``None``."""
        lm = percept.landmark(self.landmarks[0])
        if lm is None or percept.speed <= 0.0:
            return None
        a = percept.speed * lm.time_to_transit
        if lm.lateral is not None:
            rho = math.hypot(a, lm.lateral)
        elif abs(lm.bearing) < math.pi / 2 - ABEAM_MARGIN and a > 0.0:
            rho = a / math.cos(lm.bearing)
        else:
            return None
        return rho if rho > 1e-9 else None

    def ready(self, percept: Percept) -> bool:
        return self.perceived_range(percept) is not None

    def _curvature(self, percept: Percept) -> float:
        rho = self.perceived_range(percept)
        lm = percept.landmark(self.landmarks[0])
        assert rho is not None and lm is not None
        eps = wrap_angle(lm.bearing - self.side * math.pi / 2)
        return (self.side / self.radius + self.k_eta * eps
                + self.k_rho * self.side * (1.0 / self.radius - 1.0 / rho))
