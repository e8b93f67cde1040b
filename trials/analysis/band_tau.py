"""How well the vision measured the region bands' time-to-transit, tick by tick, in a trial in
progress (docs/math.md, "Region time-to-transit").

At a control tick of a :class:`trials.sim.stepping.TrialRun` whose subject perceives with the
built-in vision (:class:`trials.sim.perception.VisionPerceiver`), :func:`band_errors_at` takes
each valid band of the percept and its truth from the same frame's tracks
(:func:`trials.sim.region_truth.member_truth_tau`: the exact ``τ`` of the surface points behind
the band's member tracks, ray-cast in the world's geometry from the true pose with the true
speed) and gives the relative error ``|τ - τ_true| / |τ_true|``. ``bench/regions.py`` and
``loomlab gap`` (:func:`trials.analysis.gap.gap_report`) measure with it;
:func:`summarise` gives the median and 90th percentile per band.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from contract.percept import REGION_NAMES
from controllers.tau_balancing import TauBalancing
from trials.sim.region_truth import member_truth_tau, obstacle_extents
from vision.view import CameraView

#: A band's truth needs at least this many member tracks whose ray meets a surface.
MIN_TRUTH_POINTS = 3


@dataclass(frozen=True)
class BandError:
    """One valid band at one tick: its name, the vision's ``τ`` and the truth (s), the
    relative error, and the subject's true yaw rate (rad/s)."""

    band: str
    tau_s: float
    truth_tau_s: float
    rel_err: float
    yaw_rate: float


def steers_on_bands(vehicle: Any) -> bool:
    """Whether ``vehicle``'s controller steers on the region bands (tau balancing)."""
    controller = getattr(vehicle, "controller", None)
    return isinstance(getattr(controller, "_obj", controller), TauBalancing)


class BandErrors:
    """Collects :class:`BandError` s of a run's subject, one call of :meth:`measure` per tick.

    Args:
        geometry: the trial's ``worlds.geometry.WorldGeometry``.
        window: keep only bands whose truth lies in ``(lo, hi)`` s (``None``: every band).
    """

    def __init__(self, geometry: Any, window: tuple[float, float] | None = None) -> None:
        self.geometry = geometry
        self.window = window
        self.extents = obstacle_extents(geometry.world)
        self.errors: list[BandError] = []
        self._truth_view: CameraView | None = None

    def measure(self, run: Any) -> list[BandError]:
        """The errors of the current tick of ``run`` (also kept in :attr:`errors`); none when
        the subject's perceiver is not the built-in vision or measured no frame yet."""
        vehicle = run.subject
        vision = vehicle.perceiver
        estimator = getattr(vision, "estimator", None)
        frame = getattr(estimator, "last", None)
        percept = run.percept
        if frame is None or not percept.regions or vehicle.camera is None:
            return []
        if self._truth_view is None:
            self._truth_view = CameraView.from_camera(vehicle.camera.intrinsics,
                                                      vehicle.camera.mount)
        cfg = estimator.config.region_tau
        pose = run.pose
        speed, yaw = vehicle.rover.true_twist()
        means, counts = member_truth_tau(self.geometry, frame.tracks, estimator.view,
                                         self._truth_view, cfg, pose.position, pose.heading,
                                         speed, self.extents)
        out = []
        for k, name in enumerate(REGION_NAMES):
            region = percept.regions.get(name)
            truth = float(means[k])
            if (region is None or not region.valid or counts[k] < MIN_TRUTH_POINTS
                    or abs(truth) <= 1e-6):
                continue
            if self.window is not None and not self.window[0] < truth < self.window[1]:
                continue
            err = abs(region.time_to_transit - truth) / abs(truth)
            out.append(BandError(name, region.time_to_transit, truth, err, float(yaw)))
        self.errors += out
        return out


def summarise(errors: Iterable[BandError]) -> dict[str, dict[str, float]]:
    """Per band (in :data:`contract.percept.REGION_NAMES` order, bands without errors left
    out) and over all of them (``"all"``): ``n``, ``median_rel_err`` and ``p90_rel_err``."""
    by_band: dict[str, list[float]] = {}
    for e in errors:
        by_band.setdefault(e.band, []).append(e.rel_err)
    out = {}
    every = [v for name in REGION_NAMES for v in by_band.get(name, [])]
    for name, values in [*((n, by_band[n]) for n in REGION_NAMES if n in by_band),
                         ("all", every)]:
        if values:
            out[name] = {"n": len(values), "median_rel_err": float(np.median(values)),
                         "p90_rel_err": float(np.percentile(values, 90))}
    return out
