"""Vision-in-the-loop trials over seeds: the three perception arms, a leader, perfect odometry.

For each seed (entry pose from the world's Gaussian model, odometry noise drawn from the default
model of robots.odometry.OdometryNoiseModel) it runs the default corridor three times on the
same seed, a gap report: ``truth`` (exact percepts), ``vision`` (camera images through the loom
estimator and the pose filter) and ``blind`` (the ablation: memory and odometry only, the
images withheld). Then a vision trial with a leader rover ahead under the same noise, and the
vision and truth arms again with perfect odometry (``OdometryNoiseModel.none()``).

Figures: successes per arm; the lateral deviation of the vision path from the truth path
(mean over seeds, worst seed, maximum) over the analysed range, up to the goal line at
x = 12 m (trials.analysis.gap.analysed_path), and over the whole run to the plan's finish at
x = 16.5 m (``_whole``); ``vision_share`` (fraction of control ticks, with a
landmark of the active primitive in view, at which the images measured it) minimum and mean;
the leader figures (successes, switches at the paper's rule, worst median |alpha| while
following); and the perfect-odometry figures.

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

from robots.odometry import OdometryNoiseModel
from trials.analysis.gap import gap_report
from trials.sim.trial import Trial, TrialConfig, TrialResult


def _leader_figures(lead: TrialResult) -> tuple[bool, float | None]:
    """Whether the follower left u_f[leader] for u_d[b,c] at the paper's rule, and its median
    |alpha| (deg) while following."""
    modes = lead.logs["follower"].mode
    alphas = [abs(q.leader.alpha) for q, m in zip(lead.truth_percepts, modes, strict=True)
              if m == "u_f[leader]" and q.leader is not None]
    fs = [s for s in lead.switches if s.vehicle == "follower"]
    switched = any(s.from_primitive == "u_f[leader]" and s.to_primitive == "u_d[b,c]"
                   and "closer than leader" in s.reason for s in fs)
    return switched, math.degrees(float(np.median(alphas))) if alphas else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    n = ap.parse_args().seeds
    ok = dict.fromkeys(("truth", "vision", "blind", "leader", "vision_perfect",
                        "truth_perfect"), 0)
    switched = 0
    devs_mean, devs_max, shares, alpha_medians, tau_errs, devs_perfect = [], [], [], [], [], []
    whole_mean, whole_max, plan_done = [], [], 0
    biases = []
    for seed in range(n):
        report, arms = gap_report(TrialConfig(seed=seed))
        for arm, res in arms.items():
            ok[arm] += res.outcome == "goal"
        biases.append(abs(report["odometry_noise"]["omega_bias"]))
        devs_mean.append(report["mean_dev_m"])
        devs_max.append(report["max_dev_m"])
        whole_mean.append(report["mean_dev_m_whole"])
        whole_max.append(report["max_dev_m_whole"])
        plan = [str(p) for p in arms["vision"].world.plan[1:]]
        plan_done += [s.to_primitive for s in arms["vision"].switches] == plan
        if report["vision_share_vision"] is not None:
            shares.append(report["vision_share_vision"])
        if "tau_median_rel_err" in arms["vision"].metrics:
            tau_errs.append(arms["vision"].metrics["tau_median_rel_err"])
        lead = Trial(TrialConfig(seed=seed, leader=True)).run()
        ok["leader"] += lead.outcome == "goal"
        at_rule, alpha = _leader_figures(lead)
        switched += at_rule
        if alpha is not None:
            alpha_medians.append(alpha)
        perfect, arms_p = gap_report(TrialConfig(seed=seed,
                                                 odometry_noise=OdometryNoiseModel.none()),
                                     arms=("truth", "vision"))
        ok["truth_perfect"] += arms_p["truth"].outcome == "goal"
        ok["vision_perfect"] += arms_p["vision"].outcome == "goal"
        devs_perfect.append(perfect["mean_dev_m"])
        print(f"seed {seed}: bias {report['odometry_noise']['omega_bias']:+.3f} rad/s, "
              f"truth {report['outcome_truth']}, vision {report['outcome_vision']}, blind "
              f"{report['outcome_blind']}, dev {report['mean_dev_m']:.3f} m, share "
              f"{report['vision_share_vision']}, leader {lead.outcome}, perfect-odometry "
              f"vision {arms_p['vision'].outcome} dev {perfect['mean_dev_m']:.3f} m",
              file=sys.stderr, flush=True)
    print(json.dumps({
        "seeds": n,
        "odometry_abs_bias_rad_s_range": [round(min(biases), 4), round(max(biases), 4)],
        "successes_truth": ok["truth"],
        "successes_vision": ok["vision"],
        "successes_blind": ok["blind"],
        "mean_dev_m": round(float(np.mean(devs_mean)), 3),
        "mean_dev_m_worst_seed": round(float(np.max(devs_mean)), 3),
        "max_dev_m": round(float(np.max(devs_max)), 3),
        "mean_dev_m_whole": round(float(np.mean(whole_mean)), 3),
        "mean_dev_m_whole_worst_seed": round(float(np.max(whole_mean)), 3),
        "max_dev_m_whole": round(float(np.max(whole_max)), 3),
        "vision_whole_plan_run": plan_done,
        "vision_share_min": round(min(shares), 3) if shares else None,
        "vision_share_mean": round(float(np.mean(shares)), 3) if shares else None,
        "tau_median_rel_err_mean": round(float(np.mean(tau_errs)), 4) if tau_errs else None,
        "successes_leader": ok["leader"],
        "leader_switch_at_rule": switched,
        "leader_alpha_median_deg_worst": round(max(alpha_medians), 2) if alpha_medians else None,
        "successes_truth_perfect_odometry": ok["truth_perfect"],
        "successes_vision_perfect_odometry": ok["vision_perfect"],
        "mean_dev_m_perfect_odometry": round(float(np.mean(devs_perfect)), 3),
        "mean_dev_m_perfect_odometry_worst_seed": round(float(np.max(devs_perfect)), 3),
    }))


if __name__ == "__main__":
    main()
