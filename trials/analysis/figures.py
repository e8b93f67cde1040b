"""Figures of a trial: the top-down trajectory map and the paper-style follower figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trials.analysis.pairs import PairTrajectory
from trials.sim.trial import FOLLOWER, LEADER, TrialResult
from worlds.mapplot import map_figure, place_legend, save_figure

_COLOURS = {FOLLOWER: "tab:blue", LEADER: "tab:orange"}


def plot_trajectory(result: TrialResult, out: str | Path,
                    extra: dict[str, np.ndarray] | None = None) -> Path:
    """The world map with every vehicle's path, its start, and the switch points labelled.

    ``extra`` adds more paths (label -> (T, 2) positions), e.g. the truth run of a gap report.
    """
    fig, ax = map_figure(result.world)
    for i, (name, log) in enumerate(result.logs.items()):
        path = np.asarray(log.pose, float)[:, :2]
        colour = _COLOURS.get(name, f"C{(i + 2) % 10}")
        ax.plot(*path.T, "-", lw=2.0, color=colour, label=f"{name} path", zorder=7)
        ax.plot(*path[0], "o", color=colour, ms=6, zorder=8)
    for label, path in (extra or {}).items():
        ax.plot(*np.asarray(path).T, "--", lw=1.5, color="tab:gray", label=label, zorder=6)
    times = {name: np.asarray(log.t) for name, log in result.logs.items()}
    for sw in result.switches:
        log = result.logs[sw.vehicle]
        i = int(np.searchsorted(times[sw.vehicle], sw.t))
        i = min(i, len(log.pose) - 1)
        x, y = log.pose[i][:2]
        ax.plot(x, y, "s", color="tab:red", ms=6, zorder=9)
        ax.annotate(sw.to_primitive, (x, y), xytext=(4, -12), textcoords="offset points",
                    fontsize=8, color="tab:red", zorder=9)
    ax.set_title(f"{result.world.name}: {result.config.subject_perception} perception, seed "
                 f"{result.config.seed}, {result.outcome} at t = {result.t_end:.1f} s")
    place_legend(ax, fontsize=8, framealpha=0.9)
    return save_figure(fig, out)


_ARM_COLOURS = {"truth": "tab:green", "vision": "tab:blue", "blind": "tab:red"}


def plot_arms(results: dict[str, TrialResult], out: str | Path) -> Path:
    """The follower paths of the same seed under several perception arms (a gap report's
    results), each ending in its outcome (a cross for a collision), and for the ``blind`` arm
    also the path its odometry believed it drove (dotted)."""
    first = next(iter(results.values()))
    fig, ax = map_figure(first.world)
    for arm, res in results.items():
        colour = _ARM_COLOURS.get(arm, "k")
        path = res.path()
        clearance = res.metrics["min_clearance_m"]
        ax.plot(*path.T, "-", lw=2.0, color=colour, zorder=7,
                label=f"{arm}: {res.outcome} (min clearance {clearance:.2f} m)")
        ax.plot(*path[-1], "x" if res.outcome == "collision" else "o", color=colour, ms=9,
                mew=2.5, zorder=8)
        if arm == "blind":
            odom = np.asarray(res.logs[FOLLOWER].odom, float)[:, :2]
            ax.plot(*odom.T, ":", lw=1.5, color=colour, zorder=6,
                    label="blind: the path its odometry believed")
    noise = first.metrics.get("odometry_noise") or {}
    ax.set_title(f"{first.world.name}, seed {first.config.seed}: odometry heading bias "
                 f"{noise.get('omega_bias', 0.0):+.3f} rad/s, speed scale "
                 f"{noise.get('v_scale', 0.0):+.1%}")
    place_legend(ax, fontsize=8, framealpha=0.9)
    return save_figure(fig, out)


def pair_trajectory(result: TrialResult) -> PairTrajectory:
    """The leader-follower pair of a trial with a leader, sampled at the control ticks."""
    if LEADER not in result.logs:
        raise ValueError("the trial has no leader")
    f, lead = result.logs[FOLLOWER], result.logs[LEADER]
    n = min(len(f.t), len(lead.t))
    fp, lp = np.asarray(f.pose, float)[:n], np.asarray(lead.pose, float)[:n]

    def heading(p: np.ndarray) -> np.ndarray:
        return np.column_stack([np.cos(p[:, 2]), np.sin(p[:, 2])])

    return PairTrajectory(np.asarray(f.t[:n]), lp[:, :2], heading(lp), fp[:, :2], heading(fp),
                          np.asarray(f.command, float)[:n, 1])


def plot_pair_on_map(result: TrialResult, out: str | Path, *, every_s: float = 0.5) -> Path:
    """The leader-follower figure of a trial with a leader (the paper's Figs. 2 and 9), drawn over
    the world's corridor map: both paths, dots at the starts, and thin black lines joining the
    two vehicles' simultaneous positions every ``every_s`` seconds."""
    pair = pair_trajectory(result)
    fig, ax = map_figure(result.world)
    dt = float(pair.t[1] - pair.t[0]) if len(pair.t) > 1 else 1.0
    step = max(1, int(round(every_s / dt)))
    for i in range(0, len(pair.t), step):
        ax.plot([pair.leader_position[i, 0], pair.follower_position[i, 0]],
                [pair.leader_position[i, 1], pair.follower_position[i, 1]], "-", color="k",
                lw=0.6, zorder=6)
    ax.plot(*pair.leader_position.T, "-", color="tab:red", lw=2.0, label="leader", zorder=7)
    ax.plot(*pair.follower_position.T, "-", color="tab:green", lw=2.0, label="follower",
            zorder=7)
    ax.plot(*pair.leader_position[0], "o", color="tab:red", ms=6, zorder=8)
    ax.plot(*pair.follower_position[0], "o", color="tab:green", ms=6, zorder=8)
    ax.plot([], [], "-", color="k", lw=0.6, label=f"simultaneous positions every {every_s:g} s")
    ax.set_title(f"{result.world.name}: follower and leader, seed {result.config.seed} "
                 f"(lines join simultaneous positions)")
    place_legend(ax, fontsize=8, framealpha=0.9)
    return save_figure(fig, out)
