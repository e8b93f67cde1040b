"""Vision-in-the-loop trials over seeds: successes, leader following, vision-vs-truth paths.

For each seed (entry noise from the world's Gaussian model) it runs the default corridor with
truth and with vision perception (the sim-to-real gap: lateral deviation of the vision path from
the truth path), and a vision trial with a leader rover ahead.

Run: .venv/bin/python bench/trials.py [--seeds N]   (prints one JSON line)
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package for scripts run from bench/: drop bench/.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import math

import numpy as np

from trials.gap import gap_report
from trials.trial import Trial, TrialConfig


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    n = ap.parse_args().seeds
    ok_vision = ok_leader = ok_truth = switched = 0
    devs_mean, devs_max, alpha_medians, tau_errs = [], [], [], []
    for seed in range(n):
        report, truth, vision = gap_report(TrialConfig(seed=seed))
        ok_truth += truth.outcome == "goal"
        ok_vision += vision.outcome == "goal"
        devs_mean.append(report["mean_dev_m"])
        devs_max.append(report["max_dev_m"])
        if "tau_median_rel_err" in vision.metrics:
            tau_errs.append(vision.metrics["tau_median_rel_err"])
        lead = Trial(TrialConfig(seed=seed, leader=True)).run()
        ok_leader += lead.outcome == "goal"
        modes = lead.logs["follower"].mode
        alphas = [abs(q.leader.alpha) for q, m in zip(lead.truth_percepts, modes, strict=True)
                  if m == "u_f[leader]" and q.leader is not None]
        if alphas:
            alpha_medians.append(math.degrees(float(np.median(alphas))))
        fs = [s for s in lead.switches if s.vehicle == "follower"]
        switched += any(s.from_primitive == "u_f[leader]" and s.to_primitive == "u_d[b,c]"
                        and "closer than leader" in s.reason for s in fs)
    print(json.dumps({
        "seeds": n,
        "successes_truth": ok_truth,
        "successes_vision": ok_vision,
        "successes_leader": ok_leader,
        "leader_switch_at_rule": switched,
        "leader_alpha_median_deg_worst": round(max(alpha_medians), 2) if alpha_medians else None,
        "mean_dev_m": round(float(np.mean(devs_mean)), 3),
        "mean_dev_m_worst_seed": round(float(np.max(devs_mean)), 3),
        "max_dev_m": round(float(np.max(devs_max)), 3),
        "tau_median_rel_err_mean": round(float(np.mean(tau_errs)), 4) if tau_errs else None,
    }))


if __name__ == "__main__":
    main()
