"""``loomlab gap``: the sim-to-real gap of one seed (truth against vision perception)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from trials.figures import plot_trajectory
from trials.gap import gap_report
from trials.trial import TrialConfig


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab gap``."""
    d = TrialConfig()
    parser.add_argument("--world", default=d.world, help=f"world name or file ({d.world})")
    parser.add_argument("--seed", type=int, default=0, help="seed (0)")
    parser.add_argument("--leader", action=argparse.BooleanOptionalAction, default=False,
                        help="with a leader rover ahead")
    parser.add_argument("--out", type=Path, default=Path("out/gap"), help="output folder")


def run(args: argparse.Namespace) -> int:
    """Run both trials, print the report, write gap.json and gap.png."""
    report, truth, vision = gap_report(TrialConfig(world=args.world, seed=args.seed,
                                                   leader=args.leader))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "gap.json").write_text(json.dumps(report, indent=1))
    png = plot_trajectory(vision, out / "gap.png", extra={"truth path": truth.path()})
    lines = [
        f"seed {report['seed']}: truth {report['outcome_truth']}, vision "
        f"{report['outcome_vision']}",
        f"lateral deviation of the vision path from the truth path: mean "
        f"{report['mean_dev_m']:.3f} m, max {report['max_dev_m']:.3f} m",
        "time-to-transit errors by primitive (measured landmarks, 0.3 s < tau < 5 s):",
    ]
    for prim, e in report["tau_errors_by_primitive"].items():
        lines.append(f"  {prim:<14} n={e['n']:<5} median {e['median_rel_err']:.3f}  "
                     f"p90 {e['p90_rel_err']:.3f}")
    lines.append(f"wrote {out / 'gap.json'} and {png}")
    print("\n".join(lines))  # noqa: T201 - command output
    return 0
