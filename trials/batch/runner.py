"""``run_batch``: many trials through a backend, each result written as it arrives.

Output folder ``DIR``::

    DIR/trials/<id>/result.json   one per finished trial (row, labels, settings, metrics, path)
    DIR/trials.csv                one row per trial of this batch, in config order
    DIR/summary.csv               one row per configuration (success rate and Wilson interval,
                                  collisions, deviation from truth, tau error, RTF)
    DIR/robustness_<key>.png      success rate and deviation against each swept key

A trial's id is a hash of its settings (:func:`trials.batch.task.trial_id`), so rerunning a
batch, or a larger one, skips every trial that already has a ``result.json`` (failed ones too,
unless ``retry_failed``). Each ``result.json`` is written under a temporary name and renamed,
so a trial killed mid-write never looks complete; the tables are rewritten the same way after
every batch, including one stopped by Ctrl-C (which keeps every finished trial).
"""

from __future__ import annotations

import json
import logging
import math
import os
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from contract.files import atomic_write_text
from trials.batch import summary as tables
from trials.batch.task import ROW_FIELDS, trial_id
from trials.sim.config import TrialConfig, trial_settings

log = logging.getLogger(__name__)

Progress = Callable[[int, int, int, int], None]  # (done, failed, total, skipped)


class BatchError(ValueError):
    """A batch that cannot start; the message names the setting and why."""


@dataclass
class BatchResult:
    """What a batch produced: per-trial rows, per-configuration summary, the swept keys."""

    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    keys: list[str]
    out: Path | None = None
    ran: int = 0
    skipped: int = 0
    files: list[Path] = field(default_factory=list)

    def table(self) -> str:
        """The printed summary table."""
        return tables.table(self.summary, self.keys)


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def derive_labels(configs: Sequence[TrialConfig]) -> list[dict[str, Any]]:
    """Labels for configs given without them: the settings that differ between them."""
    flats = [_flat(trial_settings(c, c.supervisor)) for c in configs]
    keys = [k for k in flats[0] if k != "seed"
            and len({json.dumps(f.get(k), default=str) for f in flats}) > 1]
    return [{**{k: f.get(k) for k in keys}, "seed": c.seed}
            for f, c in zip(flats, configs, strict=True)]


def check_configs(configs: Sequence[TrialConfig], labels: Sequence[dict[str, Any]]) -> None:
    """Check each distinct configuration (seeds aside) as its trials would before their physics
    (:func:`trials.sim.trial.check_config`: the world, the rover's fit at the scale, the
    perceptions and controllers), so a bad setting stops the batch before any trial starts.

    Raises:
        BatchError: naming the configuration by its labels (``world=nope: unknown world ...``).
    """
    from trials.sim.trial import check_config

    seen: set[str] = set()
    for config, lb in zip(configs, labels, strict=True):
        key = json.dumps({**trial_settings(config, config.supervisor), "seed": None},
                         sort_keys=True, default=str)  # the settings but the seed
        if key in seen:
            continue
        seen.add(key)
        try:
            check_config(config)
        except (ValueError, OSError) as exc:
            shown = ", ".join(f"{k}={v}" for k, v in lb.items() if k != "seed")
            msg = str(exc)
            if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
                msg = f"{exc.filename}: {exc.strerror}"
            raise BatchError(f"{shown or 'the batch settings'}: {msg}") from None


#: the largest result.json read back when a batch resumes (bytes); a larger one is damage
MAX_RESULT_BYTES = 16 << 20


def _stored_row(f: Path) -> dict[str, Any] | None:
    """The row of a finished trial's ``result.json`` (without its labels), or None when there
    is none. A file that cannot be read as one (cut short, edited, not JSON) is logged and
    its trial runs again, replacing it; a folder in its place is refused."""
    if not f.exists() and not f.is_symlink():
        return None
    if not f.is_file():
        raise BatchError(f"{f}: is not a file (a finished trial's result); remove it to run "
                         "the trial again")
    try:
        if f.stat().st_size > MAX_RESULT_BYTES:
            raise ValueError(f"over {MAX_RESULT_BYTES} bytes")
        saved = json.loads(f.read_text(encoding="utf-8"))
        row, labels = saved["row"], saved["labels"]
        if not (isinstance(row, dict) and isinstance(labels, dict)):
            raise ValueError("no row and labels")
        problem = _row_problem(row)
        if problem:
            raise ValueError(problem)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, RecursionError) as exc:
        log.warning("%s: not a trial's result (%s); the trial runs again", f, exc)
        return None
    return {k: v for k, v in row.items() if k not in labels}


def _row_problem(row: dict[str, Any]) -> str | None:
    """What makes ``row`` no trial's row (:func:`trials.batch.task.run_trial`'s fields and
    types), or None."""
    def number(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool)

    missing = [k for k in ROW_FIELDS if k not in row]
    if missing:
        return f"no field {', '.join(missing)}"
    if row["status"] not in ("ok", "failed") or not isinstance(row["error"], str):
        return f"status {row['status']!r}, error {row['error']!r}"
    if row["status"] == "failed":
        return None
    checks = {"outcome": isinstance(row["outcome"], str),
              "success": isinstance(row["success"], bool),
              "collisions": isinstance(row["collisions"], int)
              and not isinstance(row["collisions"], bool),
              **{k: number(row[k]) and math.isfinite(row[k])
                 for k in ("time_s", "mean_dev_m", "max_dev_m", "rtf", "wall_s")},
              **{k: row[k] is None or number(row[k])
                 for k in ("min_clearance_m", "tau_median_rel_err", "vision_share")}}
    bad = [k for k, ok in checks.items() if not ok]
    return f"field {bad[0]} is {row[bad[0]]!r}" if bad else None


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, default=str))


