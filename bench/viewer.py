"""Cost of live MeshCat viewing to a trial's real-time factor.

Runs the same trial (same seed, so the same steps) with and without a live
:class:`trials.viewer.MeshcatViewer` (its own MeshCat server subprocess on 127.0.0.1, at most
30 updates per wall-clock second, each one asynchronous request), for two configurations:

- the main job's (``loomlab run``): vision in the loop, 320x240, 30 Hz camera, 240 Hz physics;
- a fast truth-perception trial with a leader (no rendering, about 7x real time), where the
  viewer's share is largest (``*_truth``).

Each pair of runs (one with, one without the viewer, in alternating order) runs back to back,
so slow changes of the load other engineers put on this machine cancel; the figures are medians
over the pairs:

- ``overhead_frac = 1 - rtf_with / rtf_without`` (median of the pairs' ratios);
- ``viewer_busy_frac``: wall time inside the viewer's methods during the loop over the loop's
  wall time (the part of the cost that does not depend on the other runs);
- ``updates_per_s``: live updates the viewer sent per wall-clock second.

Prints one JSON line. Target: overhead_frac <= 0.10.
"""

from __future__ import annotations

import json
import logging
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from trials.sim.trial import Trial, TrialConfig  # noqa: E402
from trials.viewer import MeshcatViewer  # noqa: E402


def run(config: TrialConfig, view: bool) -> dict[str, float]:
    """One trial: its rtf and the viewer's figures."""
    viewer = MeshcatViewer() if view else None
    result = Trial(config, sinks=[viewer] if viewer else []).run()
    out = {"rtf": float(result.metrics["rtf"]), "busy": 0.0, "rate": 0.0}
    if viewer is not None:
        if viewer.failed is not None:
            raise RuntimeError(f"the viewer failed: {viewer.failed}")
        out["busy"] = (viewer.busy_s - viewer.start_s) / result.wall_s
        out["rate"] = viewer.updates / result.wall_s
    return out


def measure(config: TrialConfig, pairs: int) -> dict[str, float]:
    ratios, base, viewed, busy, rate = [], [], [], [], []
    for i in range(pairs):
        order = (False, True) if i % 2 == 0 else (True, False)
        r = {view: run(config, view) for view in order}
        ratios.append(r[True]["rtf"] / r[False]["rtf"])
        base.append(r[False]["rtf"])
        viewed.append(r[True]["rtf"])
        busy.append(r[True]["busy"])
        rate.append(r[True]["rate"])
    med = statistics.median
    return {"overhead_frac": round(1.0 - med(ratios), 4),
            "viewer_busy_frac": round(med(busy), 4),
            "rtf_without": round(med(base), 3), "rtf_with": round(med(viewed), 3),
            "updates_per_s": round(med(rate), 1), "pairs": pairs}


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    main_job = measure(TrialConfig(perception="vision", timeout_s=5.0, seed=0), pairs=6)
    fast = measure(TrialConfig(perception="truth", leader=True, timeout_s=12.0, seed=0),
                   pairs=10)
    out = dict(main_job)
    out.update({f"{k}_truth": v for k, v in fast.items()})
    out.update({"target_overhead_frac": 0.10})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
