"""How much a replay's time-to-transit moves when the frames change by a grey level.

Runs one 2 s vision trial in the corridor at 40 Hz, then replays its raw frames from an MCAP
ROS 2 bag with a fraction of the pixel values (per pixel and channel, seeded) changed by -1 or
+1 grey level, and prints, per fraction, the median relative time-to-transit difference
against the trial's own percepts over the landmarks the images measured in both
(``median_rel_tau_diff_<fraction>``). A JPEG at quality 90 changes nearly every value by a
grey level or two: this is the dose-response behind JPEG's replay difference
(docs/recording.md, "ROS bags").

    .venv/bin/python bench/replay_sensitivity.py
"""

from __future__ import annotations

import json
import logging
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from rosbag_helpers import simulate, tau_differences, write_run  # noqa: E402

from trials.recording.rosbag_replay import replay_bag  # noqa: E402

FRACTIONS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)


def main() -> None:
    logging.disable(logging.WARNING)  # the default-mount warning of every replay
    out: dict[str, float | int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        run, _ = simulate(Path(tmp) / "trial_bag")
        for frac in FRACTIONS:
            rng = np.random.default_rng(1)

            def perturb(rgb: np.ndarray, frac: float = frac,
                        rng: np.random.Generator = rng) -> np.ndarray:
                changed = rng.random(rgb.shape) < frac
                step = rng.integers(0, 2, rgb.shape) * 2 - 1
                return np.clip(rgb.astype(int) + changed * step, 0, 255).astype(np.uint8)

            bag = write_run("mcap", Path(tmp) / f"p{frac:g}", run, "rgb8",
                            frames_through=perturb)
            res = replay_bag(bag, Path(tmp) / f"p{frac:g}.csv", world="bamberger-corridor")
            rel, n_trial, _ = tau_differences(run, res.percepts)
            out[f"median_rel_tau_diff_{frac:g}"] = float(f"{np.median(rel):.3g}")
            out[f"measured_both_{frac:g}"] = len(rel)
        out["measured_trial"] = n_trial
    print(json.dumps(out))


if __name__ == "__main__":
    main()
