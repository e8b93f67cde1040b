"""The trial figures of :mod:`trials.analysis.figures` read back from their matplotlib artists,
over stand-in trial results with hand-made logs (no simulation): every vehicle's path, start
and switch marks where its log puts them, crowded switch labels kept apart, the gap report's
end marks, the blind arm's odometry path and the noise in the title, the leader-follower pair
sampled as logged, and the lines joining simultaneous positions every ``every_s``."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from trials.analysis import figures  # noqa: E402
from trials.sim.stream import SwitchEvent  # noqa: E402
from trials.sim.trial import FOLLOWER, LEADER  # noqa: E402
from trials.sim.vehicle import VehicleLog  # noqa: E402
from worlds.loader import load_world  # noqa: E402

WORLD = "open-field-pole"  # open ground: the stand-in paths keep clear of the pole


def _log(t0: float, dt: float, n: int, start: tuple[float, float], step: tuple[float, float],
         theta: float = 0.3) -> VehicleLog:
    """A straight drive: ``n`` ticks from ``t0``, moving ``step`` a tick, commanding
    (speed, curvature) = (1, 0.01 k); the odometry drifts 0.05 m a tick in y."""
    t = [t0 + k * dt for k in range(n)]
    pose = [(start[0] + k * step[0], start[1] + k * step[1], theta + 0.01 * k) for k in range(n)]
    odom = [(x, y + 0.05 * k, th) for k, (x, y, th) in enumerate(pose)]
    return VehicleLog(t=t, pose=pose, odom=odom, command=[(1.0, 0.01 * k) for k in range(n)])


def _result(logs: dict[str, VehicleLog], switches=(), **kw) -> SimpleNamespace:
    world = load_world(WORLD)
    fields = {"world": world, "logs": logs, "switches": list(switches), "outcome": "goal",
              "t_end": 12.34, "metrics": {"min_clearance_m": 0.5},
              "config": SimpleNamespace(seed=17, subject_perception="vision")}
    fields.update(kw)
    res = SimpleNamespace(**fields)
    res.path = lambda vehicle=None: np.asarray(logs[vehicle or next(iter(logs))].pose,
                                              float)[:, :2]
    return res


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[plt.Figure]:
    """The figures the module would save, laid out and drawn as ``save_figure`` does."""
    figs: list[plt.Figure] = []

    def keep(fig, out, **_):
        fig.tight_layout()
        fig.canvas.draw()
        figs.append(fig)
        return Path(out)

    monkeypatch.setattr(figures, "save_figure", keep)
    yield figs
    for fig in figs:
        plt.close(fig)


def _lines(ax, marker=None, label=None) -> list[np.ndarray]:
    return [np.asarray(ln.get_xydata()) for ln in ax.lines
            if (marker is None or ln.get_marker() == marker)
            and (label is None or ln.get_label() == label)]


def _has_point(lines: list[np.ndarray], xy) -> bool:
    return any(len(p) == 1 and np.allclose(p[0], xy) for p in lines)


def test_trajectory_draws_each_path_its_start_and_the_extra_paths(drawn, tmp_path) -> None:
    logs = {FOLLOWER: _log(0.0, 0.1, 30, (14.0, -8.0), (0.1, 0.05)),
            "r7": _log(0.5, 0.1, 20, (14.0, 6.0), (0.15, -0.02))}
    extra = np.array([[15.0, -2.0], [16.0, -2.5], [18.0, -3.0]])
    figures.plot_trajectory(_result(logs), tmp_path / "t.png", extra={"truth run": extra})
    (ax,) = drawn[0].axes
    for name, log in logs.items():
        path = np.asarray(log.pose)[:, :2]
        (line,) = _lines(ax, label=f"{name} path")
        np.testing.assert_allclose(line, path)
        assert _has_point(_lines(ax, "o"), path[0]), name  # the start
        assert not _has_point(_lines(ax, "o"), path[-1]), name
    (truth,) = _lines(ax, label="truth run")
    np.testing.assert_allclose(truth, extra)
    title = ax.get_title()
    assert "seed 17" in title and "goal at t = 12.3 s" in title and "vision" in title


def _switch(t: float, vehicle: str, to: str) -> SwitchEvent:
    return SwitchEvent(t=t, vehicle=vehicle, from_primitive="x", to_primitive=to, reason="")


def test_switch_marks_sit_at_the_logged_pose_of_their_time(drawn, tmp_path) -> None:
    """A switch at a tick's time is marked at that tick's pose, one between ticks at the next
    tick's, one after the log's end at its last pose; two vehicles switching at one place
    get a label each."""
    log = _log(0.0, 0.1, 40, (12.0, -8.0), (0.25, 0.0))
    other = _log(0.0, 0.1, 40, (12.0, -8.0), (0.0, 0.25))
    pose = np.asarray(log.pose)[:, :2]
    switches = [_switch(log.t[8], FOLLOWER, "tau_balancing"), _switch(1.55, FOLLOWER, "hold"),
                _switch(99.0, FOLLOWER, "stop"), _switch(0.0, "r2", "hold"),
                _switch(0.0, FOLLOWER, "hold")]
    figures.plot_trajectory(_result({FOLLOWER: log, "r2": other}, switches), tmp_path / "t.png")
    (ax,) = drawn[0].axes
    squares = _lines(ax, "s")
    for xy in (pose[8], pose[16], pose[-1], pose[0]):
        assert _has_point(squares, xy), xy
    labels = sorted(t.get_text() for t in ax.texts if t.get_color() == "tab:red")
    assert labels == ["hold", "hold", "hold", "stop", "tau_balancing"]


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_crowded_switch_labels_do_not_print_over_one_another(drawn, tmp_path) -> None:
    """Four vehicles switch at one point and two more a little to its right, with long
    labels: every label, as drawn, is clear of every other text of the map."""
    names = [f"v{i}" for i in range(6)]
    logs = {n: _log(0.0, 0.1, 5, (15.0 + (0.6 if i >= 4 else 0.0) * (i - 3), -6.0), (0.0, 0.0))
            for i, n in enumerate(names)}
    switches = [_switch(0.1, n, "tau_balancing_with_a_long_name") for n in names]
    figures.plot_trajectory(_result(logs, switches), tmp_path / "t.png")
    (ax,) = drawn[0].axes
    renderer = drawn[0].canvas.get_renderer()
    boxes = [(t.get_text(), t.get_color() == "tab:red", t.get_window_extent(renderer))
             for t in ax.texts]
    labels = [b for b in boxes if b[1]]
    assert len(labels) == 6
    for i, (text, _, box) in enumerate(labels):
        for j, (other, _, obox) in enumerate(boxes):
            if boxes[j] is not labels[i]:
                assert not _overlaps(box, obox), f"{text!r} {i} prints over {other!r} {j}"


def _arms() -> dict[str, SimpleNamespace]:
    truth = _log(0.0, 0.1, 30, (14.0, -8.0), (0.2, 0.05))
    blind = _log(0.0, 0.1, 25, (14.0, -8.0), (0.2, 0.1))
    noise = {"omega_bias": 0.0123, "v_scale": -0.034}
    return {"truth": _result({FOLLOWER: truth}, metrics={"min_clearance_m": 0.81,
                                                         "odometry_noise": noise}),
            "blind": _result({FOLLOWER: blind}, outcome="collision",
                             metrics={"min_clearance_m": 0.0, "odometry_noise": noise})}


def test_gap_figure_draws_each_arm_to_its_outcome_and_the_blind_odometry(drawn,
                                                                         tmp_path) -> None:
    """Each arm's path ends in a cross for a collision, a dot otherwise; the legend gives each
    arm's outcome and its own clearance; the blind arm also shows its odometry's path (the
    truth arm none); the title gives the noise's heading bias and speed scale."""
    arms = _arms()
    figures.plot_arms(arms, tmp_path / "gap.png")
    (ax,) = drawn[0].axes
    for arm, res in arms.items():
        path = res.path()
        (line,) = [np.asarray(ln.get_xydata()) for ln in ax.lines
                   if ln.get_label().startswith(f"{arm}: {res.outcome}")]
        np.testing.assert_allclose(line, path)
        end = "x" if res.outcome == "collision" else "o"
        assert _has_point(_lines(ax, end), path[-1]), arm
        assert not _has_point(_lines(ax, end), path[0]), arm
    labels = [ln.get_label() for ln in ax.lines]
    assert "truth: goal (min clearance 0.81 m)" in labels
    assert "blind: collision (min clearance 0.00 m)" in labels
    odometry = [np.asarray(ln.get_xydata()) for ln in ax.lines if ln.get_linestyle() == ":"]
    assert len(odometry) == 1
    np.testing.assert_allclose(odometry[0], np.asarray(arms["blind"].logs[FOLLOWER].odom)[:, :2])
    assert "+0.012 rad/s" in ax.get_title() and "speed scale -3.4%" in ax.get_title()


