"""Sim-to-real gap: the same seed with truth and with vision perception, compared."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import replace
from typing import Any

import numpy as np

from trials.trial import FOLLOWER, Trial, TrialConfig, TrialResult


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


def tau_errors_by_primitive(result: TrialResult) -> dict[str, dict[str, float]]:
    """Median and 90th-percentile relative τ error of measured landmark percepts (support > 0,
    true τ in (0.3, 5) s) against truth, grouped by the follower's active primitive."""
    errs: dict[str, list[float]] = defaultdict(list)
    modes = result.logs[FOLLOWER].mode
    for mode, p, q in zip(modes, result.percepts, result.truth_percepts, strict=True):
        for lid, lm in p.landmarks.items():
            ref = q.landmarks.get(lid)
            if not lm.valid or lm.support <= 0 or ref is None:
                continue
            if 0.3 < ref.time_to_transit < 5.0:
                errs[mode].append(abs(lm.time_to_transit - ref.time_to_transit)
                                  / ref.time_to_transit)
    return {m: {"n": len(e), "median_rel_err": float(np.median(e)),
                "p90_rel_err": float(np.percentile(e, 90))} for m, e in errs.items()}


def gap_report(config: TrialConfig) -> tuple[dict[str, Any], TrialResult, TrialResult]:
    """Run ``config`` with truth and with vision perception; compare the follower paths.

    Returns the report (mean and maximum lateral deviation of the vision path from the truth
    path in m, outcomes, τ errors per primitive) and both results.
    """
    truth = Trial(replace(config, perception="truth")).run()
    vision = Trial(replace(config, perception="vision")).run()
    dev = lateral_deviation(vision.path(), truth.path())
    report = {
        "seed": config.seed,
        "world": config.world,
        "outcome_truth": truth.outcome,
        "outcome_vision": vision.outcome,
        "mean_dev_m": float(dev.mean()),
        "max_dev_m": float(dev.max()),
        "tau_errors_by_primitive": tau_errors_by_primitive(vision),
    }
    return report, truth, vision
