"""The switch labels of ``trajectory.png`` (``trials.analysis.figures.plot_trajectory``) can
be read: a vehicle's switches at one place share one label, and no label prints over another
text of the map (feature names, the plan's labels), measured on the drawn figure."""

from __future__ import annotations

from pathlib import Path

import pytest

import trials.analysis.figures as figures
from trials.sim.trial import Trial, TrialConfig


def _drawn_texts(monkeypatch: pytest.MonkeyPatch, result: object, tmp_path: Path
                 ) -> list[tuple[str, bool, tuple[float, float, float, float]]]:
    """Every text of the map as saved: (its string, whether it is a switch label, its box in
    pixels), after the layout ``save_figure`` applies."""
    drawn: list = []

    def keep(fig, out, **_):  # the layout and draw of save_figure, then the texts' boxes
        fig.tight_layout()
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        for t in ax.texts:
            b = t.get_window_extent(renderer)
            drawn.append((t.get_text(), t.get_color() == "tab:red", (b.x0, b.y0, b.x1, b.y1)))
        return Path(out)

    monkeypatch.setattr(figures, "save_figure", keep)
    figures.plot_trajectory(result, tmp_path / "trajectory.png")
    return drawn


def _overlaps(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@pytest.mark.parametrize("world, timeout_s", [("wall-corridor", 1.0),
                                              ("bamberger-corridor", 40.0)])
def test_switch_labels_do_not_print_over_other_texts(monkeypatch: pytest.MonkeyPatch,
                                                     tmp_path: Path, world: str,
                                                     timeout_s: float) -> None:
    result = Trial(TrialConfig(world=world, perception="truth", render_frames=False,
                               timeout_s=timeout_s)).run()
    assert len(result.switches) >= 2
    texts = _drawn_texts(monkeypatch, result, tmp_path)
    labels = [t for t in texts if t[1]]
    assert labels
    for i, (text, _, box) in enumerate(labels):
        for other, is_label, obox in texts:
            if (other, is_label, obox) == labels[i]:
                continue
            assert not _overlaps(box, obox), f"{text!r} prints over {other!r}"
    if world == "wall-corridor":
        # "hold" at t = 0 and tau balancing a tick later, at the same place: one label
        assert [s.to_primitive for s in result.switches] == ["hold", "tau_balancing"]
        assert [t[0] for t in labels] == ["hold → tau_balancing"]
