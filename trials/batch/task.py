"""One batch trial as a task: run it, measure it, return its row (never raises).

The same function runs in a local worker process and in a Ray task, so both backends give the
same rows. A trial whose subject does not perceive by ``truth`` is compared with a truth run of
the same config and seed (same entry pose and odometry noise): the row's ``mean_dev_m`` and
``max_dev_m`` are its path's lateral deviation from the truth path
(:func:`trials.analysis.gap.lateral_deviation`) over the analysed range up to the goal line
(:func:`trials.analysis.gap.analysed_path`); a truth trial's are 0.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import socket
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import Any

from trials.analysis.gap import analysed_path, lateral_deviation
from trials.sim.config import TrialConfig, trial_settings
from trials.sim.plugins import plugin_file
from trials.sim.trial import Trial
from trials.sim.vehicle import spec_name
from worlds.loader import load_world, world_path

# Columns of trials.csv after the labels, in order.
ROW_FIELDS = ("status", "error", "outcome", "success", "collisions", "time_s",
              "min_clearance_m", "mean_dev_m", "max_dev_m", "tau_median_rel_err",
              "vision_share", "rtf", "wall_s", "host")


def trial_id(config: TrialConfig) -> str:
    """A stable id of a trial's settings and of the files they name: ``s<seed>-<hash>`` (same
    settings and same file contents, same id; :func:`input_files`)."""
    text = json.dumps({"settings": trial_settings(config, config.supervisor),
                       "files": [_digest(p) for p in input_files(config)]},
                      sort_keys=True, default=str)
    return f"s{config.seed:04d}-{hashlib.sha1(text.encode()).hexdigest()[:10]}"


def input_files(config: TrialConfig) -> list[Path]:
    """The files a trial's settings name, whose contents its result depends on: the world
    file (a bundled world's too), the mesh and image files it names, and each vehicle's
    perception and controller plug-in module given as ``file.py:factory`` or
    ``module:factory`` (the module's own file, not what it imports). A file that cannot be
    found is left out (the trial's own checks report it)."""
    out = list(_world_files(str(config.world)))
    for vc in config.vehicle_configs():
        for spec in (vc.perception, vc.controller):
            path = plugin_file(spec)
            if path is not None:
                out.append(path)
    return out


def _stamp(path: Path) -> tuple[str, int, int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return str(path.resolve()), st.st_mtime_ns, st.st_size


def _world_files(world: str) -> tuple[Path, ...]:
    try:
        path = world_path(world)
    except (ValueError, OSError):
        return ()
    stamp = _stamp(path)
    return () if stamp is None else _world_files_at(stamp)


@functools.lru_cache(maxsize=64)
def _world_files_at(stamp: tuple[str, int, int]) -> tuple[Path, ...]:
    """The world file of ``stamp`` (path, mtime, size) and the files it names (cached by the
    stamp, so an edited file is read again)."""
    path = Path(stamp[0])
    try:
        world = load_world(path)
    except (ValueError, OSError):
        return (path,)
    named = [f for solid in world.solids for f in (solid.mesh, solid.texture.image)
             if f is not None]
    return (path, *named)


def _digest(path: Path) -> str | None:
    stamp = _stamp(path)
    return None if stamp is None else _digest_at(stamp)


@functools.lru_cache(maxsize=256)
def _digest_at(stamp: tuple[str, int, int]) -> str | None:
    try:
        return hashlib.sha1(Path(stamp[0]).read_bytes()).hexdigest()
    except OSError:
        return None


def _reference(config: TrialConfig) -> TrialConfig | None:
    """The truth run a trial is compared with (``None`` for a truth trial)."""
    if config.vehicles is None:
        if spec_name(config.perception) == "truth":
            return None
        return replace(config, perception="truth", render_frames=False, overlay=False)
    first = config.vehicles[0]
    if spec_name(first.perception) == "truth":
        return None
    return replace(config, vehicles=(replace(first, perception="truth"),) + config.vehicles[1:],
                   render_frames=False, overlay=False)


def _number(value: Any) -> float | None:
    return None if value is None or not math.isfinite(float(value)) else float(value)


def run_trial_task(config: TrialConfig) -> dict[str, Any]:
    """Run ``config`` (and its truth reference); the row, with ``"detail"`` (metrics and the
    subject's path) for the trial's ``result.json``. A trial that raises gives a row with
    ``status = "failed"`` and the exception as ``error``."""
    t0 = time.perf_counter()
    row: dict[str, Any] = dict.fromkeys(ROW_FIELDS)
    row["host"] = socket.gethostname()
    try:
        result = Trial(config).run()
        m = result.metrics
        mean_dev = max_dev = 0.0
        ref = _reference(config)
        if ref is not None:
            truth = Trial(ref).run()
            dev = lateral_deviation(analysed_path(result), analysed_path(truth))
            mean_dev, max_dev = float(dev.mean()), float(dev.max())
        row.update(status="ok", error="", outcome=result.outcome, success=bool(m["success"]),
                   collisions=int(m["collisions"]), time_s=float(m["time_s"]),
                   min_clearance_m=_number(m.get("min_clearance_m")), mean_dev_m=mean_dev,
                   max_dev_m=max_dev, tau_median_rel_err=_number(m.get("tau_median_rel_err")),
                   vision_share=_number(m.get("vision_share")), rtf=float(m["rtf"]))
        row["detail"] = {
            "metrics": {k: v for k, v in m.items() if k != "switches"},
            "switches": m.get("switches", []),
            "path": [[round(x, 4), round(y, 4)] for x, y in result.path().tolist()],
        }
    except Exception as exc:  # noqa: BLE001 - any failure of a trial is its row's error
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}".replace("\n", " "))
        row["detail"] = {"traceback": traceback.format_exc()}
    row["wall_s"] = time.perf_counter() - t0
    return row


def failed_row(error: str) -> dict[str, Any]:
    """The row of a trial that produced no row of its own (its worker died)."""
    row: dict[str, Any] = dict.fromkeys(ROW_FIELDS)
    row.update(status="failed", error=error, detail={})
    return row
