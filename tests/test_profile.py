"""Per-tick stage times and `loomlab run --profile`."""

from __future__ import annotations

import numpy as np

from trials.analysis.profile import stage_stats
from trials.cli.main import main
from trials.sim.stepping import STAGES
from trials.sim.trial import Trial, TrialConfig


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


def test_run_profile_prints_every_stage(tmp_path, capsys):
    assert main(["run", "--duration", "0.5", "--perception", "truth", "--no-video",
                 "--profile", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    table = out[out.index("time per control tick"):]
    rows = {line.split()[0]: line.split()[1:] for line in table.splitlines()[2:] if line.strip()
            and not line.startswith(("outputs", " "))}
    assert set(STAGES) | {"other"} <= set(rows)
    assert all(float(rows[s][0]) >= 0.0 for s in STAGES)
