"""``loomlab paper``: the table of the paper's quantitative claims against the simulation
(markdown and JSON), with the ellipse-width-against-noise study beyond the paper."""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

from trials.cli.population import add_collision_target


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab paper``."""
    parser.add_argument("--seeds", type=int, default=10,
                        help="populations to run, 2 to 1000 (10)")
    parser.add_argument("--world", default="bamberger-corridor", help="world (bamberger-corridor)")
    parser.add_argument("--noise", type=float, nargs="*", default=[0.0, 0.03, 0.1],
                        metavar="RAD", help="heading-error std of the ellipse-width study, white "
                                            "and per vehicle (rad; default 0 0.03 0.1; --noise "
                                            "with no value skips the study)")
    parser.add_argument("--noise-seeds", type=int, default=3,
                        help="seeds per noise level, 2 to 1000 (3)")
    add_collision_target(parser)
    parser.add_argument("--out", type=Path, default=Path("out/paper"),
                        help="output folder (out/paper)")


def run(args: argparse.Namespace) -> int:
    from contract.checks import check_int, check_number
    from contract.files import atomic_write_text
    from trials.batch.progress import BatchProgress
    from trials.population.paper import noise_levels, noise_rows, paper_rows, run_seeds, to_markdown
    from trials.population.pipeline import NoVehicleAtGoal
    from worlds.loader import load_world

    check_int("--seeds", args.seeds, ge=2, le=1000)  # a population takes about a second
    check_int("--noise-seeds", args.noise_seeds, ge=2, le=1000)
    for v in args.noise:
        check_number("--noise (rad)", v, ge=0)
    from trials.cli.outputs import check_output_dir

    world = load_world(args.world)
    check_output_dir(args.out, "--out")
    target = {"collision_target": args.collision_target}
    total = args.seeds + len(noise_levels(args.noise)) * args.noise_seeds
    bar = BatchProgress("loomlab paper", unit="populations", failures=False)
    finished = itertools.count(1)

    def done() -> None:
        bar(next(finished), 0, total)

    try:
        runs = run_seeds(world, range(args.seeds), done=done, **target)
        noise = (noise_rows(world, args.noise, range(args.noise_seeds), done=done, **target)
                 if args.noise else [])
    except NoVehicleAtGoal as exc:  # paper analyses the vehicles at the goal (no --select)
        raise ValueError(f"world {world.name!r}: no vehicle of a population reached the goal "
                         f"({exc.counts}); the paper's path statistics are those of the "
                         "vehicles that do") from None
    finally:
        bar.close()  # end the bar's line before any error or the table
    rows = paper_rows(runs)
    md = to_markdown(rows, noise, args.seeds)
    out = Path(args.out)
    atomic_write_text(out / "paper.json", json.dumps({"rows": rows, "noise": noise,
                                                      "runs": runs}, indent=1))
    atomic_write_text(out / "paper.md", md)
    if noise:
        _noise_figure(noise, out / "noise.png")
    print(md + f"\nwrote {out}/paper.md, paper.json" + (", noise.png" if noise else ""))  # noqa: T201
    return 0


def _noise_figure(noise: list[dict], path: Path) -> None:
    from pathstats.figures import grid, save

    fig, axes = grid(1, 6.0, 3.6)
    ax = axes[0]
    for kind, label in (("white", "white noise every tick"), ("bias", "constant per vehicle")):
        rs = [r for r in noise if r["kind"] == kind or (kind == "bias" and r["noise_rad"] == 0)]
        ax.errorbar([r["noise_rad"] for r in rs], [r["major_mean_m"] for r in rs],
                    yerr=[r["major_sd_m"] for r in rs], fmt="o-", capsize=3, label=label)
    ax.legend(fontsize=8)
    ax.set_xlabel("heading error of the percepts, std (rad)")
    ax.set_ylabel("mean major semi-axis (m)")
    ax.set_title("ellipse width against sensor noise")
    ax.grid(True, alpha=0.3)
    save(fig, path)
