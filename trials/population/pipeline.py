"""A population's outputs: trajectories as CSV, statistics as JSON, figures over the corridor
map; and the same statistics and figures for a user's own trajectories.

Which vehicles enter the statistics: those that reached the goal (``select="goal"``, the
default), as the paper analyses the 39 bats of one route class; ``select="all"`` keeps every
one. Every file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from contract.files import atomic_write_text
from pathstats.emergence import ks_poisson, poisson_probabilities, window_counts
from pathstats.figures import plain_axes, write_figures
from pathstats.report import Analysis, analyse
from pathstats.tracks import Track, TrackError, write_tracks
from worlds.types import World

if TYPE_CHECKING:  # the simulator stays unimported for `loomlab stats`
    from trials.population.truth import PopulationResult

log = logging.getLogger(__name__)


class NoVehicleAtGoal(TrackError):
    """No vehicle of a population reached the goal (``counts``: its outcomes, ``"198
    timeout"``); the statistics of ``select="goal"`` have nothing to work on."""

    def __init__(self, counts: str) -> None:
        self.counts = counts
        super().__init__(f"no vehicle reached the goal ({counts}); --select all analyses "
                         "every vehicle")


def selected_tracks(result: PopulationResult, select: str = "goal") -> list[Track]:
    if select not in ("goal", "all"):
        raise ValueError(f"select must be 'goal' or 'all', got {select!r}")
    return [t for t in result.tracks if select == "all" or result.outcomes[t.id] == "goal"]


def analyse_population(result: PopulationResult, select: str = "goal") -> Analysis:
    """The statistics of a population's selected vehicles (emergence tests on all of them)."""
    cfg = result.config
    window = cfg.window if cfg.times is None else (float(result.emergence.min()),
                                                   float(result.emergence.max()))
    # the rate of the Poisson draw, or None with given times: estimated from every emergence
    rate = cfg.rate if cfg.times is None else None
    tracks = selected_tracks(result, select)
    if not tracks and result.tracks:
        outcomes = Counter(result.outcomes[t.id] for t in result.tracks)
        counts = ", ".join(f"{n} {o}" for o, n in sorted(outcomes.items()))
        raise NoVehicleAtGoal(counts)
    an = analyse(tracks, window=window, rate=rate)
    # the emergence process is that of every vehicle, not only those that reached the goal
    times = result.emergence.tolist()
    an.emergence_times = times
    an.emergence = {"window_s": list(window), "n": len(times),
                    "counts": window_counts(times, window) if window[1] - window[0] >= 1
                    else None,
                    "ks": ks_poisson(times, window, rate)}
    rate = an.emergence["ks"]["rate"]
    an.emergence["poisson"] = poisson_probabilities(rate) if rate else None
    return an


def map_axes(world: World):
    from worlds.mapplot import map_figure

    def new_axes():
        fig, ax = map_figure(world)
        legend = ax.get_legend()
        if legend is not None:
            legend.remove()  # the caller draws its own legend
        return fig, ax
    return new_axes


def population_summary(result: PopulationResult, an: Analysis, select: str) -> dict:
    d = an.to_dict()
    d["population"] = {"world": result.world.name, "config": result.config.to_dict(),
                       "vehicles": len(result.tracks), "outcomes": result.outcome_counts(),
                       "selected": select, "switches": len(result.switches),
                       "agent_steps": result.agent_steps}
    return d


def write_population(out_dir: str | Path, result: PopulationResult, *, select: str = "goal",
                     figures: bool = True) -> dict:
    """Write ``paths.csv`` (every vehicle), ``switches.json``, ``stats.json`` and the figures
    into ``out_dir``; returns the summary (the content of ``stats.json``)."""
    out = Path(out_dir)
    an = analyse_population(result, select)
    summary = population_summary(result, an, select)
    write_tracks(out / "paths.csv", result.tracks)
    atomic_write_text(out / "switches.json", json.dumps(result.switches, indent=1))
    if figures:
        write_figures(out, an, map_axes(result.world),
                      rate=result.config.rate if result.config.times is None else None)
    atomic_write_text(out / "stats.json", json.dumps(summary, indent=1))
    return summary


def write_stats(out_dir: str | Path, tracks: Sequence[Track], *, world: World | None = None,
                window: tuple[float, float] | None = None, rate: float | None = None,
                figures: bool = True) -> dict:
    """``loomlab stats``: the statistics of a user's tracks as ``stats.json`` and figures."""
    an = analyse(tracks, window=window, rate=rate)
    summary = an.to_dict()
    out = Path(out_dir)
    if figures:
        new_axes = map_axes(world) if world is not None else (lambda: plain_axes(an.paths))
        write_figures(out, an, new_axes, rate=rate)
    atomic_write_text(out / "stats.json", json.dumps(summary, indent=1))
    return summary
