"""Every statistic of the paper on one set of trajectories, as objects (for figures) and as one
JSON-ready dict (``Analysis.to_dict``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pathstats.emergence import check_span, ks_poisson, poisson_probabilities, window_counts
from pathstats.pairs import (
    CLASSES,
    GROUPS,
    Correlation,
    Pair,
    classify,
    find_pairs,
    group_of,
    pair_correlations,
    window_correlation,
)
from pathstats.paths import (
    MIN_TRACKS,
    NEVER_REACHES,
    SMOOTHING_F,
    STARTS_PAST,
    STEP_M,
    X_RANGE,
    MeanPath,
    Path2D,
    mean_path,
    process_tracks,
)
from pathstats.tracks import Track, TrackError, check_duration


@dataclass
class Analysis:
    """The statistics of a set of trajectories (see :func:`analyse`)."""

    paths: list[Path2D]
    mean: MeanPath
    pairs: list[Pair]
    classes: dict[str, str]
    groups: dict[str, MeanPath | None]
    correlations: dict[str, Correlation]
    emergence: dict
    settings: dict = field(default_factory=dict)
    #: ids of the tracks left out of every statistic, by reason (``never_reach_x_min``,
    #: ``start_past_x_min``; :func:`pathstats.paths.process_tracks`)
    left_out: dict[str, list[str]] = field(default_factory=dict)
    #: every emergence time of the emergence tests and the rate figure (s): every track's,
    #: those left out included (a population sets every vehicle's)
    emergence_times: list[float] = field(default_factory=list)

    def group_paths(self, group: str) -> list[Path2D]:
        return [p for p in self.paths if group_of(self.classes[p.id]) == group]

    def group_summary(self) -> dict:
        out = {}
        for g in GROUPS:
            ps = self.group_paths(g)
            full = [p.length_m for p in ps if p.complete]
            out[g] = {"n": len(ps),
                      "mean_y_m": float(np.mean([p.mean_y for p in ps])) if ps else None,
                      "route_m": float(np.mean(full)) if full else None}
        g1, g2 = out["G1"], out["G2"]
        both = g1["n"] and g2["n"]
        out["G2_minus_G1_mean_y_m"] = g2["mean_y_m"] - g1["mean_y_m"] if both else None
        out["G2_minus_G1_route_m"] = (g2["route_m"] - g1["route_m"]
                                      if g1["route_m"] is not None and g2["route_m"] is not None
                                      else None)
        return out

    def to_dict(self) -> dict:
        counts = {c: sum(1 for v in self.classes.values() if v == c) for c in CLASSES}
        return {
            "settings": self.settings,
            "trajectories": len(self.paths),
            "left_out": {k: len(v) for k, v in self.left_out.items()},
            "mean_path": {"steps": len(self.mean.s), "message": self.mean.message,
                          **self.mean.width_summary()},
            "pairs": len(self.pairs),
            "classes": counts,
            "groups": self.group_summary(),
            "group_ellipses": {g: (None if m is None else m.width_summary())
                               for g, m in self.groups.items()},
            "correlations": {k: c.to_dict() for k, c in self.correlations.items()},
            "emergence": self.emergence,
        }


def left_out_text(counts: dict[str, int], x_min: float) -> str:
    """The report's words for ``Analysis.to_dict()["left_out"]``: e.g. "8 start past x = 0 m
    and are left out" ("" when none is)."""
    past, never = counts.get(STARTS_PAST, 0), counts.get(NEVER_REACHES, 0)
    parts = []
    if past:
        parts.append(f"{past} start{'s' if past == 1 else ''} past x = {x_min:g} m")
    if never:
        parts.append(f"{never} never reach{'es' if never == 1 else ''} x = {x_min:g} m")
    if not parts:
        return ""
    return " and ".join(parts) + (" and is left out" if past + never == 1
                                  else " and are left out")


def analyse(tracks: Sequence[Track], *, window: tuple[float, float] | None = None,
            rate: float | None = None, f: float = SMOOTHING_F,
            x_range: tuple[float, float] = X_RANGE, step_m: float = STEP_M,
            min_tracks: int = MIN_TRACKS) -> Analysis:
    """Smooth and analyse ``tracks``. ``window`` (default: first to last emergence) and ``rate``
    (default: estimated) are those of the emergence tests."""
    for tr in tracks:
        check_duration(tr)
    times = [tr.emergence for tr in tracks]
    if window is None and times:
        check_span(min(times), max(times), "the tracks' emergence times (first to last; a "
                   "window picks part)")
    processed = process_tracks(tracks, f=f, x_range=x_range, step_m=step_m)
    paths = processed.paths
    if not paths:
        past = len(processed.left_out[STARTS_PAST])
        raise TrackError(f"no trajectory reaches the analysed x range [{x_range[0]:g}, "
                         f"{x_range[1]:g}] m from its start ({past} of {len(tracks)} start "
                         f"past x = {x_range[0]:g} m, "
                         f"{len(processed.left_out[NEVER_REACHES])} never reach it)")
    mp = mean_path(paths, step_m=step_m, min_tracks=min_tracks)
    pairs = find_pairs(paths)
    classes = classify([p.id for p in paths], pairs)
    groups: dict[str, MeanPath | None] = {}
    for g in GROUPS:
        members = [p for p in paths if group_of(classes[p.id]) == g]
        groups[g] = mean_path(members, step_m=step_m, min_tracks=min_tracks) if members else None
    c_mean, c_route = pair_correlations(paths, pairs)
    corr = {"window": window_correlation(paths), "mean_y": c_mean, "route": c_route}
    win = window if window is not None else (min(times), max(times))
    emergence: dict = {"window_s": list(win), "n": len(times)}
    if win[1] > win[0]:
        emergence["counts"] = window_counts(times, win) if win[1] - win[0] >= 1 else None
        emergence["ks"] = ks_poisson(times, win, rate)
        theta = emergence["ks"]["rate"]
        emergence["poisson"] = poisson_probabilities(theta) if theta else None
    settings = {"F": f, "x_range_m": list(x_range), "step_m": step_m, "min_tracks": min_tracks}
    return Analysis(paths, mp, pairs, classes, groups, corr, emergence, settings,
                    processed.left_out, times)
