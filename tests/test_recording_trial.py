"""A real vision-in-the-loop trial recorded, read back, replayed through the estimator."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trials.cli.main import main
from trials.recording.reader import open_recording
from trials.recording.recorder import McapRecorder
from trials.recording.replay import replay_recording
from trials.sim.trial import Trial, TrialConfig

TIMEOUT_S = 1.5


@pytest.fixture(scope="module")
def trial_recording(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("trial") / "vision.mcap"
    recorder = McapRecorder(path)  # PNG frames: lossless
    result = Trial(TrialConfig(timeout_s=TIMEOUT_S, perception="vision"),
                   sinks=[recorder]).run()
    return path, result, recorder


def test_recorded_trial_matches_the_trial_result(trial_recording) -> None:
    path, result, recorder = trial_recording
    rec = open_recording(path)
    assert rec.complete and rec.message_count == recorder.messages_written
    ticks = len(result.logs["follower"].t)
    assert rec.channels["/follower/camera/image"].count == ticks
    assert rec.channels["/follower/percept"].count == len(result.percepts) == ticks
    meta = rec.require_meta()
    assert meta["perception"] == "vision" and meta["seed"] == 0
    assert meta["world_text"] == result.world.source.read_text()
    assert rec.summary is not None and rec.summary["outcome"] == result.outcome
    poses = [m.data["truth"] for m in rec.messages(["/follower/odometry"])]
    assert [(p["x"], p["y"], p["theta"]) for p in poses] == result.logs["follower"].pose


def test_replay_reproduces_the_recorded_percepts_exactly(trial_recording) -> None:
    path, result, _ = trial_recording
    res = replay_recording(path)
    r = res.reports["follower"]
    assert r.frames == len(result.percepts)
    assert r.identical, r.table()
    assert r.max_abs_percept <= 1e-9
    assert r.fields["command.cmd_u"].max_abs <= 1e-9
    assert r.fields["command.mode"].differ == 0
    measured = sum(1 for p in result.percepts for lm in p.landmarks.values() if lm.support > 0)
    assert measured > 0  # the comparison covers image measurements, not only dead reckoning


def test_replay_with_a_changed_detector_threshold_differs(trial_recording) -> None:
    path, _, _ = trial_recording
    r = replay_recording(path, overrides={"vision.tracker.detector.threshold": 40}
                         ).reports["follower"]
    assert not r.identical
    assert r.fields["landmarks.support"].differ > 0
    assert r.fields["landmarks.loom"].max_abs > 1e-6


def test_loomlab_run_record(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "run.mcap"
    assert main(["run", "--duration", "0.5", "--perception", "truth", "--no-video",
                 "--out", str(tmp_path / "out"), "--record", str(path),
                 "--record-frames", "jpeg"]) == 0
    assert str(path) in capsys.readouterr().out
    assert main(["info", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    topics = {c["topic"]: c["messages"] for c in d["channels"]}
    assert d["status"] == "complete" and d["meta"]["perception"] == "truth"
    assert topics["/follower/camera/image"] == topics["/follower/percept"] == 16  # 0.5 s, 30 Hz
    assert d["meta"]["recording"]["frame_format"] == "jpeg"


@pytest.mark.parametrize("world, controller", [("wall-corridor", "plan"),
                                               ("bamberger-corridor", "tau-balancing")])
def test_replay_drives_the_recorded_controller(tmp_path: Path, world: str,
                                               controller: str) -> None:
    """A trial that tau balancing steered (the wall corridor's plan names it, or
    ``--controller tau-balancing``) replays through tau balancing, not the supervisor."""
    path = tmp_path / "tau.mcap"
    Trial(TrialConfig(world=world, controller=controller, timeout_s=0.5, perception="vision"),
          sinks=[McapRecorder(path)]).run()
    r = replay_recording(path).reports["follower"]
    assert r.identical, r.table()
    assert r.fields["command.cmd_u"].compared == r.frames > 0
    assert r.fields["command.mode"].differ == 0
    with pytest.raises(ValueError, match="drove with tau balancing, not the supervisor"):
        replay_recording(path, overrides={"supervisor.safety_radius": 0.3})


def _percept_csv(path: Path, out: Path) -> tuple[list[str], list[dict[str, str]]]:
    import csv

    from trials.recording.export import export_csv

    with open(export_csv(path, out).percepts, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def test_export_csv_of_a_wall_corridor_run_has_the_region_bands(tmp_path: Path,
                                                                trial_recording) -> None:
    """A wall corridor has no landmarks: its percept table is one row per frame, and the bands
    the rover steered on (region.<band>.tau_s, .valid) are there, equal to the trial's own
    percepts. The default corridor's table keeps its columns, in order: a truth run's exactly,
    a vision run's (which measures bands too) followed by the band columns."""
    from contract.percept import REGION_NAMES
    from trials.recording.footage_replay import PERCEPT_CSV_COLUMNS

    path = tmp_path / "wall.mcap"
    result = Trial(TrialConfig(world="wall-corridor", timeout_s=2.0, perception="vision"),
                   sinks=[McapRecorder(path)]).run()
    header, rows = _percept_csv(path, tmp_path / "wall")
    bands = [f"region.{n}.{f}" for n in REGION_NAMES for f in ("tau_s", "valid")]
    assert header == ["vehicle", *PERCEPT_CSV_COLUMNS, *bands]
    assert "region.centre.tau_s" in header and "region.extreme_right.valid" in header
    assert len(rows) == len(result.percepts) and {r["kind"] for r in rows} == {"none"}
    valid = 0
    for row, percept in zip(rows, result.percepts, strict=True):
        for name in REGION_NAMES:
            region = percept.regions[name]
            assert float(row[f"region.{name}.tau_s"]) == region.time_to_transit
            assert row[f"region.{name}.valid"] == str(int(region.valid))
            valid += region.valid
    assert valid > len(rows)  # the bands were measured, not only invalid

    vision_path, vision_result, _ = trial_recording  # the default corridor, vision
    header, rows = _percept_csv(vision_path, tmp_path / "default-vision")
    assert header == ["vehicle", *PERCEPT_CSV_COLUMNS, *bands]
    assert {r["kind"] for r in rows} == {"landmark"}
    truth_path = tmp_path / "truth.mcap"
    Trial(TrialConfig(timeout_s=0.5, perception="truth", render_frames=True),
          sinks=[McapRecorder(truth_path)]).run()
    header, rows = _percept_csv(truth_path, tmp_path / "default-truth")
    assert header == ["vehicle", *PERCEPT_CSV_COLUMNS] and rows