def test_pair_trajectory_is_the_logged_pair_up_to_the_shorter_log() -> None:
    """Positions, headings (cos θ, sin θ) and the follower's commanded curvature at the ticks
    both logs have; a trial without a leader is refused."""
    f = _log(0.0, 0.1, 6, (1.0, 2.0), (0.1, 0.0), theta=0.4)
    lead = _log(0.0, 0.1, 4, (3.0, 2.5), (0.1, 0.02), theta=-0.2)
    pair = figures.pair_trajectory(_result({FOLLOWER: f, LEADER: lead}))
    fp, lp = np.asarray(f.pose)[:4], np.asarray(lead.pose)
    np.testing.assert_allclose(pair.t, f.t[:4])
    np.testing.assert_allclose(pair.follower_position, fp[:, :2])
    np.testing.assert_allclose(pair.leader_position, lp[:, :2])
    for heading, th in ((pair.follower_heading, fp[:, 2]), (pair.leader_heading, lp[:, 2])):
        np.testing.assert_allclose(heading[:, 0], np.cos(th))
        np.testing.assert_allclose(heading[:, 1], np.sin(th))
    np.testing.assert_allclose(pair.follower_curvature, [0.0, 0.01, 0.02, 0.03])
    with pytest.raises(ValueError, match="no leader"):
        figures.pair_trajectory(_result({FOLLOWER: f}))


