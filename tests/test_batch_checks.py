"""``loomlab batch`` bad input (docs/batch.md, "Bad input"): a setting value a trial would
refuse (an unknown world, a missing world file, a scale out of range or too small for the
rover, a controller the world cannot use) is one error line and exit 1 before any trial
starts; and a resumed batch reruns a trial whose world file changed (docs/batch.md, "Resume")."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from trials.batch.runner import BatchError, run_batch
from trials.batch.task import input_files, trial_id
from trials.cli.main import main
from trials.sim.config import TrialConfig
from worlds.loader import load_world


def _batch(out: Path, *sets: str) -> list[str]:
    argv = ["batch", "--seeds", "0:2", "--workers", "1", "--no-plots", "--out", str(out)]
    for s in sets:
        argv += ["--set", s]
    return argv


@pytest.mark.parametrize(("sets", "message"), [
    (("world=nope",), "world=nope: unknown world 'nope'"),
    (("world=bamberger-corridor,nope",), "world=nope: unknown world 'nope'"),
    (("world=/nonexistent.toml",), "world=/nonexistent.toml: "),
    (("scale=1e-6",), "scale=1e-06: scale must be in [0.001, 1000]"),
    (("scale=1,0.05",), "scale=0.05: scale 0.05: the rover (0.39 m wide) does not fit world"),
    (("world=wall-corridor", "controller=supervisor"),
     "world=wall-corridor, controller=supervisor: controller 'supervisor': world "
     "'wall-corridor' has no [plan] primitives"),
    (("controller=no_such_module_xyz:make",),
     "controller=no_such_module_xyz:make: vehicle 'follower' controller: "),
])
def test_a_bad_setting_value_is_one_line_and_exit_1_before_any_trial(
        tmp_path, capsys, sets, message) -> None:
    out = tmp_path / "b"
    with pytest.raises(SystemExit) as info:
        main(_batch(out, "perception=truth", *sets))
    assert info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    prefix = "loomlab batch: error: perception=truth, "
    assert err[0].startswith(prefix + message), err[0]
    assert not list(out.glob("trials/*"))  # no trial started


def test_run_batch_checks_every_configuration_before_running(tmp_path) -> None:
    good = TrialConfig(perception="truth", render_frames=False)
    bad = TrialConfig(world="nope", perception="truth", render_frames=False)
    with pytest.raises(BatchError, match=r"^world=nope: unknown world 'nope'"):
        run_batch([good, bad], labels=[{"world": "bamberger-corridor", "seed": 0},
                                       {"world": "nope", "seed": 0}], out=tmp_path)
    assert not list(tmp_path.glob("trials/*"))


def test_an_edited_world_file_reruns_its_trial(tmp_path, capsys) -> None:
    world = tmp_path / "w.toml"
    text = load_world("bamberger-corridor").source.read_text()
    world.write_text(text)
    out = tmp_path / "b"
    argv = ["batch", "--seeds", "0", "--workers", "1", "--no-plots", "--out", str(out),
            "--set", f"world={world}", "--set", "perception=truth", "--set", "timeout_s=1"]
    assert main(argv) == 0
    assert "1 trial (1 run, 0 already done, 0 failed)" in capsys.readouterr().out
    assert main(argv) == 0  # unchanged: resumed
    assert "1 trial (0 run, 1 already done, 0 failed)" in capsys.readouterr().out
    world.write_text(text.replace('description = "', 'description = "edited: ', 1))
    assert main(argv) == 0  # edited: its trial runs again
    assert "1 trial (1 run, 0 already done, 0 failed)" in capsys.readouterr().out


def test_the_trial_id_follows_the_plugin_file_and_not_its_mtime_alone(tmp_path) -> None:
    plugin = tmp_path / "my_ctrl.py"
    plugin.write_text("def make(ctx):\n    return lambda percept: 0.0\n")
    config = TrialConfig(controller=f"{plugin}:make", perception="truth")
    first = trial_id(config)
    assert plugin in input_files(config)
    os.utime(plugin, ns=(1, 1))  # touched, same bytes: the same id
    assert trial_id(config) == first
    plugin.write_text("def make(ctx):\n    return lambda percept: 0.1\n")
    assert trial_id(config) != first
