"""The replay report: replayed percepts and commands against the recorded ones, field by field.

:class:`ReplayReport` holds, per field, the largest absolute difference and the number of
values that differ by more than the tolerance (:data:`TOLERANCE`); :meth:`ReplayReport.text`
is the table ``loomlab replay --check`` prints.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

from contract.percept import Percept

log = logging.getLogger(__name__)

#: default tolerance of "identical" (absolute, in each field's unit)
TOLERANCE = 1e-9


@dataclass
class FieldDiff:
    """How one field of the replay compares with the recording.

    ``max_abs`` is the largest absolute difference of a numeric field (``None`` for flags and
    strings); ``differ`` counts values that differ by more than the tolerance (or at all, for
    flags, strings and presence); ``compared`` counts the values compared."""

    name: str
    max_abs: float | None = None
    differ: int = 0
    compared: int = 0
    #: the largest absolute difference where both percepts are valid (placeholders such as
    #: ``τ = 1e6`` of an invalid percept left out)
    max_abs_valid: float | None = None

    def add_number(self, a: float | None, b: float | None, tol: float,
                   both_valid: bool = True) -> None:
        self.compared += 1
        if a is None or b is None:
            if (a is None) != (b is None):
                self.differ += 1
            return
        d = abs(float(a) - float(b))
        self.max_abs = d if self.max_abs is None else max(self.max_abs, d)
        if both_valid:
            self.max_abs_valid = d if self.max_abs_valid is None else max(self.max_abs_valid, d)
        if not d <= tol:
            self.differ += 1

    def add_exact(self, a: Any, b: Any) -> None:
        self.compared += 1
        if a != b:
            self.differ += 1


_LM_NUMBERS = ("bearing", "time_to_transit", "loom", "lateral", "support")
_LM_EXACT = ("valid", "reason")
_LEADER_NUMBERS = ("alpha", "r_x", "r_y", "virtual_loom", "bearing", "bearing_rate")
_LEADER_EXACT = ("valid", "virtual_loom_valid", "reason")


@dataclass
class ReplayReport:
    """Replayed against recorded percepts and commands for one vehicle.

    Attributes:
        vehicle: the vehicle.
        frames: frames replayed.
        recorded_perception: how the recorded percepts were made (``truth``/``vision``...).
        fields: ``name -> FieldDiff``, e.g. ``"landmarks.time_to_transit"``,
            ``"leader.alpha"``, ``"command.cmd_u"``, ``"command.mode"``.
        per_landmark: ``id -> {field -> FieldDiff}``.
        tolerance: the absolute tolerance used.
    """

    vehicle: str
    recorded_perception: str = ""
    frames: int = 0
    fields: dict[str, FieldDiff] = field(default_factory=dict)
    per_landmark: dict[str, dict[str, FieldDiff]] = field(default_factory=dict)
    tolerance: float = TOLERANCE

    def _f(self, name: str) -> FieldDiff:
        if name not in self.fields:
            self.fields[name] = FieldDiff(name)
        return self.fields[name]

    def compare_percepts(self, recorded: Percept, replayed: Percept) -> None:
        """Add one frame's percepts to the comparison."""
        tol = self.tolerance
        self.frames += 1
        self._f("t").add_number(recorded.t, replayed.t, tol)
        self._f("speed").add_number(recorded.speed, replayed.speed, tol)
        self._f("yaw_rate").add_number(recorded.yaw_rate, replayed.yaw_rate, tol)
        for lid in sorted(set(recorded.landmarks) | set(replayed.landmarks)):
            a, b = recorded.landmarks.get(lid), replayed.landmarks.get(lid)
            per = self.per_landmark.setdefault(lid, {})
            for fd in (self._f("landmarks.presence"),
                       per.setdefault("presence", FieldDiff(f"{lid}.presence"))):
                fd.add_exact(a is None, b is None)
            if a is None or b is None:
                continue
            ok = a.valid and b.valid
            for name in _LM_NUMBERS:
                for fd in (self._f(f"landmarks.{name}"),
                           per.setdefault(name, FieldDiff(f"{lid}.{name}"))):
                    fd.add_number(getattr(a, name), getattr(b, name), tol, ok)
            for name in _LM_EXACT:
                for fd in (self._f(f"landmarks.{name}"),
                           per.setdefault(name, FieldDiff(f"{lid}.{name}"))):
                    fd.add_exact(getattr(a, name), getattr(b, name))
        for name in sorted(set(recorded.regions) | set(replayed.regions)):
            ra, rb = recorded.regions.get(name), replayed.regions.get(name)
            self._f("regions.presence").add_exact(ra is None, rb is None)
            if ra is None or rb is None:
                continue
            self._f("regions.time_to_transit").add_number(
                ra.time_to_transit, rb.time_to_transit, tol, ra.valid and rb.valid)
            self._f("regions.support").add_number(ra.support, rb.support, tol)
            self._f("regions.valid").add_exact(ra.valid, rb.valid)
        la, lb = recorded.leader, replayed.leader
        self._f("leader.presence").add_exact(la is None, lb is None)
        if la is not None and lb is not None:
            ok = la.valid and lb.valid
            for name in _LEADER_NUMBERS:
                self._f(f"leader.{name}").add_number(getattr(la, name), getattr(lb, name), tol,
                                                     ok)
            for name in _LEADER_EXACT:
                self._f(f"leader.{name}").add_exact(getattr(la, name), getattr(lb, name))

    def compare_command(self, recorded_u: float | None, replayed_u: float,
                        recorded_mode: str | None, replayed_mode: str) -> None:
        """Add one tick's command (curvature, 1/m) and active primitive."""
        self._f("command.cmd_u").add_number(recorded_u, replayed_u, self.tolerance)
        self._f("command.mode").add_exact(recorded_mode, replayed_mode)

    @property
    def identical(self) -> bool:
        """Every compared value agrees within the tolerance."""
        return self.frames > 0 and all(f.differ == 0 for f in self.fields.values())

    @property
    def max_abs_percept(self) -> float:
        """The largest absolute difference over the percepts' numeric fields."""
        vals = [f.max_abs for n, f in self.fields.items()
                if not n.startswith("command.") and f.max_abs is not None]
        return max(vals, default=0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report."""
        return {"vehicle": self.vehicle, "frames": self.frames,
                "recorded_perception": self.recorded_perception, "tolerance": self.tolerance,
                "identical": self.identical, "max_abs_percept": self.max_abs_percept,
                "fields": {n: dataclasses.asdict(f) for n, f in self.fields.items()},
                "per_landmark": {lid: {n: dataclasses.asdict(f) for n, f in d.items()}
                                 for lid, d in self.per_landmark.items()}}

    def table(self) -> str:
        """A text table of the comparison, one row per field."""
        lines = [f"{'field':28s} {'max |diff|':>11s} {'both valid':>11s} {'differ':>7s} "
                 f"{'compared':>9s}"]
        for name, f in self.fields.items():
            mx = "-" if f.max_abs is None else f"{f.max_abs:.3g}"
            mv = "-" if f.max_abs_valid is None else f"{f.max_abs_valid:.3g}"
            lines.append(f"{name:28s} {mx:>11s} {mv:>11s} {f.differ:7d} {f.compared:9d}")
        verdict = (f"IDENTICAL: every field within {self.tolerance:g}" if self.identical else
                   f"DIFFERENT: {sum(1 for f in self.fields.values() if f.differ)} field(s) "
                   "differ")
        differing = [f"{lid}.{n}" for lid, d in self.per_landmark.items()
                     for n, f in d.items() if f.differ]
        if differing:
            verdict += "; landmarks: " + ", ".join(differing[:12])
            if len(differing) > 12:
                verdict += f", ... ({len(differing)} in all)"
        note = self.expectation_note()
        return "\n".join(lines + [verdict] + ([note] if note else []))

    def expectation_note(self) -> str:
        """Why a difference is expected, when the recorded percepts were not the vision
        estimator's (a ``truth`` or ``blind`` trial): empty otherwise."""
        rec = self.recorded_perception
        if self.identical or rec not in ("truth", "blind"):
            return ""
        return (f"(expected: this recording's percepts came from {rec!r} perception, not from "
                "its frames, so the vision estimator differs from them by its own error; a "
                "recording made with --perception vision replays identically)")
