"""Per-tick stage times and `loomlab run --profile`."""

from __future__ import annotations

import time

import numpy as np

from trials.analysis.profile import overhead_ms, stage_stats
from trials.cli.main import main
from trials.sim.stepping import STAGES
from trials.sim.stream import TrialSink
from trials.sim.trial import Trial, TrialConfig

# 50 ms: a sleep counted in a measured stage moves its median by far more than a loaded host
# does (with 20 ms, two test processes beside a CI run moved the render median by 15 ms)
SLEEP_S = 0.05


class _Slow(TrialSink):
    """A sink that takes SLEEP_S on every frame (a stand-in for a slow recorder)."""

    def frame(self, sample) -> None:
        time.sleep(SLEEP_S)


def test_tick_times_add_up_to_the_stage_totals():
    r = Trial(TrialConfig(seed=0, perception="vision", timeout_s=1.0)).run()
    assert set(r.tick_timing) == set(STAGES)
    for stage in STAGES:
        assert len(r.tick_timing[stage]) == len(r.percepts)  # one entry per control tick
        assert np.isclose(sum(r.tick_timing[stage]), r.timing[stage], rtol=1e-9, atol=1e-12)
    stats = stage_stats(r)
    assert np.isclose(sum(s["share"] for s in stats.values()), 1.0)
    render = 1e3 * np.asarray(r.tick_timing["render"])
    assert stats["render"]["median_ms"] == np.median(render) > 0.0  # vision renders each tick
    assert stats["render"]["p95_ms"] >= stats["render"]["median_ms"]


def test_overhead_counts_what_is_neither_render_nor_vision():
    """A sink's time lands in the overhead beside render and vision, once per tick, and not
    in the render or vision stage. Sleeps never return early, so the slow run's overhead is at
    least one sleep per tick; the other bounds allow the noise of a loaded host (a sleep
    counted in a measured stage would move its median by the whole sleep, counted twice the
    overhead by two)."""
    config = TrialConfig(seed=0, perception="truth", render_frames=True, timeout_s=1.0)
    plain = Trial(config).run()
    slow = Trial(config, sinks=[_Slow()]).run()
    assert len(slow.percepts) == len(plain.percepts) > 20
    assert overhead_ms(slow)[0] >= 1e3 * SLEEP_S
    added = overhead_ms(slow)[0] - overhead_ms(plain)[0]
    assert 0.5e3 * SLEEP_S <= added <= 1.5e3 * SLEEP_S
    for stage in ("render", "vision"):
        before = np.median(plain.tick_timing[stage])
        assert np.median(slow.tick_timing[stage]) < before + 0.5 * SLEEP_S
    ms, ratio = overhead_ms(slow)
    render_ms = 1e3 * np.sum(slow.tick_timing["render"]) / len(slow.percepts)
    assert np.isclose(ratio, ms / render_ms)


def test_run_profile_prints_every_stage(tmp_path, capsys):
    assert main(["run", "--duration", "0.5", "--perception", "vision", "--no-video",
                 "--profile", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    table = out[out.index("time per control tick"):]
    rows = {line.split()[0]: line.split()[1:] for line in table.splitlines()[2:] if line.strip()
            and not line.startswith(("outputs", " "))}
    assert set(STAGES) | {"other"} <= set(rows)
    assert all(float(rows[s][0]) >= 0.0 for s in STAGES)
    beside = next(line for line in table.splitlines() if line.startswith("beside render"))
    ms, ratio = (float(w) for w in beside.replace(",", "").split()[4:9:4])
    assert ms > 0.0 and ratio > 0.0
