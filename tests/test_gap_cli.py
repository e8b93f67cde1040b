"""What ``loomlab gap`` prints and writes, against hand-built reports.

The three arms' trials are slow, so ``trials.cli.gap.gap_report`` and ``plot_arms`` are
replaced by stand-ins: the first returns a report dict written out below (the keys of
``trials.analysis.gap.gap_report``, values chosen so that no printed digit sits on a rounding
edge) and records the configuration it was given; the second writes a real 4 x 3 PNG to the
path it is handed. Each expected line is written out by hand from those numbers. The real
report's keys are pinned by tests/test_trial.py (``tau_error_lines`` on a wall corridor).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

import trials.cli.gap as gap
from tests.cli_helpers import fail
from trials.cli.gap import tau_error_lines
from trials.cli.main import main
from trials.sim.config import TrialConfig
from trials.sim.task import TAU_WINDOW_S

LO, HI = TAU_WINDOW_S
WINDOW = f"{LO:g} s < tau < {HI:g} s"

#: the default corridor, seed 4: vision reaches the goal, blind collides (share 0: it never
#: measured a landmark that was in view)
LANDMARKS = {
    "seed": 4, "world": "bamberger-corridor",
    "odometry_noise": {"omega_bias": -0.0571, "v_scale": 0.0312, "v_std": 0.01,
                       "omega_std": 0.02},
    "outcome_truth": "goal", "min_clearance_m_truth": 1.2341,
    "outcome_vision": "goal", "min_clearance_m_vision": 1.0849,
    "mean_dev_m": 0.0421, "max_dev_m": 0.1307, "mean_dev_m_whole": 0.0702,
    "max_dev_m_whole": 0.2519, "vision_share_vision": 0.9612,
    "outcome_blind": "collision", "min_clearance_m_blind": 0.0031,
    "mean_dev_m_blind": 0.9412, "max_dev_m_blind": 2.5004, "mean_dev_m_whole_blind": 1.1043,
    "max_dev_m_whole_blind": 3.0172, "vision_share_blind": 0.0,
    "tau_errors_measured_on": "landmarks",
    "tau_errors_by_primitive": {
        "approach": {"n": 120, "median_rel_err": 0.0412, "p90_rel_err": 0.1834},
        "all": {"n": 1234, "median_rel_err": 0.0521, "p90_rel_err": 0.2013}},
}

#: a wall corridor, truth and vision only: tau balancing on the bands, no landmark ever in
#: view (vision_share None); the primitive table is there but is not the one to show
BANDS = {
    "seed": 0, "world": "wall-corridor",
    "odometry_noise": {"omega_bias": 0.0123, "v_scale": -0.0251, "v_std": 0.0,
                       "omega_std": 0.0},
    "outcome_truth": "goal", "min_clearance_m_truth": 0.4512,
    "outcome_vision": "timeout", "min_clearance_m_vision": 0.3987,
    "mean_dev_m": 0.0133, "max_dev_m": 0.0461, "mean_dev_m_whole": 0.0158,
    "max_dev_m_whole": 0.0522, "vision_share_vision": None,
    "tau_errors_measured_on": "bands",
    "tau_errors_by_primitive": {"approach": {"n": 3, "median_rel_err": 0.9, "p90_rel_err": 0.9}},
    "region_tau_errors_by_band": {
        "extreme_left": {"n": 77, "median_rel_err": 0.0312, "p90_rel_err": 0.0871},
        "all": {"n": 154, "median_rel_err": 0.0298, "p90_rel_err": 0.0903}},
}


class _Arms:
    """Stand-ins for ``gap_report`` and ``plot_arms``; records what the command gave them."""

    def __init__(self, report: dict[str, Any], arms: tuple[str, ...], plot_fails: bool = False):
        self.report, self.plot_fails = report, plot_fails
        self.results = {arm: object() for arm in arms}  # the command only iterates them
        self.configs: list[TrialConfig] = []
        self.plotted: list[tuple[object, Path]] = []

    def gap_report(self, config: TrialConfig) -> tuple[dict[str, Any], dict[str, object]]:
        self.configs.append(config)
        return self.report, self.results

    def plot_arms(self, results: object, path: Path) -> None:
        self.plotted.append((results, Path(path)))
        if self.plot_fails:  # a figure cut short: half a file, then the disk is full
            Path(path).write_bytes(b"\x89PNG\r\n")
            raise OSError(28, "No space left on device")
        Image.new("RGB", (4, 3), (200, 30, 30)).save(path, format="PNG")


def _gap(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], arms: _Arms,
         *argv: str) -> list[str]:
    """Run ``loomlab gap ARGV`` with the stand-ins; it must exit 0; returns stdout's lines."""
    monkeypatch.setattr(gap, "gap_report", arms.gap_report)
    monkeypatch.setattr(gap, "plot_arms", arms.plot_arms)
    capsys.readouterr()
    assert main(["gap", *argv]) == 0
    return capsys.readouterr().out.splitlines()


