"""``loomlab population``: a population emerging as a Poisson process (or at given times), its
trajectories as CSV, the statistics as JSON and the paper-style figures over the corridor map."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from trials.population.emergence import PAPER_RATE, PAPER_WINDOW, read_times


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab population``."""
    parser.add_argument("--world", default="bamberger-corridor",
                        help="world name or file (bamberger-corridor)")
    # --rate, --window, --vehicles and --select default to None so that run() can tell an
    # option given with a mode that does not use it (a one-line error) from one left out
    parser.add_argument("--rate", type=float, default=None,
                        help=f"Poisson emergence rate in 1/s ({PAPER_RATE}; not with --times)")
    parser.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                        help=f"emergence window in s ({PAPER_WINDOW[0]:g} {PAPER_WINDOW[1]:g}; "
                             "truth mode without --times only)")
    parser.add_argument("--times", type=Path, default=None,
                        help="emergence times from a file (one per line, or a CSV column t) "
                             "instead of a Poisson draw (truth mode only)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random draw (0)")
    parser.add_argument("--perception", choices=("truth", "vision"), default="truth",
                        help="truth: kinematic vehicles with exact percepts (default); vision: "
                             "PyBullet rovers with cameras, --vehicles entering at Poisson times")
    parser.add_argument("--vehicles", type=int, default=None,
                        help="rovers of a vision population (4; vision only)")
    parser.add_argument("--select", choices=("goal", "all"), default=None,
                        help="vehicles in the statistics: those that reached the goal (default) "
                             "or all (truth mode only: a vision population's statistics keep "
                             "every rover)")
    add_collision_target(parser)
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="vision only: change a setting of the rovers' vision estimator "
                             "(vision.GROUP.FIELD, e.g. vision.loom.fit_window_s=0.6) or of "
                             "their strategy (supervisor.FIELD), as loomlab run --set")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--out", type=Path, default=Path("out/population"),
                        help="output folder (out/population)")


def add_collision_target(parser: argparse.ArgumentParser) -> None:
    """``--collision-target`` (``loomlab population`` and ``loomlab paper``)."""
    parser.add_argument("--collision-target", choices=("next", "feature"), default="next",
                        help="the collision-course rule's reading: the leader plan's next "
                             "primitive (next, the default) or the feature's own, e.g. "
                             "u_c[pole] (feature); docs/populations.md")


def run(args: argparse.Namespace) -> int:
    """Run the population, write its files and print a summary."""
    from contract.checks import MAX_SEED, check_int, check_number
    from trials.population.emergence import check_expected_count, check_window

    # settings checked before the simulator is imported (a bad one is refused at once)
    _check_combination(args)
    check_int("--seed", args.seed, ge=0, le=MAX_SEED)
    if args.rate is not None:
        check_number("rate (1/s)", args.rate, gt=0)
    if args.window is not None:
        check_window(tuple(args.window), "--window")
    if args.perception == "truth" and args.times is None:
        check_expected_count(PAPER_RATE if args.rate is None else args.rate,
                             PAPER_WINDOW if args.window is None else tuple(args.window))
    if args.perception == "vision":
        return _vision(args)
    args.select = args.select or "goal"
    times = tuple(read_times(args.times).tolist()) if args.times is not None else None
    from trials.cli.outputs import check_output_dir

    check_output_dir(args.out, "--out")
    from pathstats.report import left_out_text
    from trials.population.pipeline import write_population
    from trials.population.truth import PopulationConfig, run_truth_population
    from worlds.loader import load_world

    config = PopulationConfig(rate=PAPER_RATE if args.rate is None else args.rate,
                              window=PAPER_WINDOW if args.window is None else tuple(args.window),
                              seed=args.seed, times=times,
                              collision_target=args.collision_target)
    world = load_world(args.world)
    result = run_truth_population(world, config)
    s = write_population(args.out, result, select=args.select, figures=not args.no_figures)
    e, g, c = s["emergence"], s["groups"], s["correlations"]
    counts = e["counts"]["probabilities"] if e.get("counts") else {}
    fmt = (lambda v, spec="+.3f": "n/a" if v is None else format(v, spec))  # noqa: E731
    lines = [
        f"{s['population']['vehicles']} vehicles in {world.name} "
        f"({', '.join(f'{k} {v}' for k, v in sorted(s['population']['outcomes'].items()))}); "
        f"{s['trajectories']} in the statistics ({args.select})"
        + (f"; {left}" if (left := left_out_text(s["left_out"],
                                                 s["settings"]["x_range_m"][0])) else ""),
        f"emergence: P(0) {fmt(counts.get('P0'), '.3f')}, P(1) {fmt(counts.get('P1'), '.3f')}, "
        f"P(>=2) {fmt(counts.get('P2+'), '.3f')}; KS p = {fmt(e['ks']['p'], '.3f')}",
        f"pairs {s['pairs']}, classes " + ", ".join(f"{k} {v}" for k, v in s["classes"].items()),
        f"G2 - G1: mean y {fmt(g['G2_minus_G1_mean_y_m'])} m, route "
        f"{fmt(g['G2_minus_G1_route_m'])} m",
        "R: window " + fmt(c["window"]["r"]) + ", mean y " + fmt(c["mean_y"]["r"])
        + ", route " + fmt(c["route"]["r"]),
        f"wrote {args.out}/paths.csv, stats.json, switches.json"
        + ("" if args.no_figures else " and mean_path, groups, paths, rate, correlations .png"),
    ]
    if s["mean_path"]["message"]:
        lines.insert(3, s["mean_path"]["message"])
    print("\n".join(lines))  # noqa: T201 - command output
    return 0


