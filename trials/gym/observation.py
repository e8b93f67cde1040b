"""The percept observation: a :class:`~contract.percept.Percept` as a fixed-length float vector.

:class:`PerceptLayout` lays one percept out for the world's remembered landmarks, in the world
file's order, and reads it back (:meth:`PerceptLayout.decode`), so a policy written against
``Percept`` (the switching supervisor, :mod:`trials.gym.policy`) runs on the observation.

Per landmark, six entries: ``τ`` (s), loom ``λ`` (1/s), bearing ``η`` (rad), lateral distance
``c`` (m, 0 when not perceived), ``c`` known (0/1), valid (0/1). A landmark the percept lacks
is all zeros (invalid). Then the leader, six entries: ``α`` (rad), ``r_x`` and ``r_y`` (m),
virtual loom (1/s), virtual loom valid (0/1), valid (0/1); all zeros without a leader. Last
the vehicle's own speed (m/s) and yaw rate (rad/s). Length ``6 N + 8``. With ``regions``
(a world whose plan steers by tau balancing, :mod:`controllers.tau_balancing`), ten more
entries follow: each of the five bands of :data:`contract.percept.REGION_NAMES` in order,
its ``τ`` (s, 0 when invalid) and valid (0/1); length ``6 N + 18``. Values are clipped
to the bounds of :meth:`PerceptLayout.space` (``τ`` and ``λ`` to the percepts' own limits
``vision.geometry.TAU_MAX`` and ``LOOM_MAX``), ``float64`` so that ``τ`` and the distances
round-trip exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from contract.percept import REGION_NAMES, LandmarkPercept, LeaderPercept, Percept, RegionTau
from vision.geometry import LOOM_MAX, TAU_MAX

LANDMARK_FIELDS = ("tau_s", "loom_per_s", "bearing_rad", "lateral_m", "lateral_known", "valid")
LEADER_FIELDS = ("alpha_rad", "r_x_m", "r_y_m", "virtual_loom_per_s", "virtual_loom_valid",
                 "valid")
OWN_FIELDS = ("speed_m_s", "yaw_rate_rad_s")
REGION_FIELDS = ("tau_s", "valid")
DISTANCE_MAX_M = 1.0e4   # bound of lateral distances and leader ranges
SPEED_MAX_M_S = 100.0
YAW_RATE_MAX = 100.0     # rad/s

_LM_HIGH = (TAU_MAX, LOOM_MAX, math.pi, DISTANCE_MAX_M, 1.0, 1.0)
_LM_LOW = (-TAU_MAX, -LOOM_MAX, -math.pi, -DISTANCE_MAX_M, 0.0, 0.0)
_LEAD_HIGH = (math.pi, DISTANCE_MAX_M, DISTANCE_MAX_M, LOOM_MAX, 1.0, 1.0)
_LEAD_LOW = (-math.pi, -DISTANCE_MAX_M, -DISTANCE_MAX_M, -LOOM_MAX, 0.0, 0.0)


class PerceptLayout:
    """The vector form of percepts about ``landmark_ids`` (see the module docstring)."""

    def __init__(self, landmark_ids: Sequence[str], regions: bool = False) -> None:
        self.landmark_ids = tuple(landmark_ids)
        self.regions = bool(regions)
        n, k = len(self.landmark_ids), len(REGION_NAMES) if regions else 0
        self.size = 6 * n + 8 + 2 * k
        self.low = np.array(_LM_LOW * n + _LEAD_LOW + (-SPEED_MAX_M_S, -YAW_RATE_MAX)
                            + (-TAU_MAX, 0.0) * k, float)
        self.high = np.array(_LM_HIGH * n + _LEAD_HIGH + (SPEED_MAX_M_S, YAW_RATE_MAX)
                             + (TAU_MAX, 1.0) * k, float)

    @property
    def names(self) -> list[str]:
        """A name per entry, e.g. ``"b.tau_s"``, ``"leader.r_x_m"``, ``"speed_m_s"``."""
        return ([f"{i}.{f}" for i in self.landmark_ids for f in LANDMARK_FIELDS]
                + [f"leader.{f}" for f in LEADER_FIELDS] + list(OWN_FIELDS)
                + ([f"region.{r}.{f}" for r in REGION_NAMES for f in REGION_FIELDS]
                   if self.regions else []))

    def space(self) -> spaces.Box:
        """The observation space (``float64``)."""
        return spaces.Box(self.low, self.high, dtype=np.float64)

    def encode(self, percept: Percept) -> np.ndarray:
        """The vector of ``percept`` (a new array)."""
        out = np.zeros(self.size, float)
        for k, lid in enumerate(self.landmark_ids):
            lm = percept.landmarks.get(lid)
            if lm is not None:
                known = lm.lateral is not None
                out[6 * k:6 * k + 6] = (lm.time_to_transit, lm.loom, lm.bearing,
                                        lm.lateral if known else 0.0, known, lm.valid)
        base = 6 * len(self.landmark_ids)
        lead = percept.leader
        if lead is not None:
            out[base:base + 6] = (lead.alpha, lead.r_x, lead.r_y, lead.virtual_loom,
                                  lead.virtual_loom_valid, lead.valid)
        out[base + 6:base + 8] = (percept.speed, percept.yaw_rate)
        if self.regions:
            for k, name in enumerate(REGION_NAMES):
                band = percept.regions.get(name)
                if band is not None and band.valid:
                    out[base + 8 + 2 * k:base + 10 + 2 * k] = (band.time_to_transit, 1.0)
        return np.clip(out, self.low, self.high)

    def decode(self, vector: np.ndarray, t: float = 0.0) -> Percept:
        """The percept a vector encodes, stamped ``t`` (every landmark present, invalid ones
        with ``valid=False``; no leader when its valid flag is 0)."""
        x = np.asarray(vector, float).reshape(self.size)
        lms = {}
        for k, lid in enumerate(self.landmark_ids):
            tau, lam, eta, c, known, valid = (float(v) for v in x[6 * k:6 * k + 6])
            lms[lid] = LandmarkPercept(lid, eta, tau, lam, lateral=c if known > 0.5 else None,
                                       valid=valid > 0.5, reason="" if valid > 0.5 else
                                       "invalid in the observation")
        base = 6 * len(self.landmark_ids)
        alpha, r_x, r_y, lam, lam_valid, valid = (float(v) for v in x[base:base + 6])
        leader = None
        if valid > 0.5:
            leader = LeaderPercept(alpha, r_x, r_y, lam, math.atan2(r_y, r_x),
                                   virtual_loom_valid=lam_valid > 0.5)
        regions = {}
        if self.regions:
            for k, name in enumerate(REGION_NAMES):
                tau, valid = (float(v) for v in x[base + 8 + 2 * k:base + 10 + 2 * k])
                regions[name] = (RegionTau(name, tau, True, 1) if valid > 0.5 else
                                 RegionTau(name, 0.0, False, 0, "invalid in the observation"))
        return Percept(t=float(t), speed=float(x[base + 6]), yaw_rate=float(x[base + 7]),
                       landmarks=lms, leader=leader, regions=regions)
