"""Where a trial's time goes: each stage's milliseconds per control tick, median and p95.

A control tick is one camera frame per vehicle with a camera. The stages are the loop's
(:data:`trials.sim.stepping.STAGES`): ``render`` (the cameras, with their noise), ``vision``
(the perceivers), ``control`` (controllers and wheel commands), ``physics`` (the physics steps
to the next tick) and ``sinks`` (recording, video, viewer; with the background sinks of
``loomlab run`` only the hand-over, and any wait for a full queue). ``other`` is the rest of
the wall time (logging, metrics, Python), spread evenly over the ticks.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def stage_stats(result: Any) -> dict[str, dict[str, float]]:
    """``stage -> {"median_ms", "p95_ms", "mean_ms", "share"}`` per control tick of a
    :class:`trials.sim.config.TrialResult` (``share``: of the wall time)."""
    ticks = result.tick_timing
    n = max((len(v) for v in ticks.values()), default=0)
    out: dict[str, dict[str, float]] = {}
    wall = float(result.wall_s)
    for stage, values in ticks.items():
        ms = 1e3 * np.asarray(values, float)
        out[stage] = {"median_ms": float(np.median(ms)) if n else 0.0,
                      "p95_ms": float(np.percentile(ms, 95)) if n else 0.0,
                      "mean_ms": float(ms.mean()) if n else 0.0,
                      "share": float(ms.sum() / 1e3 / wall) if wall > 0 else 0.0}
    rest = wall - sum(float(np.sum(v)) for v in ticks.values())
    out["other"] = {"median_ms": 1e3 * rest / n if n else 0.0, "p95_ms": float("nan"),
                    "mean_ms": 1e3 * rest / n if n else 0.0,
                    "share": rest / wall if wall > 0 else 0.0}
    return out


def overhead_ms(result: Any) -> tuple[float, float]:
    """What the loop spends beside rendering and vision, per control tick: ``(ms, ratio)``,
    ``ratio`` being that time over the render stage's (physics, control, sinks and the loop's
    own work; ``bench/loop.py``'s ``overhead_over_render``, whose target is 0.25). The ratio
    is NaN when nothing was rendered."""
    ticks = result.tick_timing
    n = max((len(v) for v in ticks.values()), default=0)
    render = float(np.sum(ticks.get("render", ())))
    vision = float(np.sum(ticks.get("vision", ())))
    rest = float(result.wall_s) - render - vision
    return (1e3 * rest / n if n else 0.0), (rest / render if render > 0 else float("nan"))


def profile_table(result: Any) -> str:
    """The stage table ``loomlab run --profile`` prints."""
    stats = stage_stats(result)
    n = max((len(v) for v in result.tick_timing.values()), default=0)
    lines = [f"time per control tick ({n} ticks, {result.wall_s:.2f} s wall, real-time factor "
             f"{result.metrics.get('rtf', 0.0):.2f})",
             f"{'stage':<10}{'median ms':>11}{'p95 ms':>9}{'share':>8}"]
    for stage, s in stats.items():
        p95 = "" if stage == "other" else f"{s['p95_ms']:.2f}"
        lines.append(f"{stage:<10}{s['median_ms']:>11.2f}{p95:>9}{s['share']:>8.1%}")
    ms, ratio = overhead_ms(result)
    if np.isfinite(ratio):  # something was rendered
        lines.append(f"beside render and vision: {ms:.2f} ms per tick, {ratio:.2f} of the "
                     f"render stage")
    return "\n".join(lines)