def _check_combination(args: argparse.Namespace) -> None:
    """A one-line error for an option the chosen mode would ignore: with ``--times`` the times
    are the emergences (no ``--rate``, no ``--window``); a vision population takes ``--vehicles``
    rovers at Poisson times of ``--rate`` and keeps every one in its statistics (no ``--times``,
    ``--window``, ``--select``); a truth population's count comes from the rate and window or
    the times (no ``--vehicles``)."""
    if args.perception != "vision" and getattr(args, "sets", []):
        raise ValueError("--set applies to --perception vision only (a truth population's "
                         "vehicles have exact percepts)")
    if args.perception == "vision":
        ignored = [name for name in ("times", "window", "select")
                   if getattr(args, name) is not None]
        if ignored:
            raise ValueError(f"{', '.join('--' + n for n in ignored)}: "
                             f"{'applies' if len(ignored) == 1 else 'apply'} to "
                             "--perception truth only (a vision population takes --vehicles "
                             "rovers at Poisson times of --rate and keeps every one)")
        return
    if args.vehicles is not None:
        raise ValueError("--vehicles applies to --perception vision only (a truth "
                         "population's vehicles are its emergences: --rate and --window, or "
                         "--times)")
    if args.times is not None:
        ignored = [name for name in ("rate", "window") if getattr(args, name) is not None]
        if ignored:
            raise ValueError(f"{' and '.join('--' + n for n in ignored)}: not with --times "
                             "(the file's times are the emergences, their window from the "
                             "first to the last)")


def vision_population_settings(args: argparse.Namespace, world: Any) -> dict[str, Any]:
    """The ``TrialConfig`` fields a vision population's options set in ``world`` (the loaded
    ``--world``): the strategy's ``--collision-target`` and the ``--set`` items (``loomlab
    run``'s)."""
    from dataclasses import replace

    from trials.cli.run import with_sets
    from trials.sim.config import TrialConfig, default_supervisor_config

    base = with_sets(TrialConfig(world=args.world), getattr(args, "sets", []),
                     "loomlab population")
    trial: dict[str, Any] = {}
    if base.vision is not None:
        trial["vision"] = base.vision
    supervisor = base.supervisor
    if args.collision_target != "next":
        supervisor = replace(supervisor or default_supervisor_config(world),
                             collision_target=args.collision_target)
    if supervisor is not None:
        trial["supervisor"] = supervisor
    return trial


def _vision(args: argparse.Namespace) -> int:
    from contract.checks import check_int
    from pathstats.report import left_out_text
    from pathstats.tracks import write_tracks
    from trials.analysis.figures import plot_trajectory
    from trials.population.pipeline import write_stats
    from trials.population.vision import MAX_VISION_VEHICLES, run_vision_population
    from worlds.loader import load_world

    world = load_world(args.world)
    args.vehicles = 4 if args.vehicles is None else args.vehicles
    check_int("--vehicles", args.vehicles, ge=1, le=MAX_VISION_VEHICLES)
    args.rate = PAPER_RATE if args.rate is None else args.rate
    from trials.cli.outputs import check_output_dir
    from trials.population.vision import vision_population_config

    trial = vision_population_settings(args, world)
    # every check before the long run: the rovers, their entries and the trial's settings
    vision_population_config(args.vehicles, world=args.world, seed=args.seed, rate=args.rate,
                             **trial)
    check_output_dir(args.out, "--out")
    result, tracks = run_vision_population(args.vehicles, world=args.world, seed=args.seed,
                                           rate=args.rate, **trial)
    out = Path(args.out)
    write_tracks(out / "paths.csv", tracks)
    if not args.no_figures:
        plot_trajectory(result, out / "trajectory.png")
    s = write_stats(out, tracks, world=world, figures=not args.no_figures)  # stats.json last
    outcomes = {n: m["outcome"] for n, m in result.vehicle_metrics.items()}  # in entry order
    follow = {n: sum(m == "u_f[leader]" for m in log.mode) / max(len(log.mode), 1)
              for n, log in result.logs.items()}
    tracked = {tr.id for tr in tracks}
    rovers = ", ".join(f"{n} {o} (following {follow[n]:.0%} of ticks)" if n in tracked
                       else f"{n} {o} (entered too late to move: not in the tracks)"
                       for n, o in outcomes.items())
    lines = [f"{len(outcomes)} vision rovers in {world.name}"
             + ("" if len(tracks) == len(outcomes) else f" ({len(tracks)} in the tracks)")
             + f": {rovers}",
             f"pairs {s['pairs']}, classes " + ", ".join(f"{k} {v}"
                                                       for k, v in s["classes"].items()),
             left_out_text(s["left_out"], s["settings"]["x_range_m"][0]),
             s["mean_path"]["message"],
             f"wrote {out}/paths.csv, stats.json" + ("" if args.no_figures else
                                                     ", trajectory.png and the figures")]
    print("\n".join(line for line in lines if line))  # noqa: T201 - command output
    return 0