def test_pair_trajectory_of_a_late_leader_pairs_the_positions_of_equal_times() -> None:
    """A leader entering 0.3 s after the follower (``VehicleConfig.enter_s``: its log starts
    then): each sample pairs the two vehicles at one tick time, from the leader's entry on,
    not the follower's k-th tick with the leader's k-th."""
    f = _log(0.0, 0.1, 10, (1.0, 2.0), (0.1, 0.0))
    lead = _log(0.3, 0.1, 7, (3.0, 2.5), (0.1, 0.02))
    lead.t = f.t[3:]  # the same tick times as the trial logs them for both
    pair = figures.pair_trajectory(_result({FOLLOWER: f, LEADER: lead}))
    np.testing.assert_allclose(pair.t, f.t[3:])
    np.testing.assert_allclose(pair.follower_position, np.asarray(f.pose)[3:, :2])
    np.testing.assert_allclose(pair.leader_position, np.asarray(lead.pose)[:, :2])
    np.testing.assert_allclose(pair.follower_curvature, np.asarray(f.command)[3:, 1])


@pytest.mark.parametrize(("t0", "dt"), [(0.2, 0.1), (0.0, 0.05)])
def test_pair_figure_joins_the_simultaneous_positions_every_half_second(drawn, tmp_path, t0,
                                                                        dt) -> None:
    """Ticks from t0 every dt ((0.2 + 0.1) - 0.2 is a little over 0.1): the thin lines join leader
    and follower at exactly the ticks 0, 0.5, 1.0, ... s after the first, the first included;
    the start dots are at the first positions and the legend names the interval."""
    n = int(round(3.0 / dt)) + 1
    f = _log(t0, dt, n, (14.0, -8.0), (dt, 0.0))
    lead = _log(t0, dt, n, (15.0, -7.5), (dt, 0.01))
    figures.plot_pair_on_map(_result({FOLLOWER: f, LEADER: lead}), tmp_path / "p.png",
                             every_s=0.5)
    (ax,) = drawn[0].axes
    fp, lp = np.asarray(f.pose)[:, :2], np.asarray(lead.pose)[:, :2]
    since = np.asarray(f.t) - f.t[0]
    want = [k for k in range(n) if abs(since[k] / 0.5 - round(since[k] / 0.5)) < 1e-6]
    assert len(want) == 7  # 0, 0.5, ..., 3 s
    joins = [np.asarray(ln.get_xydata()) for ln in ax.lines  # the thin black lines
             if ln.get_color() == "k" and len(ln.get_xdata()) == 2]
    ticks = [[k for k in range(n) if np.allclose(xy, [lp[k], fp[k]])] for xy in joins]
    assert all(len(k) == 1 for k in ticks)  # each joins the two positions of one tick
    assert sorted(k for (k,) in ticks) == want
    for path in (fp, lp):
        assert _has_point(_lines(ax, "o"), path[0]) and not _has_point(_lines(ax, "o"), path[-1])
    assert "simultaneous positions every 0.5 s" in [ln.get_label() for ln in ax.lines]
