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
- ``regions`` (optional) maps an image band's name (:data:`REGION_NAMES`: extreme left, left,
  centre, right, extreme right) to a :class:`RegionTau`, the band's robust time-to-transit
  (docs/math.md, "Region time-to-transit"). A perceiver that does not measure bands leaves it
  empty; a band that is present but invalid, or missing, must be treated the same way.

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
    if type(value) is float and math.isfinite(value):
        return value  # the common case, without building the error's name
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


#: The five vertical image bands of region time-to-transit, from the image's left edge to its
#: right (docs/math.md, "Region time-to-transit").
REGION_NAMES = ("extreme_left", "left", "centre", "right", "extreme_right")


@dataclass(frozen=True)
class RegionTau:
    """The robust time-to-transit of one vertical image band.

    Attributes:
        name: one of :data:`REGION_NAMES`.
        time_to_transit: ``τ`` in s, the trimmed mean of the band's derotated per-feature
            ``τ`` (0 when invalid).
        valid: False when too few features support it (see ``reason``).
        support: number of features in the band (before trimming).
        reason: why the band is invalid ("" when valid).
    """

    name: str
    time_to_transit: float
    valid: bool = True
    support: int = 0
    reason: str = ""

    def __post_init__(self) -> None:
        if self.name not in REGION_NAMES:
            raise ValueError(f"RegionTau name must be one of {REGION_NAMES}, got {self.name!r}")
        _finite("region time_to_transit", self.time_to_transit)


@dataclass(frozen=True)
class Percept:
    """Everything a controller may use at one control tick (see the module docstring)."""

    t: float
    speed: float
    yaw_rate: float = 0.0
    landmarks: Mapping[str, LandmarkPercept] = field(default_factory=dict)
    leader: LeaderPercept | None = None
    regions: Mapping[str, RegionTau] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _finite("t", self.t)
        _finite("speed", self.speed)
        _finite("yaw_rate", self.yaw_rate)
        for key, lm in self.landmarks.items():
            if key != lm.id:
                raise ValueError(f"Percept landmarks key {key!r} differs from its id {lm.id!r}")
        object.__setattr__(self, "landmarks", MappingProxyType(dict(self.landmarks)))
        for key, region in self.regions.items():
            if key != region.name:
                raise ValueError(f"Percept regions key {key!r} differs from its name "
                                 f"{region.name!r}")
        object.__setattr__(self, "regions", MappingProxyType(dict(self.regions)))

    def landmark(self, landmark_id: str) -> LandmarkPercept | None:
        """The landmark's percept when present and valid, else ``None``."""
        lm = self.landmarks.get(landmark_id)
        return lm if lm is not None and lm.valid else None

    def region(self, name: str) -> RegionTau | None:
        """The band's region time-to-transit when present and valid, else ``None``."""
        region = self.regions.get(name)
        return region if region is not None and region.valid else None


def percept_to_dict(percept: Percept) -> dict:
    """A JSON-ready dict of ``percept`` (the inverse of :func:`percept_from_dict`); the key
    ``regions`` only when the percept has region time-to-transit."""
    out = {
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
    if percept.regions:
        out["regions"] = [
            {"name": r.name, "time_to_transit": r.time_to_transit, "valid": r.valid,
             "support": r.support, "reason": r.reason}
            for r in percept.regions.values()
        ]
    return out


def percept_from_dict(data: Mapping) -> Percept:
    """Rebuild a :class:`Percept` from :func:`percept_to_dict` output.

    Raises:
        ValueError: naming the missing or bad field.
    """
    try:
        landmarks = {d["id"]: LandmarkPercept(**d) for d in data.get("landmarks", [])}
        leader = data.get("leader")
        regions = {d["name"]: RegionTau(**d) for d in data.get("regions", [])}
        return Percept(t=data["t"], speed=data["speed"], yaw_rate=data.get("yaw_rate", 0.0),
                       landmarks=landmarks,
                       leader=None if leader is None else LeaderPercept(**leader),
                       regions=regions)
    except KeyError as exc:
        raise ValueError(f"percept record lacks field {exc.args[0]!r}") from None
    except TypeError as exc:
        raise ValueError(f"percept record has a bad field: {exc}") from None
