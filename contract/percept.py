"""The `Percept`: the contract between perception and control.

A perception provider (ground truth from the 2-D geometry, the vision stack on camera frames,
replayed footage, later real hardware) turns what the vehicle senses into one `Percept` per
control tick. Controllers read only this; they never see a pose or the simulator.

Contract (every field is always a finite float or ``None``, never NaN):

- ``speed`` (m/s) and ``yaw_rate`` (rad/s) are the vehicle's own odometry.
- ``landmarks`` maps a remembered landmark id to a :class:`LandmarkPercept`.
  A landmark that is out of view or could not be measured is either missing or present with
  ``valid=False``; controllers must treat both the same way.
- ``leader`` is a :class:`LeaderPercept` or ``None`` when no leader is perceived.

Sign conventions are those of docs/math.md: body frame ``x_f`` ahead, ``y_f`` to the left,
bearings measured from ``x_f`` positive to the left.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from contract.checks import check_number


def _finite(name: str, value: float) -> float:
    return check_number(f"Percept field {name!r}", value)


@dataclass(frozen=True)
class LandmarkPercept:
    """What the vehicle perceives of one static landmark.

    Attributes:
        id: the landmark id from the world file (``"pole"``, ``"b"``, ...).
        bearing: ``η`` in rad, from ``x_f``, positive to the left, in (-π, π].
        time_to_transit: ``τ`` in s; negative when the landmark is behind.
        loom: ``λ = 1/τ`` in 1/s (0 when ``τ`` is unbounded).
        lateral: signed lateral distance ``c`` in m (positive left) where a side camera or the
            truth provider gives it, else ``None``.
        valid: False when the estimate must not be used (see ``reason``).
        support: number of image tracks that voted for the estimate (0 for ground truth).
        reason: why the percept is invalid ("" when valid).
    """

    id: str
    bearing: float
    time_to_transit: float
    loom: float
    lateral: float | None = None
    valid: bool = True
    support: int = 0
    reason: str = ""

    def __post_init__(self) -> None:
        _finite("bearing", self.bearing)
        _finite("time_to_transit", self.time_to_transit)
        _finite("loom", self.loom)
        if self.lateral is not None:
            _finite("lateral", self.lateral)


@dataclass(frozen=True)
class LeaderPercept:
    """What the follower perceives of a leader vehicle.

    Attributes:
        alpha: relative heading ``α`` in rad with the paper's sign (``x_l · y_f = -sin α``).
        r_x: leader position along ``x_f`` in m (``r · x_f``).
        r_y: leader position along ``y_f`` in m (``r · y_f``).
        virtual_loom: ``λ`` of eq. 4 in 1/s (see ``vision.geometry.virtual_loom``).
        virtual_loom_valid: False when ``λ`` is unbounded or meaningless (leader not ahead,
            ``r_x <= 0``); the other fields can still be valid.
        bearing: bearing of the leader in rad (``atan2(r_y, r_x)``).
        bearing_rate: time derivative of ``bearing`` in rad/s (body frame, not derotated).
        valid: False when the leader was not measured (see ``reason``): then no field may be
            used.
        reason: why the percept is invalid ("" when valid).
    """

    alpha: float
    r_x: float
    r_y: float
    virtual_loom: float
    bearing: float
    bearing_rate: float = 0.0
    virtual_loom_valid: bool = True
    valid: bool = True
    reason: str = ""

    def __post_init__(self) -> None:
        for name in ("alpha", "r_x", "r_y", "virtual_loom", "bearing", "bearing_rate"):
            _finite(name, getattr(self, name))

    @property
    def range(self) -> float:
        """Distance to the leader in m."""
        return math.hypot(self.r_x, self.r_y)


@dataclass(frozen=True)
class Percept:
    """Everything a controller may use at one control tick (see the module docstring)."""

    t: float
    speed: float
    yaw_rate: float = 0.0
    landmarks: Mapping[str, LandmarkPercept] = field(default_factory=dict)
    leader: LeaderPercept | None = None

    def __post_init__(self) -> None:
        _finite("t", self.t)
        _finite("speed", self.speed)
        _finite("yaw_rate", self.yaw_rate)
        for key, lm in self.landmarks.items():
            if key != lm.id:
                raise ValueError(f"Percept landmarks key {key!r} differs from its id {lm.id!r}")
        object.__setattr__(self, "landmarks", MappingProxyType(dict(self.landmarks)))

    def landmark(self, landmark_id: str) -> LandmarkPercept | None:
        """The landmark's percept when present and valid, else ``None``."""
        lm = self.landmarks.get(landmark_id)
        return lm if lm is not None and lm.valid else None


def percept_to_dict(percept: Percept) -> dict:
    """A JSON-ready dict of ``percept`` (the inverse of :func:`percept_from_dict`)."""
    return {
        "t": percept.t,
        "speed": percept.speed,
        "yaw_rate": percept.yaw_rate,
        "landmarks": [
            {"id": lm.id, "bearing": lm.bearing, "time_to_transit": lm.time_to_transit,
             "loom": lm.loom, "lateral": lm.lateral, "valid": lm.valid, "support": lm.support,
             "reason": lm.reason}
            for lm in percept.landmarks.values()
        ],
        "leader": None if percept.leader is None else {
            "alpha": percept.leader.alpha, "r_x": percept.leader.r_x, "r_y": percept.leader.r_y,
            "virtual_loom": percept.leader.virtual_loom, "bearing": percept.leader.bearing,
            "bearing_rate": percept.leader.bearing_rate,
            "virtual_loom_valid": percept.leader.virtual_loom_valid,
            "valid": percept.leader.valid, "reason": percept.leader.reason,
        },
    }


def percept_from_dict(data: Mapping) -> Percept:
    """Rebuild a :class:`Percept` from :func:`percept_to_dict` output.

    Raises:
        ValueError: naming the missing or bad field.
    """
    try:
        landmarks = {d["id"]: LandmarkPercept(**d) for d in data.get("landmarks", [])}
        leader = data.get("leader")
        return Percept(t=data["t"], speed=data["speed"], yaw_rate=data.get("yaw_rate", 0.0),
                       landmarks=landmarks,
                       leader=None if leader is None else LeaderPercept(**leader))
    except KeyError as exc:
        raise ValueError(f"percept record lacks field {exc.args[0]!r}") from None
    except TypeError as exc:
        raise ValueError(f"percept record has a bad field: {exc}") from None
