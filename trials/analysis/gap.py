"""Sim-to-real gap: the same seed with truth, with vision and with the images withheld (blind),
compared."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from trials.analysis.band_tau import BandErrors, steers_on_bands, summarise
from trials.sim.task import TAU_WINDOW_S
from trials.sim.trial import Trial, TrialConfig, TrialResult


def lateral_deviation(path: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance (m) from each point of ``path`` (N, 2) to the polyline ``reference`` (M, 2)."""
    p = np.asarray(path, float)
    a, b = np.asarray(reference, float)[:-1], np.asarray(reference, float)[1:]
    if len(a) == 0:
        return np.linalg.norm(p - np.asarray(reference, float)[0], axis=1)
    ab = b - a
    denom = np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-18)
    out = np.empty(len(p))
    for start in range(0, len(p), 256):  # bounded memory for long paths
        q = p[start:start + 256]
        t = np.clip(np.einsum("nkd,kd->nk", q[:, None, :] - a[None], ab) / denom, 0.0, 1.0)
        near = a[None] + t[..., None] * ab[None]
        out[start:start + 256] = np.linalg.norm(q[:, None, :] - near, axis=2).min(axis=1)
    return out


def analysed_path(result: TrialResult, vehicle: str | None = None) -> np.ndarray:
    """A vehicle's path (default the subject's) in the analysed range: up to and including its
    first tick past the world's goal line (x = 12 m in the default corridor, the end of the
    paper's analysed range), the whole path when it never crossed it. A trial runs on to the
    plan's finish line (:func:`trials.sim.task.plan_finish`); this is where it used to end."""
    path = result.path(vehicle)
    goal = result.world.goal
    for i in range(1, len(path)):
        if goal.crossed(tuple(path[i - 1]), tuple(path[i])):
            return path[:i + 1]
    return path


def tau_errors_by_primitive(result: TrialResult) -> dict[str, dict[str, float]]:
    """Median and 90th-percentile relative τ error of measured landmark percepts (support > 0,
    true τ in :data:`trials.sim.task.TAU_WINDOW_S`) against truth, grouped by the subject's
    active primitive."""
    errs: dict[str, list[float]] = defaultdict(list)
    modes = result.logs[result.subject].mode
    lo, hi = TAU_WINDOW_S
    for mode, p, q in zip(modes, result.percepts, result.truth_percepts, strict=True):
        for lid, lm in p.landmarks.items():
            ref = q.landmarks.get(lid)
            if not lm.valid or lm.support <= 0 or ref is None:
                continue
            if lo < ref.time_to_transit < hi:
                errs[mode].append(abs(lm.time_to_transit - ref.time_to_transit)
                                  / ref.time_to_transit)
    return {m: {"n": len(e), "median_rel_err": float(np.median(e)),
                "p90_rel_err": float(np.percentile(e, 90))} for m, e in errs.items()}


ARMS = ("truth", "vision", "blind")


def gap_report(config: TrialConfig, arms: tuple[str, ...] = ARMS
               ) -> tuple[dict[str, Any], dict[str, TrialResult]]:
    """Run ``config`` once per perception arm on the same seed (and so the same entry pose and
    odometry noise) and compare the follower paths with the truth arm's.

    The arms: ``truth`` (exact percepts), ``vision`` (the camera's images through the loom
    estimator and the pose filter) and ``blind`` (the ablation: every landmark dead-reckoned
    from memory and the odometry, no image measured). ``truth`` is always run.

    Returns the report (outcome, minimum clearance and ``vision_share`` per arm; mean and
    maximum lateral deviation of each arm's path from the truth path in m over the analysed
    range (:func:`analysed_path`), e.g. ``mean_dev_m`` for vision and ``mean_dev_m_blind``,
    and over the whole run to the plan's finish, ``mean_dev_m_whole`` and ``max_dev_m_whole``
    (``_whole_blind``); the odometry noise drawn; the vision arm's τ errors: of the measured
    landmarks per primitive, ``tau_errors_by_primitive``, and when the vision arm's controller
    steers on the region bands (tau balancing, the wall corridors) of the valid bands per band
    against the bands' truth (:mod:`trials.analysis.band_tau`; true τ in the same window),
    ``region_tau_errors_by_band``; ``tau_errors_measured_on`` says which: ``"landmarks"`` or
    ``"bands"``) and the results by arm.
    """
    names = ("truth",) + tuple(a for a in arms if a != "truth")
    results, bands = {}, None
    for arm in names:
        if arm == "vision":
            results[arm], bands = _vision_arm(replace(config, perception=arm))
        else:
            results[arm] = Trial(replace(config, perception=arm)).run()
    truth = results["truth"]
    report: dict[str, Any] = {"seed": config.seed, "world": config.world,
                              "odometry_noise": truth.metrics.get("odometry_noise")}
    if config.vision is not None:  # the vision arm's estimator settings, when not the defaults
        report["vision"] = asdict(config.vision)
    if config.supervisor is not None:
        report["supervisor"] = asdict(config.supervisor)
    for arm, res in results.items():
        report[f"outcome_{arm}"] = res.outcome
        report[f"min_clearance_m_{arm}"] = res.metrics["min_clearance_m"]
        if arm == "truth":
            continue
        dev = lateral_deviation(analysed_path(res), analysed_path(truth))
        whole = lateral_deviation(res.path(), truth.path())
        suffix = "" if arm == "vision" else f"_{arm}"
        report[f"mean_dev_m{suffix}"] = float(dev.mean())
        report[f"max_dev_m{suffix}"] = float(dev.max())
        report[f"mean_dev_m_whole{suffix}"] = float(whole.mean())
        report[f"max_dev_m_whole{suffix}"] = float(whole.max())
        report[f"vision_share_{arm}"] = res.metrics.get("vision_share")
    if "vision" in results:
        report["tau_errors_measured_on"] = "landmarks" if bands is None else "bands"
        report["tau_errors_by_primitive"] = tau_errors_by_primitive(results["vision"])
        if bands is not None:
            report["region_tau_errors_by_band"] = summarise(bands.errors)
    return report, results


def _vision_arm(config: TrialConfig) -> tuple[TrialResult, BandErrors | None]:
    """The vision arm's trial, and when its controller steers on the region bands (tau
    balancing) the bands' τ errors against their truth at every tick, truth in
    :data:`trials.sim.task.TAU_WINDOW_S` (:class:`trials.analysis.band_tau.BandErrors`)."""
    trial = Trial(config)
    run = trial.start()
    bands = BandErrors(trial.geometry, TAU_WINDOW_S) if steers_on_bands(run.subject) else None
    try:
        while not run.done:
            if bands is not None:
                bands.measure(run)
            run.act()
    finally:
        run.close()
    assert run.result is not None
    return run.result, bands
