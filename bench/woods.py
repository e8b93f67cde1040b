"""Vision trials on the worlds with woods on either side: successes out of N seeds.

    .venv/bin/python bench/woods.py [--seeds 10] [--worlds NAME ...]

Prints one line per trial and a final JSON line per world with ``successes`` and ``seeds``.
"""

from __future__ import annotations

import sys
from pathlib import Path

# bench/trials.py would shadow the `trials` package: drop this folder from the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import time

from trials.sim.trial import Trial, TrialConfig

WORLDS = ("bamberger-corridor-mirrored", "bamberger-corridor-both-sides")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--worlds", nargs="+", default=list(WORLDS))
    ap.add_argument("--perception", default="vision")
    args = ap.parse_args()
    for world in args.worlds:
        outcomes = []
        t0 = time.perf_counter()
        for seed in range(args.seeds):
            r = Trial(TrialConfig(world=world, seed=seed, perception=args.perception)).run()
            outcomes.append(r.outcome)
            print(f"{world} seed {seed}: {r.outcome} "
                  f"min_clearance {r.metrics['min_clearance_m']:.2f} m", flush=True)
        print(json.dumps({"world": world, "perception": args.perception,
                          "successes": outcomes.count("goal"), "seeds": args.seeds,
                          "outcomes": outcomes,
                          "wall_s": round(time.perf_counter() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()
