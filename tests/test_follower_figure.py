"""`loomlab run --leader`'s follower.png is drawn over the corridor map (the world's bounds, its
landmarks), not as a 1 m strip at equal aspect."""

from __future__ import annotations

import numpy as np

from trials.analysis import figures
from trials.sim.trial import LEADER, Trial, TrialConfig


def test_follower_figure_is_the_corridor_map_with_both_paths(tmp_path, monkeypatch):
    result = Trial(TrialConfig(perception="truth", leader=True, timeout_s=2.0,
                               entry_noise=False)).run()
    seen = {}
    original = figures.save_figure

    def spy(fig, out, **kw):
        ax = fig.axes[0]
        seen["ylim"], seen["xlim"] = ax.get_ylim(), ax.get_xlim()
        seen["labels"] = {t.get_text() for t in ax.texts}
        seen["lines"] = [np.asarray(line.get_xydata()) for line in ax.get_lines()]
        return original(fig, out, **kw)

    monkeypatch.setattr(figures, "save_figure", spy)
    png = figures.plot_pair_on_map(result, tmp_path / "follower.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    b = result.world.bounds
    assert seen["ylim"] == (b.y_min, b.y_max) and seen["xlim"] == (b.x_min, b.x_max)
    assert {"pole", "vine", "b"} <= seen["labels"]  # the landmarks of the map
    leader = np.asarray(result.logs[LEADER].pose)[:, :2]
    assert any(len(xy) == len(leader) and np.allclose(xy, leader) for xy in seen["lines"])
    follower = np.asarray(result.logs["follower"].pose)[:, :2]
    n = min(len(leader), len(follower))
    joins = [xy for xy in seen["lines"] if len(xy) == 2 and any(
        np.allclose(xy, [leader[i], follower[i]]) for i in range(n))]
    assert len(joins) >= 3  # lines joining simultaneous positions (every 0.5 s of 2 s)
