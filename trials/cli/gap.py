"""``loomlab gap``: the sim-to-real gap of one seed (truth, vision and blind perception)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from trials.analysis.figures import plot_arms
from trials.analysis.gap import gap_report
from trials.cli.outputs import atomic_path, atomic_write_text, check_output_dir
from trials.cli.run import add_noise_arguments, add_set_argument, noise_settings, with_sets
from trials.sim.task import TAU_WINDOW_S
from trials.sim.trial import TrialConfig


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab gap``."""
    d = TrialConfig()
    parser.add_argument("--world", default=d.world, help=f"world name or file ({d.world})")
    parser.add_argument("--seed", type=int, default=0, help="seed (0)")
    parser.add_argument("--leader", action=argparse.BooleanOptionalAction, default=False,
                        help="with a leader rover ahead")
    add_noise_arguments(parser)
    add_set_argument(parser)
    parser.add_argument("--out", type=Path, default=Path("out/gap"),
                        help="output folder (out/gap)")


def tau_error_lines(report: dict[str, Any]) -> list[str]:
    """The report's τ errors of the vision arm as lines: the bands' per band when its
    controller steers on them, else the measured landmarks' per primitive; one line saying
    there is nothing to report when there is none (no vision arm, no measurement)."""
    lo, hi = TAU_WINDOW_S
    window = f"{lo:g} s < tau < {hi:g} s"
    if "tau_errors_measured_on" not in report:
        return ["time-to-transit errors: none (no vision arm)"]
    if report["tau_errors_measured_on"] == "bands":
        rows = report.get("region_tau_errors_by_band") or {}
        head = (f"time-to-transit errors of the vision arm by region band (valid bands against "
                f"the truth of their member tracks, {window}):")
        what = "no valid band with a truth in the window"
    else:
        rows = report.get("tau_errors_by_primitive") or {}
        head = (f"time-to-transit errors of the vision arm by primitive (measured landmarks, "
                f"{window}):")
        what = "no measured landmark with a true tau in the window"
    if not rows:
        return [f"{head.removesuffix(':')}: none ({what})"]
    return [head] + [f"  {name:<14} n={e['n']:<5} median {e['median_rel_err']:.3f}  "
                     f"p90 {e['p90_rel_err']:.3f}" for name, e in rows.items()]


def run(args: argparse.Namespace) -> int:
    """Run the three arms, print the report, write gap.json and gap.png."""
    config = with_sets(TrialConfig(world=args.world, seed=args.seed, leader=args.leader,
                                   **noise_settings(args)), args.sets, "loomlab gap")
    out = check_output_dir(args.out, "--out")
    report, results = gap_report(config)
    atomic_write_text(out / "gap.json", json.dumps(report, indent=1))
    png = out / "gap.png"
    with atomic_path(png) as tmp:
        plot_arms(results, tmp)
    n = report["odometry_noise"] or {}
    lines = [
        f"seed {report['seed']}: odometry heading bias {n.get('omega_bias', 0.0):+.3f} rad/s, "
        f"speed scale {n.get('v_scale', 0.0):+.1%}",
    ]
    for arm in results:
        line = (f"  {arm:<7} {report[f'outcome_{arm}']:<14} min clearance "
                f"{report[f'min_clearance_m_{arm}']:.2f} m")
        if arm != "truth":
            suffix = "" if arm == "vision" else f"_{arm}"
            share = report[f"vision_share_{arm}"]
            line += (f", deviation from truth mean {report[f'mean_dev_m{suffix}']:.3f} m, max "
                     f"{report[f'max_dev_m{suffix}']:.3f} m up to the goal line (whole run "
                     f"{report[f'mean_dev_m_whole{suffix}']:.3f}, "
                     f"{report[f'max_dev_m_whole{suffix}']:.3f} m), vision_share "
                     f"{'-' if share is None else f'{share:.2f}'}")
        lines.append(line)
    lines += tau_error_lines(report)
    lines.append(f"wrote {out / 'gap.json'} and {png}")
    print("\n".join(lines))  # noqa: T201 - command output
    return 0
