"""``loomlab batch`` bad input (docs/batch.md, "Bad input"): a setting value a trial would
refuse (an unknown world, a missing world file, a scale out of range or too small for the
rover, a controller the world cannot use) is one error line and exit 1 before any trial
starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from trials.batch.runner import BatchError, run_batch
from trials.cli.main import main
from trials.sim.config import TrialConfig


def _batch(out: Path, *sets: str) -> list[str]:
    argv = ["batch", "--seeds", "0:2", "--workers", "1", "--no-plots", "--out", str(out)]
    for s in sets:
        argv += ["--set", s]
    return argv


@pytest.mark.parametrize(("sets", "message"), [
    (("world=nope",), "world=nope: unknown world 'nope'"),
    (("world=bamberger-corridor,nope",), "world=nope: unknown world 'nope'"),
    (("world=/nonexistent.toml",), "world=/nonexistent.toml: "),
    (("scale=1e6",), "scale=1000000.0: "),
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
