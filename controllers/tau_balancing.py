"""Tau balancing: steering down a corridor by the region time-to-transit of five image bands.

**A reconstruction** of the steering law of Vision_based_Navigation_TTT (ICRA 2022), from its
description, not its code's every branch (docs/math.md, "Tau balancing (reconstruction)"). It
reads only the percept's :attr:`~contract.percept.Percept.regions`:

- **Balancing.** ``u = k_m (τ_l - τ_r) + k_e (τ_el - τ_er)`` (1/m). A wall nearer on the left
  makes the left bands' ``τ`` smaller, so ``u < 0`` turns right, away from it; the same holds
  for the heading (turning toward a wall shortens its ``τ``). A pair contributes only when both
  its bands are valid; each ``τ`` is first clipped to ``[0, tau_cap_s]`` (a band looking far
  down the corridor has an unbounded ``τ``).
- **Turn** (corner or obstacle). When the centre band's ``τ`` has been valid and below
  ``turn_tau_s`` for ``turn_ticks`` consecutive ticks (one noisy frame does not turn), the
  controller turns toward the side with the larger ``τ`` (its extreme band,
  or its middle band when the extreme one is invalid; a side with neither valid counts as open)
  on an arc: ``u = σ turn_curvature``. The side ``σ`` is kept until the centre's ``τ`` is above
  ``release_tau_s`` or the centre band is invalid (nothing near ahead). A turn that starts
  within ``turn_memory_s`` of the previous turn's last tick takes that turn's side: a corner
  does not change sides in a metre, while close to its walls the fast flow drops bands out
  and a side without valid bands would be taken for open. Balancing is left out
  of the turn: at a corner the open side's bands look far down the new leg, and their large
  ``τ`` would tighten the arc onto the inner corner.
- **Nothing to balance** (no valid pair, no turn): the last command is held for ``hold_s``,
  then the vehicle drives straight (``u = 0``), the mode ``hold``.

``u`` is clipped to ``±max_curvature``. Every mode change is kept in :attr:`TauBalancing.switches`
with its time and reason, like the supervisor's switches.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

from contract.checks import check_int, check_number
from contract.percept import Percept

log = logging.getLogger(__name__)

BALANCING, HOLD, TURN_LEFT, TURN_RIGHT = "tau_balancing", "hold", "turn[left]", "turn[right]"


@dataclass(frozen=True)
class TauBalancingConfig:
    """Gains and thresholds (curvatures in 1/m, times in s; module docstring).

    ``k_m`` and ``k_e`` are the reference system's gains for its 1 m/s rover (``k_m = 0.1``,
    ``k_e = 0.2``); at speed ``v`` the bands' ``τ`` differences scale as ``1/v``
    (docs/math.md). The turn starts ``1.5`` s before the wall ahead, on an arc of radius
    0.75 m (half the width of a 1.5 m corridor, at 1 m/s: the vehicle on the centre line
    reaches the new leg's centre line).
    """

    k_m: float = 0.1
    k_e: float = 0.2
    turn_tau_s: float = 1.5
    release_tau_s: float = 3.0
    turn_curvature: float = 1.33
    max_curvature: float = 2.5
    tau_cap_s: float = 8.0
    hold_s: float = 0.5
    turn_ticks: int = 3
    turn_memory_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("k_m", "k_e"):
            check_number(f"tau balancing {name}", getattr(self, name), ge=0)
        for name in ("turn_tau_s", "turn_curvature", "max_curvature", "tau_cap_s"):
            check_number(f"tau balancing {name}", getattr(self, name), gt=0)
        check_number("tau balancing hold_s", self.hold_s, ge=0)
        check_number("tau balancing turn_memory_s", self.turn_memory_s, ge=0)
        check_int("tau balancing turn_ticks", self.turn_ticks, ge=1)
        check_number("tau balancing release_tau_s", self.release_tau_s, ge=self.turn_tau_s)

    def at_scale(self, s: float) -> TauBalancingConfig:
        """The same law for a world at scale ``s``: curvatures and gains (1/m) divided by
        ``s``; times unchanged."""
        check_number("scale", s, gt=0)
        return replace(self, k_m=self.k_m / s, k_e=self.k_e / s,
                       turn_curvature=self.turn_curvature / s,
                       max_curvature=self.max_curvature / s)


@dataclass(frozen=True)
class ModeSwitch:
    """One change of the controller's mode (the fields of a supervisor switch)."""

    t: float
    from_primitive: str
    to_primitive: str
    reason: str


@dataclass
class TauBalancing:
    """The tau-balancing controller (module docstring): ``controller(percept) -> u``."""

    config: TauBalancingConfig = field(default_factory=TauBalancingConfig)
    active: str = BALANCING
    switches: list[ModeSwitch] = field(default_factory=list)
    _u: float = 0.0
    _t_last_steer: float | None = None
    _near_ticks: int = 0
    _last_turn: tuple[float, str] | None = None  # (time of its last tick, its mode)

    def _tau(self, percept: Percept, name: str) -> float | None:
        region = percept.region(name)
        if region is None:
            return None
        return min(max(region.time_to_transit, 0.0), self.config.tau_cap_s)

    def balance(self, percept: Percept) -> float | None:
        """``k_m (τ_l - τ_r) + k_e (τ_el - τ_er)`` over the valid pairs, ``None`` when no pair
        is valid."""
        cfg = self.config
        terms = []
        for gain, left, right in ((cfg.k_m, "left", "right"),
                                  (cfg.k_e, "extreme_left", "extreme_right")):
            tl, tr = self._tau(percept, left), self._tau(percept, right)
            if tl is not None and tr is not None:
                terms.append(gain * (tl - tr))
        return sum(terms) if terms else None

    def open_side(self, percept: Percept) -> int:
        """+1 when the left looks farther (larger ``τ``) than the right, else -1."""
        sides = []
        for outer, inner in (("extreme_left", "left"), ("extreme_right", "right")):
            tau = self._tau(percept, outer)
            if tau is None:
                tau = self._tau(percept, inner)
            sides.append(math.inf if tau is None else tau)
        return 1 if sides[0] >= sides[1] else -1

    def _switch(self, t: float, mode: str, reason: str) -> None:
        if mode != self.active:
            self.switches.append(ModeSwitch(t, self.active, mode, reason))
            log.info("t=%.2f s: %s -> %s (%s)", t, self.active, mode, reason)
            self.active = mode

    def __call__(self, percept: Percept) -> float:
        cfg = self.config
        t = percept.t
        u_bal = self.balance(percept)
        centre = self._tau(percept, "centre")
        turning = self.active in (TURN_LEFT, TURN_RIGHT)
        self._near_ticks = self._near_ticks + 1 if (
            centre is not None and centre < cfg.turn_tau_s) else 0
        if turning and (centre is None or centre > cfg.release_tau_s):
            turning = False
        elif not turning and self._near_ticks >= cfg.turn_ticks:
            last = self._last_turn
            if last is not None and t - last[0] <= cfg.turn_memory_s:
                mode, why = last[1], "the previous turn's side"
            else:
                mode = TURN_LEFT if self.open_side(percept) > 0 else TURN_RIGHT
                why = "the side with the larger tau"
            self._switch(t, mode, f"centre tau {centre:.2f} s < {cfg.turn_tau_s:g} s; {why}")
            turning = True
        if turning:
            self._last_turn = (t, self.active)
            sigma = 1.0 if self.active == TURN_LEFT else -1.0
            u = sigma * cfg.turn_curvature
        elif u_bal is not None:
            self._switch(t, BALANCING, "left and right bands valid")
            u = u_bal
        else:
            held = self._t_last_steer is not None and t - self._t_last_steer <= cfg.hold_s
            self._switch(t, HOLD, "no valid pair of bands")
            u = self._u if held else 0.0
            self._u = u
            return u
        self._u = max(-cfg.max_curvature, min(cfg.max_curvature, u))
        self._t_last_steer = t
        return self._u
