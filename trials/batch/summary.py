"""Tables of a batch: one row per trial (``trials.csv``) and one per configuration
(``summary.csv`` and the printed table).

A configuration's success rate is over its completed trials (``status = ok``); trials that
failed to run (an exception, a dead worker) are counted in ``failed`` and kept out of the rate,
as they measured nothing. The 95 % interval is Wilson's score interval, from
``scipy.stats.binomtest(k, n).proportion_ci(0.95, method="wilson")``:
``(p + z²/2n ± z √(p(1-p)/n + z²/4n²)) / (1 + z²/n)`` with ``z = 1.96`` (docs/math.md).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from contract.files import atomic_path
from trials.batch.task import ROW_FIELDS

SUMMARY_FIELDS = ("trials", "ok", "failed", "successes", "success_rate", "success_lo",
                  "success_hi", "collisions", "mean_dev_m", "max_dev_m",
                  "tau_median_rel_err", "rtf")


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (NaNs for ``n = 0``)."""
    if n == 0:
        return math.nan, math.nan
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _mean(values: list[Any]) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def summarize(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """One summary row per distinct value of ``keys`` (seed excluded), in first-seen order."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(repr(row.get(k)) for k in keys), []).append(row)
    out = []
    for members in groups.values():
        ok = [r for r in members if r["status"] == "ok"]
        wins = sum(bool(r["success"]) for r in ok)
        lo, hi = wilson_interval(wins, len(ok))
        devs = [r["max_dev_m"] for r in ok if r["max_dev_m"] is not None]
        out.append({
            **{k: members[0].get(k) for k in keys},
            "trials": len(members), "ok": len(ok), "failed": len(members) - len(ok),
            "successes": wins, "success_rate": wins / len(ok) if ok else math.nan,
            "success_lo": lo, "success_hi": hi,
            "collisions": sum(int(r["collisions"] or 0) for r in ok),
            "mean_dev_m": _mean([r["mean_dev_m"] for r in ok]),
            "max_dev_m": max(devs) if devs else None,
            "tau_median_rel_err": _mean([r["tau_median_rel_err"] for r in ok]),
            "rtf": _mean([r["rtf"] for r in ok]),
        })
    return out


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    """``rows`` as CSV, written under a temporary name and renamed (atomic)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c)) for c in columns])
    return path


def trial_columns(keys: Sequence[str]) -> list[str]:
    """Columns of ``trials.csv``."""
    return ["id", *keys, "seed", *ROW_FIELDS]


def summary_columns(keys: Sequence[str]) -> list[str]:
    """Columns of ``summary.csv``."""
    return [*keys, *SUMMARY_FIELDS]


def table(summary: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """The printed table: one line per configuration."""
    head = [*keys, "n", "failed", "success", "95% CI", "collisions", "mean dev m",
            "max dev m", "tau err", "RTF"]
    lines = []
    for s in summary:
        rate = s["success_rate"]
        lines.append([*(_cell(s[k]) for k in keys), str(s["ok"]), str(s["failed"]),
                      "-" if math.isnan(rate) else f"{rate:.0%}",
                      "-" if math.isnan(s["success_lo"])
                      else f"{s['success_lo']:.0%}-{s['success_hi']:.0%}",
                      str(s["collisions"]),
                      *("-" if s[k] is None else f"{s[k]:.3f}"
                        for k in ("mean_dev_m", "max_dev_m", "tau_median_rel_err")),
                      "-" if s["rtf"] is None else f"{s['rtf']:.2f}"])
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join([fmt.format(*head), *(fmt.format(*r) for r in lines)])
