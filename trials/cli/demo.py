"""``loomlab demo``: :mod:`trials.analysis.demo` with its arguments and output folder checked
before it simulates (:mod:`trials.cli.outputs`)."""

from __future__ import annotations

import argparse
import math

from trials.analysis import demo
from trials.analysis.demo import DT_S  # noqa: F401 - the demo's time step (s)
from trials.cli.outputs import check_output_dir

register = demo.register

#: The shortest and longest run the demo draws (s).
DURATION_RANGE_S = (1.0, 3600.0)


def run(args: argparse.Namespace) -> int:
    """Check ``--duration``, ``--speed``, ``--k`` and ``--out``, then run the demo."""
    lo, hi = DURATION_RANGE_S
    if not (math.isfinite(args.duration) and lo <= args.duration <= hi):
        raise ValueError(f"--duration must be in [{lo:g}, {hi:g}] s, got {args.duration:g}")
    if not (math.isfinite(args.speed) and 0 < args.speed <= 100):
        raise ValueError(f"--speed must be in (0, 100] m/s, got {args.speed:g}")
    demo.check_gain(args.k, args.speed)
    check_output_dir(args.out, "--out")
    return demo.run(args)