def test_the_printed_lines_of_a_three_arm_report(monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: the noise line (signed bias in rad/s, 3 decimals; signed speed scale in %, one
    decimal); one line per arm with its outcome and clearance (2 decimals), and for vision and
    blind their own deviations from truth up to the goal line (mean, max) and over the whole run
    (mean, max), 3 decimals, and their own vision_share (2 decimals; 0 is 0.00); the τ table
    per primitive; the files written."""
    out = tmp_path / "o"
    lines = _gap(monkeypatch, capsys, _Arms(LANDMARKS, ("truth", "vision", "blind")),
                 "--seed", "4", "--out", str(out))
    assert lines == [
        "seed 4: odometry heading bias -0.057 rad/s, speed scale +3.1%",
        "  truth   goal           min clearance 1.23 m",
        "  vision  goal           min clearance 1.08 m, deviation from truth mean 0.042 m, "
        "max 0.131 m up to the goal line (whole run 0.070, 0.252 m), vision_share 0.96",
        "  blind   collision      min clearance 0.00 m, deviation from truth mean 0.941 m, "
        "max 2.500 m up to the goal line (whole run 1.104, 3.017 m), vision_share 0.00",
        f"time-to-transit errors of the vision arm by primitive (measured landmarks, {WINDOW}):",
        "  approach       n=120   median 0.041  p90 0.183",
        "  all            n=1234  median 0.052  p90 0.201",
        f"wrote {out / 'gap.json'} and {out / 'gap.png'}",
    ]


def test_the_printed_lines_of_a_wall_corridor_report(monkeypatch, tmp_path: Path,
                                                     capsys) -> None:
    """Pins: two arms give two arm lines; a vision_share of None (no landmark ever in view) is
    '-'; a negative speed scale keeps its sign; the bands' τ table, not the primitives'."""
    out = tmp_path / "o"
    lines = _gap(monkeypatch, capsys, _Arms(BANDS, ("truth", "vision")), "--out", str(out))
    assert lines == [
        "seed 0: odometry heading bias +0.012 rad/s, speed scale -2.5%",
        "  truth   goal           min clearance 0.45 m",
        "  vision  timeout        min clearance 0.40 m, deviation from truth mean 0.013 m, "
        "max 0.046 m up to the goal line (whole run 0.016, 0.052 m), vision_share -",
        "time-to-transit errors of the vision arm by region band (valid bands against the "
        f"truth of their member tracks, {WINDOW}):",
        "  extreme_left   n=77    median 0.031  p90 0.087",
        "  all            n=154   median 0.030  p90 0.090",
        f"wrote {out / 'gap.json'} and {out / 'gap.png'}",
    ]


def test_tau_error_lines_with_nothing_to_report_is_one_line_saying_why() -> None:
    """Pins the three 'none' lines: no vision arm at all; a vision arm with no measured
    landmark (landmark worlds); one with no valid band (band worlds)."""
    truth_only = {k: v for k, v in LANDMARKS.items()
                  if k.endswith("_truth") or k in ("seed", "world", "odometry_noise")}
    assert tau_error_lines(truth_only) == ["time-to-transit errors: none (no vision arm)"]
    assert tau_error_lines({**LANDMARKS, "tau_errors_by_primitive": {}}) == [
        f"time-to-transit errors of the vision arm by primitive (measured landmarks, {WINDOW}): "
        "none (no measured landmark with a true tau in the window)"]
    assert tau_error_lines({**BANDS, "tau_errors_by_primitive": {},
                            "region_tau_errors_by_band": {}}) == [
        "time-to-transit errors of the vision arm by region band (valid bands against the "
        f"truth of their member tracks, {WINDOW}): none (no valid band with a truth in the "
        "window)"]


def test_gap_json_is_the_report_and_gap_png_is_the_figure_of_the_arms(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: --out holds exactly gap.json (the report, read back equal) and gap.png (the image
    plot_arms drew, of the results gap_report returned), nothing left under a temporary name."""
    out = tmp_path / "o"
    arms = _Arms(LANDMARKS, ("truth", "vision", "blind"))
    _gap(monkeypatch, capsys, arms, "--out", str(out))
    assert sorted(p.name for p in out.iterdir()) == ["gap.json", "gap.png"]
    assert json.loads((out / "gap.json").read_text()) == LANDMARKS
    with Image.open(out / "gap.png") as im:
        assert (im.format, im.size) == ("PNG", (4, 3))
    [(results, _)] = arms.plotted
    assert results is arms.results


def test_a_figure_that_fails_half_way_leaves_no_gap_png(monkeypatch, tmp_path: Path,
                                                        capsys) -> None:
    """Pins: gap.png is written under a temporary name and renamed, so a plot that fails part
    of the way leaves no file that looks like a figure (the report, written before, stays)."""
    out = tmp_path / "o"
    arms = _Arms(LANDMARKS, ("truth", "vision", "blind"), plot_fails=True)
    monkeypatch.setattr(gap, "gap_report", arms.gap_report)
    monkeypatch.setattr(gap, "plot_arms", arms.plot_arms)
    fail(capsys, ["gap", "--out", str(out)], "No space left on device")
    assert sorted(p.name for p in out.iterdir()) == ["gap.json"]


def test_the_options_reach_the_trial_config(monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins: --world, --seed, --leader, the noise and camera options and --set reach the
    configuration the arms run."""
    arms = _Arms(BANDS, ("truth", "vision"))
    _gap(monkeypatch, capsys, arms, "--world", "wall-corridor", "--seed", "7", "--leader",
         "--pixel-noise", "3", "--latency-frames", "2", "--odometry-noise", "v_std=0.02",
         "--set", "supervisor.safety_radius=0.4", "--out", str(tmp_path / "o"))
    [c] = arms.configs
    assert (c.world, c.seed, c.leader) == ("wall-corridor", 7, True)
    assert (c.pixel_std, c.latency_frames, c.odometry_noise.v_std) == (3.0, 2, 0.02)
    assert c.supervisor is not None and c.supervisor.safety_radius == 0.4


def test_the_defaults_are_the_default_world_seed_0_no_leader_and_out_gap(
        monkeypatch, tmp_path: Path, capsys) -> None:
    """Pins the documented defaults (``loomlab gap --help``): the default world, seed 0, no
    leader, the default noise, and the folder out/gap."""
    monkeypatch.chdir(tmp_path)
    arms = _Arms(LANDMARKS, ("truth", "vision", "blind"))
    lines = _gap(monkeypatch, capsys, arms)
    [c] = arms.configs
    d = TrialConfig()
    assert (c.world, c.seed, c.leader) == (d.world, 0, False)
    assert (c.odometry_noise, c.pixel_std, c.supervisor) == (d.odometry_noise, d.pixel_std,
                                                              d.supervisor)
    assert sorted(p.name for p in (tmp_path / "out" / "gap").iterdir()) == ["gap.json", "gap.png"]
    assert lines[-1] == f"wrote {Path('out/gap/gap.json')} and {Path('out/gap/gap.png')}"


def test_an_out_that_is_a_file_is_refused_before_any_arm_runs(monkeypatch, tmp_path: Path,
                                                              capsys) -> None:
    """Pins: a bad --out is one error line naming it, and no arm ran (minutes lost otherwise)."""
    taken = tmp_path / "taken"
    taken.write_text("a file, not a folder")
    arms = _Arms(LANDMARKS, ("truth", "vision", "blind"))
    monkeypatch.setattr(gap, "gap_report", arms.gap_report)
    fail(capsys, ["gap", "--out", str(taken)], "--out", "not a folder")
    assert arms.configs == []
