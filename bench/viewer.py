"""Cost of live MeshCat viewing to a trial's real-time factor.

Runs the same trial (same seed) with and without a live :class:`trials.viewer.MeshcatViewer`
(its own MeshCat server subprocess on 127.0.0.1, updates at most 30 per wall-clock second),
alternating, ``REPEATS`` times each, and compares the median real-time factors:

    overhead_frac = 1 - rtf_with_viewer / rtf_without_viewer

for the main job's configuration (vision in the loop, 320x240, 30 Hz camera, 240 Hz physics,
as ``loomlab run``) and for a fast truth-perception trial with a leader (no rendering, where
the viewer's share is largest). ``viewer_busy_frac`` is the wall time spent inside the viewer's
methods during the trial loop (not its start: server and world meshes, ~0.5 s before the
loop) over the loop's wall time (less noisy than the difference of two runs).

Prints one JSON line. Target: overhead_frac <= 0.10.
"""

from __future__ import annotations

import json
import logging
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from trials.trial import Trial, TrialConfig  # noqa: E402
from trials.viewer import MeshcatViewer  # noqa: E402

REPEATS = 3


def run(config: TrialConfig, view: bool) -> tuple[float, float, int, float]:
    """(rtf, viewer busy fraction, viewer updates, loop wall s) of one trial."""
    viewer = MeshcatViewer() if view else None
    result = Trial(config, sinks=[viewer] if viewer else []).run()
    if viewer is not None and viewer.failed is not None:
        raise RuntimeError(f"the viewer failed: {viewer.failed}")
    busy = (viewer.busy_s - viewer.start_s) / result.wall_s if viewer else 0.0
    return float(result.metrics["rtf"]), busy, viewer.updates if viewer else 0, result.wall_s


def measure(config: TrialConfig) -> dict[str, float]:
    base, viewed, busy, rate = [], [], [], []
    for _ in range(REPEATS):
        base.append(run(config, False)[0])
        rtf, b, updates, wall = run(config, True)
        viewed.append(rtf)
        busy.append(b)
        rate.append(updates / wall)
    rtf0, rtf1 = statistics.median(base), statistics.median(viewed)
    return {"rtf_without": round(rtf0, 3), "rtf_with": round(rtf1, 3),
            "overhead_frac": round(1.0 - rtf1 / rtf0, 4),
            "viewer_busy_frac": round(statistics.median(busy), 4),
            "updates_per_s": round(statistics.median(rate), 1)}


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    main_job = TrialConfig(perception="vision", timeout_s=12.0, seed=0)
    fast = TrialConfig(perception="truth", leader=True, timeout_s=12.0, seed=0)
    m, f = measure(main_job), measure(fast)
    out = {"overhead_frac": m["overhead_frac"], "viewer_busy_frac": m["viewer_busy_frac"],
           "rtf_without": m["rtf_without"], "rtf_with": m["rtf_with"],
           "updates_per_s": m["updates_per_s"],
           "overhead_frac_truth": f["overhead_frac"],
           "viewer_busy_frac_truth": f["viewer_busy_frac"],
           "rtf_without_truth": f["rtf_without"], "rtf_with_truth": f["rtf_with"],
           "updates_per_s_truth": f["updates_per_s"],
           "repeats": REPEATS, "target_overhead_frac": 0.10}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