def _backend(name: str, workers: int | None, address: str | None) -> Any:
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise BatchError(f"workers must be an integer >= 1, got {workers!r}")
    if name == "local":
        if address:
            raise BatchError("--address is for the ray backend (--backend ray)")
        from trials.batch.local import LocalBackend

        return LocalBackend(workers)
    if name == "ray":
        from trials.batch.ray_backend import RayBackend

        return RayBackend(workers, address)
    raise BatchError(f"backend must be local or ray, got {name!r}")


def run_batch(configs: Sequence[TrialConfig], backend: str | Any = "local", *,
              workers: int | None = None, out: str | os.PathLike | None = None,
              address: str | None = None, labels: Sequence[dict[str, Any]] | None = None,
              progress: Progress | None = None, retry_failed: bool = False,
              plots: bool = True) -> BatchResult:
    """Run every config (see the module docstring) and return rows and summary.

    Args:
        configs: the trials (picklable: factories as ``"module:factory"`` specs).
        backend: ``"local"`` (process pool over the cores), ``"ray"``, or a backend object.
        workers: parallel trials (local default: the machine's cores; ray default: the
            cluster's CPUs, or the cores for a local Ray).
        out: output folder; ``None`` keeps everything in memory (no resume).
        address: Ray cluster address (``ray`` backend; default ``RAY_ADDRESS`` or a local Ray).
        labels: per config, the ``{key: value}`` that identifies its configuration (seed
            included); default: the settings that differ between the configs.
        progress: called as ``progress(done, failed, total, skipped)`` before the first
            and after each trial (``total``: trials to run; ``skipped``: already done).

    Raises:
        BatchError: no configs, unpicklable or duplicate configs, a configuration a trial
            would refuse (:func:`check_configs`), a bad backend or workers.
        KeyboardInterrupt: after writing every finished result and the tables.
    """
    configs = list(configs)
    if not configs:
        raise BatchError("the batch has no trials (empty seed range or no configs)")
    labels = [dict(lb) for lb in labels] if labels is not None else derive_labels(configs)
    if len(labels) != len(configs):
        raise BatchError(f"{len(labels)} labels for {len(configs)} configs")
    keys = [k for k in labels[0] if k != "seed"]
    try:
        ids = [trial_id(c) for c in configs]
        pickle.dumps(configs)
    except (pickle.PicklingError, AttributeError, TypeError) as exc:
        raise BatchError(f"batch configs must be picklable (give factories as "
                         f"'module:factory' specs): {exc}") from None
    if len(set(ids)) != len(ids):
        raise BatchError("two trials of the batch have identical settings")
    check_configs(configs, labels)
    runner = _backend(backend, workers, address) if isinstance(backend, str) else backend
    root = Path(out) if out is not None else None
    rows: dict[str, dict[str, Any]] = {}
    if root is not None:
        for tid, lb in zip(ids, labels, strict=True):
            row = _stored_row(root / "trials" / tid / "result.json")
            if row is not None and (row["status"] == "ok" or not retry_failed):
                rows[tid] = {"id": tid, **lb, **row}  # labelled as in this batch
    todo = [(tid, c) for tid, c in zip(ids, configs, strict=True) if tid not in rows]
    by_id = {tid: (lb, c) for tid, lb, c in zip(ids, labels, configs, strict=True)}
    skipped, failed = len(rows), 0
    if todo and hasattr(runner, "start"):
        runner.start()  # a backend that cannot start fails before any trial
    t0 = time.perf_counter()
    stream = runner.run(todo)
    try:
        if progress is not None:
            progress(0, 0, len(todo), skipped)
        for n, (tid, row) in enumerate(stream, start=1):
            lb, config = by_id[tid]
            detail = row.pop("detail", {})
            row = {"id": tid, **lb, **row}
            rows[tid] = row
            failed += row["status"] != "ok"
            if row["status"] != "ok":
                log.warning("trial %s failed: %s", tid, row["error"])
            if root is not None:
                _write_json(root / "trials" / tid / "result.json",
                            {"row": row, "labels": lb,
                             "settings": trial_settings(config, config.supervisor), **detail})
            if progress is not None:
                progress(n, failed, len(todo), skipped)
    finally:
        if hasattr(stream, "close"):
            stream.close()  # the backend stops its running trials
        if hasattr(runner, "stop"):
            runner.stop()
        ordered = [rows[tid] for tid in ids if tid in rows]
        summary = tables.summarize(ordered, keys)
        result = BatchResult(ordered, summary, keys, root, len(rows) - skipped, skipped)
        if root is not None and ordered:
            result.files = _write_tables(result, plots)
        log.info("batch: %d trials run, %d skipped, %.1f s", result.ran, skipped,
                 time.perf_counter() - t0)
    return result


def _write_tables(result: BatchResult, plots: bool) -> list[Path]:
    root = result.out
    assert root is not None
    files = [tables.write_csv(root / "trials.csv", result.rows,
                              tables.trial_columns(result.keys)),
             tables.write_csv(root / "summary.csv", result.summary,
                              tables.summary_columns(result.keys))]
    if plots and result.keys:
        from trials.batch.plots import robustness_curves

        files += robustness_curves(result.summary, result.keys, root)
    return files
