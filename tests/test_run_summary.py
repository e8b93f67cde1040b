"""What ``loomlab run`` prints and writes, checked against the run's own ``results.json``.

Short truth-perception trials without video (``--duration 0.2``): the printed summary table
must say what ``results.json`` holds (world, perception, seed, outcome, time, path length,
clearance, real-time factor, the odometry noise drawn), the ``outputs:`` list must name the
files written and nothing else, and the settings of the command line must reach the trial.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

from tests.cli_helpers import fail
from trials.cli.main import main
from trials.cli.run import _resolution

QUICK = ["run", "--perception", "truth", "--no-video", "--duration", "0.2"]


def _run(capsys: pytest.CaptureFixture[str], out: Path, *extra: str
         ) -> tuple[dict[str, str], list[str], dict]:
    """Run a quick trial; returns the summary rows, the listed outputs and results.json."""
    capsys.readouterr()
    assert main([*QUICK, "--out", str(out), *extra]) == 0
    text = capsys.readouterr().out
    table, listed = text.split("\noutputs:\n")
    rows = {}
    for line in table.splitlines():
        key, *value = re.split(r"\s{2,}", line.strip(), maxsplit=1)
        rows[key] = "".join(value)
    return rows, listed.split(), json.loads((out / "results.json").read_text())


def test_the_summary_says_what_results_json_holds(tmp_path: Path, capsys) -> None:
    """Pins: each summary row is the matching results.json value, in the documented units
    (s, m, rad/s, the speed scale as a signed percentage)."""
    rows, _, res = _run(capsys, tmp_path / "o", "--seed", "3", "--world", "bamberger-corridor")
    m, c = res["metrics"], res["config"]
    assert rows["world"] == c["world"] == "bamberger-corridor"
    assert rows["perception"] == c["perception"] == "truth"
    assert rows["seed"] == str(c["seed"]) == "3"
    assert rows["outcome"] == m["outcome"]
    assert rows["time"] == f"{m['time_s']:.2f} s"
    assert m["time_s"] == pytest.approx(0.2)  # --duration 0.2 and a timeout
    assert rows["path length"] == f"{m['path_length_m']:.2f} m"
    assert rows["min clearance"] == f"{m['min_clearance_m']:.2f} m"
    assert rows["real-time factor"] == f"{m['rtf']:.2f}"
    assert m["rtf"] == pytest.approx(m["time_s"] / m["wall_s"], rel=1e-6)
    n = m["odometry_noise"]
    bias, scale = re.fullmatch(r"heading bias ([-+]\d\.\d{3}) rad/s, speed scale ([-+][\d.]+)%",
                               rows["odometry noise"]).groups()
    assert float(bias) == pytest.approx(n["omega_bias"], abs=5e-4)
    assert float(scale) == pytest.approx(100 * n["v_scale"], abs=0.05)
    assert "switches" in rows


def test_perfect_odometry_has_no_noise_row(tmp_path: Path, capsys) -> None:
    """Pins: with ``--odometry-noise none`` no noise is drawn, and the summary says none."""
    rows, _, res = _run(capsys, tmp_path / "o", "--odometry-noise", "none")
    assert not any(res["metrics"]["odometry_noise"].values())
    assert "odometry noise" not in rows


def test_the_outputs_list_names_exactly_the_files_written(tmp_path: Path, capsys) -> None:
    """Pins: without video the run writes results.json and trajectory.png into --out, lists
    exactly those, and the trial's settings are those given."""
    out = tmp_path / "o"
    _, listed, res = _run(capsys, out, "--seed", "5", "--speed", "0.5", "--no-entry-noise")
    assert sorted(Path(p) for p in listed) == sorted(out.iterdir())
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "trajectory.png"]
    c = res["config"]
    assert (c["seed"], c["speed"], c["entry_noise"], c["timeout_s"]) == (5, 0.5, False, 0.2)
    assert (c["render_frames"], c["overlay"]) == (False, False)  # --no-video
    assert c["leader"] is False and list(res["trajectory"]) == ["follower"]


@pytest.mark.slow  # about 3 s: the pair's figure
def test_a_leader_adds_follower_png_and_its_own_trajectory(tmp_path: Path, capsys) -> None:
    """Pins: ``--leader`` writes follower.png as well, lists it, and results.json holds a
    trajectory and metrics for both vehicles."""
    out = tmp_path / "o"
    _, listed, res = _run(capsys, out, "--leader")
    assert sorted(p.name for p in out.iterdir()) == ["follower.png", "results.json",
                                                     "trajectory.png"]
    assert sorted(Path(p) for p in listed) == sorted(out.iterdir())
    assert res["config"]["leader"] is True
    assert sorted(res["trajectory"]) == sorted(res["vehicles"]) == ["follower", "leader"]
    for log in res["trajectory"].values():
        assert len(log["t"]) == len(log["pose"]) == len(log["mode"]) > 0
    assert all("switches" not in v for v in res["vehicles"].values())


