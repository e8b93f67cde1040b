"""``loomlab stats PATHS.csv``: the paper's path statistics on a user's own trajectories
(CSV ``id, t, x, y``), as ``stats.json`` and figures."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

log = logging.getLogger(__name__)


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab stats``."""
    parser.add_argument("paths", type=Path, metavar="PATHS.csv",
                        help="trajectories: CSV with columns id, t, x, y (s, m)")
    parser.add_argument("--world", default=None,
                        help="draw the figures over this world's map (default: plain axes)")
    parser.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                        help="emergence window of the Poisson tests (default: first to last)")
    parser.add_argument("--rate", type=float, default=None,
                        help="Poisson rate to test in 1/s (default: estimated)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--out", type=Path, default=Path("out/stats"),
                        help="output folder (out/stats)")


def _check_window_holds(window: tuple[float, float], times: list[float], paths: str) -> None:
    """Refuse a ``--window`` that holds none of the tracks' emergence times; warn when it
    reaches so far past them that a Poisson process at the rate inside would almost never
    leave such an empty end (probability below 1e-3): a window longer than the observations."""
    t0, t1 = window
    inside = sorted(t for t in times if t0 <= t <= t1)
    shown = f"--window [{t0:g}, {t1:g}] s"
    if not inside:
        raise ValueError(f"{shown} holds none of the {len(times)} emergence times of {paths} "
                         f"({min(times):g} to {max(times):g} s)")
    rate = len(inside) / (t1 - t0)
    for end, gap in (("start", inside[0] - t0), ("end", t1 - inside[-1])):
        chance = math.exp(-rate * gap)  # P(no emergence in a stretch of this length)
        if chance < 1e-3:
            log.warning("%s: its %s holds no emergence for %.4g s, which a Poisson process at "
                        "the window's rate %.4g/s leaves with probability %.1e; the tests take "
                        "the whole window as observed", shown, end, gap, rate, chance)


def run(args: argparse.Namespace) -> int:
    from contract.checks import check_number
    from pathstats.emergence import check_span
    from pathstats.report import left_out_text
    from pathstats.tracks import read_tracks
    from trials.population.emergence import check_window
    from trials.population.pipeline import write_stats

    tracks = read_tracks(args.paths)
    window = check_window(tuple(args.window), "--window") if args.window is not None else None
    first = [tr.emergence for tr in tracks]
    if window is None:  # the emergence statistics' window: first to last track
        check_span(min(first), max(first), f"{args.paths}: emergence times (first to last "
                   "track; --window picks part)")
    else:
        _check_window_holds(window, first, args.paths)
    if args.rate is not None:
        check_number("--rate (1/s)", args.rate, gt=0)
    from trials.cli.outputs import check_output_dir

    check_output_dir(args.out, "--out")
    world = None
    if args.world is not None:
        from worlds.loader import load_world
        world = load_world(args.world)
    s = write_stats(args.out, tracks, world=world, window=window, rate=args.rate,
                    figures=not args.no_figures)
    r = {k: ("n/a" if v["r"] is None else f"{v['r']:+.3f}") for k, v in s["correlations"].items()}
    g = s["groups"]
    left = left_out_text(s["left_out"], s["settings"]["x_range_m"][0])
    lines = [f"{len(tracks)} trajectories in {args.paths}, {s['trajectories']} reach the "
             f"analysed x range" + (f" ({left})" if left else "") + f"; pairs {s['pairs']}, "
             "classes " + ", ".join(f"{k} {v}" for k, v in s["classes"].items()),
             s["mean_path"]["message"] or (f"ellipses at {s['mean_path']['steps']} steps, mean "
                                           f"major semi-axis {s['mean_path']['major_mean_m']:.3f}"
                                           " m"),
             "G2 - G1 mean y: " + ("n/a" if g["G2_minus_G1_mean_y_m"] is None
                                   else f"{g['G2_minus_G1_mean_y_m']:+.3f} m"),
             f"R: window {r['window']}, mean y {r['mean_y']}, route {r['route']}",
             f"wrote {args.out}/stats.json" + ("" if args.no_figures else " and the figures")]
    print("\n".join(lines))  # noqa: T201 - command output
    return 0
