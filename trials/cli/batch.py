"""``loomlab batch``: the Cartesian product of swept settings over many seeds, on local
processes or Ray, with per-trial results, a summary table and robustness curves."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from trials.batch.keys import check_batch_size, parse_seeds, parse_set, product, sweep_keys
from trials.batch.plots import first_below
from trials.batch.progress import BatchProgress
from trials.batch.runner import BatchError, run_batch
from trials.cli.outputs import check_output_dir
from trials.sim.config import TrialConfig


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``loomlab batch``."""
    parser.add_argument("--seeds", default="0:10", metavar="START:STOP",
                        help="seeds START..STOP-1, or one seed N (0:10)")
    parser.add_argument("--set", dest="sets", action="append", default=[],
                        metavar="KEY=V1,V2,...",
                        help="sweep a setting over values (repeatable; the batch runs the "
                             "Cartesian product). Keys: any TrialConfig field (speed, world, "
                             "perception, ...), camera.pixel_std, camera.latency_frames, "
                             "camera.file, odometry.v_std, supervisor.safety_radius, ... "
                             "(docs/batch.md)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="trials at a time (default: the machine's cores, or the Ray "
                             "cluster's CPUs)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local processes (default) or Ray tasks (pip install "
                             "'loomlab[ray]')")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="Ray cluster to connect to (default: RAY_ADDRESS, else a local Ray)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the trials that failed in an earlier run")
    parser.add_argument("--no-plots", action="store_true", help="skip the robustness PNGs")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="output folder (trials/<id>/result.json, trials.csv, summary.csv, "
                             "robustness_<key>.png)")


#: a batch of this many trials or more says it is preparing them (about 1 s per 2000 trials)
ANNOUNCE_TRIALS = 5000


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Check every input, run the batch, print the summary table."""
    seeds = parse_seeds(args.seeds)
    sweeps = [parse_set(text) for text in args.sets]
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    n_trials = check_batch_size(len(seeds), sweeps)
    if n_trials >= ANNOUNCE_TRIALS:  # building and checking them takes a while: say so
        sys.stderr.write(f"loomlab batch: preparing {n_trials} trials (their settings, ids and "
                         "stored results) ...\n")
        sys.stderr.flush()
    configs, labels = product(TrialConfig(render_frames=False), sweeps, seeds)
    check_output_dir(args.out, "--out")  # a folder we can write, before any trial
    bar = BatchProgress()
    previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops it as Ctrl-C does
    try:
        result = run_batch(configs, args.backend, workers=args.workers, out=args.out,
                           address=args.address, labels=labels, progress=bar,
                           retry_failed=args.retry_failed, plots=not args.no_plots)
    except KeyboardInterrupt:
        bar.close()
        kept = Path(args.out).is_dir() and any(Path(args.out).glob("trials/*/result.json"))
        sys.stderr.write("loomlab batch: interrupted; " + (
            f"finished trials are kept in {args.out} (rerun the same command to resume)\n"
            if kept else "no trial had finished\n"))
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    bar.close()
    print(result.table())  # noqa: T201 - command output
    for key, values in sweeps:  # the swept numeric keys (a key given one value is fixed)
        if len(set(values)) > 1 and all(isinstance(v, int | float) and not isinstance(v, bool)
                                        for v in values):
            value = first_below(result.summary, key)
            print(f"{key}: success first below 90 % at {value}" if value is not None  # noqa: T201
                  else f"{key}: success at or above 90 % at every swept value")
    failed = sum(r["status"] != "ok" for r in result.rows)
    n = len(result.rows)
    print(f"\n{n} {'trial' if n == 1 else 'trials'} ({result.ran} run, "  # noqa: T201
          f"{result.skipped} already done, "
          f"{failed} failed); outputs:\n" + "\n".join(f"  {p}" for p in result.files))
    if n and failed == n:  # not one trial ran to an outcome: the settings, not the steering
        first = next(r for r in result.rows if r["status"] != "ok")
        raise BatchError(f"every trial failed; the first ({first['id']}): {first['error']}")
    return 0


__all__ = ["register", "run", "sweep_keys"]