def test_the_resolution_and_camera_errors_reach_the_trial(tmp_path: Path, capsys) -> None:
    """Pins: ``--resolution WxH`` is width then height, and ``--mount-error`` /
    ``--principal-error`` / ``--focal-error`` land on their own fields."""
    _, _, res = _run(capsys, tmp_path / "o", "--resolution", "64x48", "--mount-error",
                     "1,2,3", "--principal-error", "4,5", "--focal-error", "0.25",
                     "--pixel-noise", "3.5", "--brightness-jitter", "0.05",
                     "--latency-frames", "2")
    c = res["config"]
    assert (c["width"], c["height"]) == (64, 48)
    assert (c["mount_yaw_error_deg"], c["mount_pitch_error_deg"],
            c["mount_roll_error_deg"]) == (1.0, 2.0, 3.0)
    assert (c["principal_x_error_px"], c["principal_y_error_px"]) == (4.0, 5.0)
    assert c["focal_error_frac"] == 0.25
    assert (c["pixel_std"], c["brightness_jitter"]) == (3.5, 0.05)
    assert c["latency_frames"] == 2


@pytest.mark.parametrize(("value", "ok"), [("16x16", True), ("4096x16", True), ("15x240", False),
                                           ("320x4097", False), ("320", False)])
def test_resolution_range_is_16_to_4096(value: str, ok: bool) -> None:
    """Pins: ``--resolution`` takes 16x16 to 4096x4096 pixels, bounds included (the help's
    range), and refuses anything else or not WxH."""
    if ok:
        w, h = value.split("x")
        assert _resolution(value) == (int(w), int(h))
    else:
        with pytest.raises(argparse.ArgumentTypeError, match=value):
            _resolution(value)


def test_the_defaults_are_the_trial_defaults_and_out_run(tmp_path: Path, capsys,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """Pins: without --world, --seed, --controller and --out the trial takes TrialConfig's
    world and seed, the controller the world's plan names ("plan"), and writes into out/run
    (docs/cli.md, the help of --out)."""
    from trials.sim.trial import TrialConfig

    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(QUICK) == 0
    res = json.loads((tmp_path / "out" / "run" / "results.json").read_text())
    d = TrialConfig()
    assert (res["config"]["world"], res["config"]["seed"]) == (d.world, d.seed)
    assert res["config"]["controller"] == "plan"
    assert res["config"]["entry_noise"] is True


def test_a_figure_that_fails_part_way_leaves_no_png(tmp_path: Path, capsys,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Pins: trajectory.png is written under a temporary name (docs/cli.md, "Outputs"): a
    plot that fails after writing part of its file leaves no trajectory.png, and the run
    exits 1."""
    import trials.cli.run as run_module

    def broken(result: object, path: Path) -> None:
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError("disk full")

    monkeypatch.setattr(run_module, "plot_trajectory", broken)
    out = tmp_path / "o"
    fail(capsys, [*QUICK, "--out", str(out)], "disk full")
    assert not (out / "trajectory.png").exists()
    assert [p.name for p in out.iterdir()] == ["results.json"]


@pytest.mark.parametrize("argv", [["--mount-error", "nan,0,0"], ["--mount-error", "0,inf,0"],
                                  ["--principal-error", "1,-inf"]])
def test_camera_errors_must_be_finite(tmp_path: Path, capsys, argv: list[str]) -> None:
    """Pins: a non-finite calibration error is a usage error of its option (exit status 2,
    naming the option and the value as typed), before any output folder is made."""
    with pytest.raises(SystemExit) as info:
        main([*QUICK, "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert f"argument {argv[0]}: " in err and f"got '{argv[1]}'" in err
    assert not (tmp_path / "o").exists()


def test_a_setting_given_twice_or_without_a_group_is_refused() -> None:
    """Pins: each --set key once, and a key names vision.* or supervisor.* with a field."""
    from trials.batch.keys import SweepKeyError
    from trials.cli.run import parse_run_sets

    assert parse_run_sets(["supervisor.safety_radius=0.4"]) == {"supervisor.safety_radius": 0.4}
    with pytest.raises(SweepKeyError, match=r"^--set supervisor.safety_radius: given twice$"):
        parse_run_sets(["supervisor.safety_radius=0.4", "supervisor.safety_radius=0.5"])
    with pytest.raises(SweepKeyError, match=r"^--set vision: loomlab run sets vision\.\* and "):
        parse_run_sets(["vision=1"])


def test_vision_settings_without_vision_perception_are_refused(tmp_path: Path, capsys) -> None:
    """Pins: --set vision.* with --perception truth (which runs no estimator) is one line that
    says to give --perception vision, before the trial and its folder."""
    out = tmp_path / "o"
    fail(capsys, [*QUICK, "--out", str(out), "--set", "vision.loom.fit_window_s=0.6"],
         "--set vision.*", "'truth'", "--perception vision")
    assert not out.exists()
