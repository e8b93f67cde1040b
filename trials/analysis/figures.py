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
    # one label per place: a vehicle's switches within a few points of each other on the map
    # (e.g. "hold" at t = 0 and the next primitive a tick later) read "hold → tau_balancing"
    marks: list[tuple[str, np.ndarray, list[str]]] = []
    for sw in result.switches:
        log = result.logs[sw.vehicle]
        i = int(np.searchsorted(times[sw.vehicle], sw.t))
        i = min(i, len(log.pose) - 1)
        xy = np.asarray(log.pose[i][:2], float)
        if marks and marks[-1][0] == sw.vehicle and _points_apart(ax, marks[-1][1], xy) < 6.0:
            marks[-1][2].append(sw.to_primitive)
        else:
            marks.append((sw.vehicle, xy, [sw.to_primitive]))
    placed = _text_boxes(ax)
    for _, xy, names in marks:
        text = " → ".join(names)
        ax.plot(*xy, "s", color="tab:red", ms=6, zorder=9)
        dy = _free_label_offset(ax, (float(xy[0]), float(xy[1])), text, placed)
        ax.annotate(text, xy, xytext=(4, dy), textcoords="offset points", fontsize=8,
                    color="tab:red", zorder=9,
                    bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                          "alpha": 0.7})
    ax.set_title(f"{result.world.name}: {result.config.subject_perception} perception, seed "
                 f"{result.config.seed}, {result.outcome} at t = {result.t_end:.1f} s")
    place_legend(ax, fontsize=8, framealpha=0.9)
    return save_figure(fig, out)


def _text_boxes(ax: object) -> list[tuple[float, float, float, float]]:
    """The boxes (points: x0, y0, x1, y1) of the texts already on the map (feature names,
    the plan's labels), which switch labels keep clear of."""
    fig = ax.figure  # type: ignore[attr-defined]
    renderer = fig.canvas.get_renderer()
    boxes = []
    for text in ax.texts:  # type: ignore[attr-defined]
        b = text.get_window_extent(renderer)
        boxes.append(tuple(float(v) * 72.0 / fig.dpi for v in (b.x0, b.y0, b.x1, b.y1)))
    return boxes  # type: ignore[return-value]


def _points_apart(ax: object, a: np.ndarray, b: np.ndarray) -> float:
    """How far apart two map positions are drawn, in points."""
    tr = ax.transData  # type: ignore[attr-defined]
    d = (tr.transform(a) - tr.transform(b)) * 72.0 / ax.figure.dpi  # type: ignore[attr-defined]
    return float(np.hypot(*d))


def _free_label_offset(ax: object, xy: tuple[float, float], text: str,
                       placed: list[tuple[float, float, float, float]],
                       fontsize: float = 8.0) -> float:
    """The vertical offset (points) of a switch label at ``xy`` that keeps it clear of the
    texts already ``placed`` (their boxes in points: x0, y0, x1, y1), which it joins: just
    below the point, else just above it, else a line further down or up in turn (at most
    four lines each way; the last try when none is free). Labels close together otherwise
    print over one another."""
    px, py = ax.transData.transform(xy) * 72.0 / ax.figure.dpi  # type: ignore[attr-defined]
    width, line = 0.6 * fontsize * len(text), 1.25 * fontsize
    tries = [dy for k in range(4) for dy in (-12.0 - k * line, 4.0 + k * line)]
    for dy in tries:
        box = (px + 4.0, py + dy, px + 4.0 + width, py + dy + line)
        if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                   for b in placed):
            break
    placed.append(box)
    return dy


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
    """The leader-follower pair of a trial with a leader, sampled at the control ticks both
    logs hold (a vehicle's log starts at its entry, ``VehicleConfig.enter_s``)."""
    if LEADER not in result.logs:
        raise ValueError("the trial has no leader")
    f, lead = result.logs[FOLLOWER], result.logs[LEADER]
    # the vehicles log the same tick times, so the shared ticks are the equal times
    _, i, j = np.intersect1d(np.asarray(f.t, float), np.asarray(lead.t, float),
                             assume_unique=True, return_indices=True)
    fp, lp = np.asarray(f.pose, float)[i], np.asarray(lead.pose, float)[j]

    def heading(p: np.ndarray) -> np.ndarray:
        return np.column_stack([np.cos(p[:, 2]), np.sin(p[:, 2])])

    return PairTrajectory(np.asarray(f.t, float)[i], lp[:, :2], heading(lp), fp[:, :2],
                          heading(fp), np.asarray(f.command, float)[i, 1])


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
