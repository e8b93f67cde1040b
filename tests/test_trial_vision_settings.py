"""The vision estimator's settings in a trial (``TrialConfig.vision``, ``loomlab run --set
vision.*``): they reach the estimator, go into the recording, and its replay measures with
them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trials.batch.keys import apply
from trials.cli.main import main
from trials.recording.reader import open_recording
from trials.recording.recorder import McapRecorder
from trials.recording.replay import replay_recording
from trials.sim.trial import Trial, TrialConfig, TrialConfigError

TIMEOUT_S = 1.5
#: a fit window four times the default's, with a history that spans it at 30 Hz
LONG = {"vision.loom.fit_window_s": 1.0, "vision.tracker.history": 31}


def _taus(result) -> dict[tuple[int, str], float]:
    """The measured (image-supported) landmark τ of each tick."""
    return {(k, lm.id): lm.time_to_transit for k, p in enumerate(result.percepts)
            for lm in p.landmarks.values() if lm.support > 0 and lm.valid}


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("vision_settings") / "long.mcap"
    base = TrialConfig(timeout_s=TIMEOUT_S, perception="vision")
    default = Trial(base).run()
    long = Trial(apply(base, LONG), sinks=[McapRecorder(path)]).run()
    return default, long, path


def test_the_settings_reach_the_estimator(trials) -> None:
    """The same frames until the paths part: the first fits (a window of at most 0.27 s of
    history) agree, the later ones, which the long window reaches further back for, do not."""
    default, long, _ = trials
    a, b = _taus(default), _taus(long)
    common = sorted(a.keys() & b.keys())
    assert len(common) > 20
    first = min(k for k, _ in common)
    early = [key for key in common if key[0] <= first + 3]  # windows both histories hold alike
    late = [key for key in common if key[0] >= 30]  # 1 s into the trial
    assert early and all(a[key] == pytest.approx(b[key], rel=1e-9) for key in early)
    changed = [key for key in late if abs(a[key] - b[key]) > 1e-3 * abs(a[key])]
    assert len(changed) >= len(late) // 2, (len(changed), len(late))


def test_the_recording_carries_the_settings_and_its_replay_uses_them(trials) -> None:
    _, long, path = trials
    meta = open_recording(path).require_meta()
    assert meta["settings"]["vision"]["loom"]["fit_window_s"] == 1.0
    assert meta["settings"]["vision"]["tracker"]["history"] == 31
    r = replay_recording(path).reports["follower"]
    assert r.frames == len(long.percepts) and r.identical, r.table()
    back = replay_recording(path, overrides={"vision.loom.fit_window_s": 0.27}
                            ).reports["follower"]  # the default window on the same frames
    assert not back.identical
    assert back.fields["landmarks.time_to_transit"].max_abs > 1e-3


def test_a_trial_refuses_vision_settings_that_are_not_an_estimator_config() -> None:
    with pytest.raises(TrialConfigError, match="vision must be a vision.estimator"):
        TrialConfig(vision={"loom": {"fit_window_s": 1.0}})


def test_loomlab_run_set(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    assert main(["run", "--duration", "0.3", "--no-video", "--out", str(out),
                 "--set", "vision.loom.fit_window_s=0.6", "--set", "vision.tracker.history=19",
                 "--set", "supervisor.safety_radius=0.4"]) == 0
    config = json.loads((out / "results.json").read_text())["config"]
    assert config["vision"]["loom"]["fit_window_s"] == 0.6
    assert config["vision"]["tracker"]["history"] == 19
    assert config["supervisor"]["safety_radius"] == 0.4
    capsys.readouterr()


@pytest.mark.parametrize("item, message", [
    ("vision.loom.fit_window_s=abc", "--set vision.loom.fit_window_s: must be a number"),
    ("vision.loom.window=1", "unknown field 'window' of LoomConfig"),
    ("vision.tracker.history=0", "--set vision.tracker.history=0 rejected"),
    ("supervisor.radius=1", "unknown supervisor setting; known: supervisor.following_gain"),
    ("speed=2", "loomlab run sets vision.* and supervisor.* settings"),
    ("vision.loom.fit_window_s", "expected KEY=VALUE"),
])
def test_loomlab_run_refuses_a_bad_set_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                  item: str, message: str) -> None:
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["run", "--duration", "0.3", "--no-video", "--out", str(out), "--set", item])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and len(err.splitlines()) == 1, err
    assert err.startswith("loomlab run: error:") and message in err, err
    assert not out.exists()


def test_loomlab_gap_takes_the_same_sets(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``loomlab gap --set``: a bad item ends in one line before any arm runs; the report of a
    gap with vision settings names them (``gap.json``)."""
    from trials.analysis.gap import gap_report

    out = tmp_path / "gap"
    with pytest.raises(SystemExit) as exc:
        main(["gap", "--set", "vision.loom.window=1", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and len(err.splitlines()) == 1, err
    assert err.startswith("loomlab gap: error:") and "unknown field 'window'" in err
    assert not out.exists()
    report, _ = gap_report(apply(TrialConfig(timeout_s=0.5), LONG), arms=("truth", "vision"))
    assert report["vision"]["loom"]["fit_window_s"] == 1.0 and "supervisor" not in report
