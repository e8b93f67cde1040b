"""``loomlab gap``: the sim-to-real gap of one seed (truth, vision and blind perception)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from trials.analysis.figures import plot_arms
from trials.analysis.gap import gap_report
from trials.cli.outputs import atomic_path, atomic_write_text, check_output_dir
from trials.cli.run import add_noise_arguments, noise_settings
from trials.sim.trial import TrialConfig


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab gap``."""
    d = TrialConfig()
    parser.add_argument("--world", default=d.world, help=f"world name or file ({d.world})")
    parser.add_argument("--seed", type=int, default=0, help="seed (0)")
    parser.add_argument("--leader", action=argparse.BooleanOptionalAction, default=False,
                        help="with a leader rover ahead")
    add_noise_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("out/gap"), help="output folder")


def run(args: argparse.Namespace) -> int:
    """Run the three arms, print the report, write gap.json and gap.png."""
    out = check_output_dir(args.out, "--out")
    report, results = gap_report(TrialConfig(world=args.world, seed=args.seed,
                                             leader=args.leader, **noise_settings(args)))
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
    lines.append("time-to-transit errors of the vision arm by primitive (measured landmarks, "
                 "0.3 s < tau < 5 s):")
    for prim, e in report.get("tau_errors_by_primitive", {}).items():
        lines.append(f"  {prim:<14} n={e['n']:<5} median {e['median_rel_err']:.3f}  "
                     f"p90 {e['p90_rel_err']:.3f}")
    lines.append(f"wrote {out / 'gap.json'} and {png}")
    print("\n".join(lines))  # noqa: T201 - command output
    return 0
