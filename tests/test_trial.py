"""The closed loop in PyBullet: outcomes, leader rule, sinks and the `loomlab run` command."""

from __future__ import annotations

import json
import logging
import math
import statistics
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from contract.percept import REGION_NAMES
from trials.analysis.band_tau import BandError, summarise
from trials.analysis.gap import analysed_path, gap_report, lateral_deviation
from trials.sim.stream import FrameSample, TrialMeta, TrialSummary, VehicleSample
from trials.sim.trial import LEADER, Trial, TrialConfig
from worlds.types import GoalLine

LOOMLAB = Path(sys.executable).with_name("loomlab")

POLE_AHEAD = """
name = "pole-ahead"
description = "a pole straight ahead of the start"
scale = 1.0
[bounds]
x = [-2.0, 12.0]
y = [-4.0, 4.0]
[ground]
seed = 1
[start]
entry = [[0.0, -1.0], [0.0, 1.0]]
mean = [0.0, 0.0]
position_std = 0.1
heading_deg = 0.0
heading_std_deg = 1.0
eye_height = 0.5
[goal]
line = [[10.0, -4.0], [10.0, 4.0]]
[[landmarks]]
id = "pole"
kind = "pole"
position = [3.0, 0.0]
radius = 0.15
height = 2.0
side = "right"
[[landmarks]]
id = "b"
kind = "tree"
position = [0.0, 2.5]
radius = 0.2
height = 3.0
side = "left"
[[landmarks]]
id = "c"
kind = "tree"
position = [11.0, 2.5]
radius = 0.2
height = 3.0
side = "left"
[plan]
# keeps 2.5 m right of the chord b-c, i.e. on y = 0, straight into the pole
default = "u_d[b,c]"
"""


def test_truth_trial_reaches_the_goal_in_the_default_corridor() -> None:
    r = Trial(TrialConfig(perception="truth", seed=3)).run()
    assert r.outcome == "goal" and r.metrics["success"] and r.collided_with is None
    assert r.metrics["min_clearance_m"] > 0.2  # seed 3 enters 0.5 m from the wood edge
    path = r.path()
    # The trial runs the whole plan: it ends at the first tick after the last plan feature (e)
    # is abeam, past the goal line at the end of the analysed range.
    world, step = r.world, r.config.speed / r.config.camera_hz
    e_x = world.landmark("e").position[0]
    assert e_x <= path[-1, 0] < e_x + 1.5 * step and path[-1, 0] > world.goal.line[0][0]
    extent = path[-1, 0] - path[0, 0]
    assert extent < r.metrics["path_length_m"] < 1.33 * extent
    assert [s.to_primitive for s in r.switches] == [str(p) for p in world.plan[1:]]
    # The pole (at x = 9, y = 0) is passed on the rover's right.
    at_pole = path[np.argmin(np.abs(path[:, 0] - 9.0))]
    assert at_pole[1] > 0.5
    assert [s.to_primitive for s in r.switches][:1] == ["u_d[b,c]"]


@pytest.mark.parametrize("seed", [0, 3])
def test_the_images_save_the_rover_whose_odometry_drifts(seed: int, seed_arms) -> None:
    """Under the default odometry noise (seed 0: heading bias -0.057 rad/s, seed 3: +0.038):
    with the images the rover follows the truth path to the goal; with the same odometry and
    the images withheld (blind: memory and odometry only) it collides."""
    report, arms = seed_arms(seed)
    assert abs(report["odometry_noise"]["omega_bias"]) >= 0.03
    assert arms["truth"].outcome == arms["vision"].outcome == "goal"
    assert arms["blind"].outcome == "collision" and arms["blind"].collided_with is not None
    assert report["mean_dev_m"] <= 0.3 and report["max_dev_m"] <= 1.0
    assert report["mean_dev_m_blind"] > 3 * report["mean_dev_m"]
    vision = arms["vision"].metrics
    assert vision["vision_share"] >= 0.7 and arms["blind"].metrics["vision_share"] == 0.0
    # noisy odometry and images: over 10 seeds the median error averages 0.07 (bench/trials.py)
    assert vision["tau_measurements"] > 100 and vision["tau_median_rel_err"] < 0.15
    assert set(report["tau_errors_by_primitive"]) >= {"u_c[pole]"}


def test_leader_is_followed_and_left_at_the_paper_rule() -> None:
    r = Trial(TrialConfig(perception="truth", seed=1, leader=True)).run()
    assert r.outcome == "goal"
    follower_switches = [s for s in r.switches if s.vehicle == "follower"]
    assert follower_switches[0].to_primitive == "u_f[leader]"
    assert follower_switches[1].to_primitive == "u_d[b,c]"
    assert "b closer than leader along x_f" in follower_switches[1].reason
    modes = np.array(r.logs["follower"].mode)
    alphas = [abs(p.leader.alpha) for p, m in zip(r.percepts, modes, strict=True)
              if m == "u_f[leader]" and p.leader is not None]
    assert len(alphas) > 100 and math.degrees(float(np.median(alphas))) < 5.0
    assert LEADER in r.logs and r.logs[LEADER].mode[0] == "u_c[pole]"


def test_collision_with_an_obstacle_ends_the_trial(tmp_path: Path) -> None:
    world = tmp_path / "pole-ahead.toml"
    world.write_text(POLE_AHEAD)
    r = Trial(TrialConfig(world=str(world), perception="truth", entry_noise=False,
                          timeout_s=20.0)).run()
    assert r.outcome == "collision" and r.collided_with == "pole"
    assert r.metrics["collisions"] == 1 and not r.metrics["success"]


def test_timeout_and_bad_settings() -> None:
    r = Trial(TrialConfig(perception="truth", timeout_s=0.5)).run()
    assert r.outcome == "timeout" and r.t_end == pytest.approx(0.5, abs=0.05)
    with pytest.raises(ValueError, match="perception must be one of"):
        TrialConfig(perception="sonar")
    with pytest.raises(ValueError, match="camera_hz"):
        TrialConfig(camera_hz=500.0)
    with pytest.raises(ValueError, match="width must be an integer"):
        TrialConfig(width=8)
    for seed in (-1, 1.5, True):  # a seed numpy would refuse with a message naming nothing
        with pytest.raises(ValueError, match="seed must be an integer >= 0"):
            TrialConfig(seed=seed)


def test_the_supervisor_in_a_world_without_its_plan_says_why() -> None:
    """The wall corridors' plans steer by tau balancing and list no primitives: asking for the
    supervisor there names the world and the way out, not the supervisor's 'plan is empty'."""
    with pytest.raises(ValueError, match="world 'wall-corridor' has no \\[plan\\] primitives "
                                         "for the supervisor \\(its plan steers with "
                                         "tau-balancing\\); use --controller plan"):
        Trial(TrialConfig(world="wall-corridor", perception="truth", controller="supervisor",
                          timeout_s=0.2)).run()


class _Recorder:
    def __init__(self) -> None:
        self.meta: TrialMeta | None = None
        self.vehicles: list[VehicleSample] = []
        self.frames: list[FrameSample] = []
        self.summary: TrialSummary | None = None
        self.switches: list = []

    def start(self, meta: TrialMeta) -> None:
        self.meta = meta

    def vehicle(self, sample: VehicleSample) -> None:
        self.vehicles.append(sample)

    def frame(self, sample: FrameSample) -> None:
        self.frames.append(sample)

    def switch(self, event) -> None:
        self.switches.append(event)

    def close(self, summary: TrialSummary | None) -> None:
        self.summary = summary


class _Broken(_Recorder):
    def vehicle(self, sample: VehicleSample) -> None:
        raise RuntimeError("disk full")


def test_sinks_observe_the_stream_and_a_failing_sink_never_stops_the_trial(caplog) -> None:
    good, bad = _Recorder(), _Broken()
    cfg = TrialConfig(perception="truth", timeout_s=2.0, render_frames=True, width=64,
                      height=48)
    with caplog.at_level(logging.WARNING):
        r = Trial(cfg, sinks=[good, bad]).run()
    assert r.outcome == "timeout"
    assert good.meta is not None and "bamberger-corridor" in good.meta.world_text
    assert len(good.vehicles) == len(r.logs["follower"].t) == len(good.frames)
    assert good.frames[0].rgb.shape == (48, 64, 3)
    assert good.summary is not None and good.summary.outcome == "timeout"
    warnings = [rec for rec in caplog.records if "disk full" in rec.getMessage()]
    assert len(warnings) == 1


def test_lateral_deviation() -> None:
    ref = np.array([[0.0, 0.0], [10.0, 0.0]])
    path = np.array([[1.0, 0.5], [5.0, -0.2], [12.0, 0.0]])
    assert lateral_deviation(path, ref) == pytest.approx([0.5, 0.2, 2.0])


def test_analysed_path_ends_at_its_first_tick_past_the_goal_line() -> None:
    """Up to and including the first sample past the goal line x = 12 m; the whole path when
    it never crosses it."""
    path = np.column_stack([0.5 + np.arange(16.0), np.zeros(16)])  # x = 0.5 ... 15.5 m
    goal = GoalLine(((12.0, -5.0), (12.0, 5.0)))

    def result(p: np.ndarray) -> SimpleNamespace:  # what analysed_path reads of a TrialResult
        return SimpleNamespace(path=lambda vehicle=None: p, world=SimpleNamespace(goal=goal))

    cut = analysed_path(result(path))
    assert cut[-1, 0] == 12.5 and len(cut) == 13  # x = 11.5 -> 12.5 crosses x = 12
    short = path[:10]  # never reaches x = 12: the whole path
    np.testing.assert_array_equal(analysed_path(result(short)), short)


def test_lateral_deviation_from_a_single_point_and_a_bent_reference() -> None:
    """A one-point reference: the distance to it. An L-shaped one: to the nearest leg, or its
    corner (6, -2) -> (4, 0)."""
    assert lateral_deviation([[4.0, 5.0], [1.0, 1.0]], [[1.0, 1.0]]) == pytest.approx([5.0, 0.0])
    ref = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]  # an L: the nearest of its two legs
    path = [[2.0, 1.0], [5.0, 3.0], [6.0, -2.0], [1.0, 3.0]]
    assert lateral_deviation(path, ref) == pytest.approx([1.0, 1.0, math.hypot(2, 2), 3.0])


def test_summarise_band_errors_per_band_and_over_all() -> None:
    """Per band in REGION_NAMES order and over all: n, median and the 90th percentile
    (statistics.quantiles, inclusive: numpy's linear rule); [0.5, 0.9] gives 0.7 and
    0.5 + 0.9 · 0.4 = 0.86."""
    errs = [BandError(REGION_NAMES[-1], 1.0, 1.0, e, 0.0) for e in (0.1, 0.2, 0.3, 0.4)]
    errs += [BandError(REGION_NAMES[0], 1.0, 1.0, e, 0.0) for e in (0.5, 0.9)]
    out = summarise(errs)
    assert list(out) == [REGION_NAMES[0], REGION_NAMES[-1], "all"]
    every = [0.1, 0.2, 0.3, 0.4, 0.5, 0.9]
    assert out["all"]["n"] == 6
    assert out["all"]["median_rel_err"] == pytest.approx(statistics.median(every))
    assert out["all"]["p90_rel_err"] == pytest.approx(
        statistics.quantiles(every, n=10, method="inclusive")[-1])
    assert out[REGION_NAMES[0]] == pytest.approx({"n": 2, "median_rel_err": 0.7,
                                                  "p90_rel_err": 0.86})


def test_loomlab_run_writes_its_outputs(tmp_path: Path) -> None:
    out = subprocess.run(
        [str(LOOMLAB), "run", "--perception", "truth", "--duration", "3", "--out",
         str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "outcome" in out.stdout and "timeout" in out.stdout and str(tmp_path) in out.stdout
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["metrics"]["outcome"] == "timeout"
    assert (tmp_path / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    mp4 = (tmp_path / "camera.mp4").read_bytes()
    assert b"ftyp" in mp4[:32] and b"avc1" in mp4  # H.264 in an mp4 container


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_vision_in_the_loop_reaches_the_goal(seed: int) -> None:
    r = Trial(TrialConfig(seed=seed)).run()
    assert r.outcome == "goal", r.metrics


@pytest.mark.slow
def test_blind_fails_in_at_least_half_of_the_seeds() -> None:
    """The default odometry noise is hard enough that memory and odometry alone fail."""
    outcomes = [Trial(TrialConfig(seed=s, perception="blind")).run().outcome for s in range(10)]
    assert sum(o == "goal" for o in outcomes) <= 5, outcomes


def test_perfect_odometry_blind_and_truth_agree() -> None:
    """With perfect odometry, memory alone drives the truth path (the reason the ablation needs
    drift): blind deviates from truth by centimetres."""
    from robots.odometry import OdometryNoiseModel

    report, arms = gap_report(TrialConfig(seed=1, odometry_noise=OdometryNoiseModel.none()),
                              arms=("truth", "blind"))
    assert arms["blind"].outcome == arms["truth"].outcome == "goal"
    assert report["mean_dev_m_blind"] < 0.05


def test_sinks_are_closed_when_the_trial_fails() -> None:
    from trials.sim.plugins import PluginError

    def failing(percept):
        if percept.t > 0.5:
            raise RuntimeError("simulated controller fault")
        return 0.0

    rec = _Recorder()
    rec.summary = "not closed"  # type: ignore[assignment]
    trial = Trial(TrialConfig(perception="truth", timeout_s=2.0, controller=lambda ctx: failing),
                  sinks=[rec])
    with pytest.raises(PluginError, match="simulated controller fault"):
        trial.run()
    assert rec.summary is None and len(rec.vehicles) > 10


def test_dispatch_routes_records_and_rejects_others() -> None:
    from trials.sim.stream import dispatch

    rec = _Recorder()
    summary = TrialSummary(1.0, "goal", {})
    dispatch(rec, summary)
    assert rec.summary is summary
    with pytest.raises(TypeError, match="not a trial stream record: str"):
        dispatch(rec, "frame")


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_vision_follower_follows_under_odometry_noise(seed: int) -> None:
    """A vision follower with drifting odometry keeps |alpha| small while following and leaves
    the leader at the paper's rule (b closer than the leader along x_f)."""
    r = Trial(TrialConfig(seed=seed, leader=True)).run()
    assert r.outcome == "goal"
    modes = r.logs["follower"].mode
    alphas = [abs(q.leader.alpha) for q, m in zip(r.truth_percepts, modes, strict=True)
              if m == "u_f[leader]" and q.leader is not None]
    assert len(alphas) > 100 and math.degrees(float(np.median(alphas))) < 5.0
    assert any(s.vehicle == "follower" and s.from_primitive == "u_f[leader]"
               and s.to_primitive == "u_d[b,c]" and "closer than leader" in s.reason
               for s in r.switches)


@pytest.mark.slow
def test_vision_with_perfect_odometry_stays_on_the_truth_path() -> None:
    """The acceptance's bound is on the mean over seeds (bench/trials.py: 10 seeds)."""
    from robots.odometry import OdometryNoiseModel

    devs = []
    for seed in (0, 3, 6):
        report, arms = gap_report(TrialConfig(seed=seed,
                                              odometry_noise=OdometryNoiseModel.none()),
                                  arms=("truth", "vision"))
        assert arms["vision"].outcome == "goal" and report["mean_dev_m"] <= 0.2
        devs.append(report["mean_dev_m"])
    assert float(np.mean(devs)) <= 0.1, devs


def test_loomlab_run_blind_with_fixed_odometry_noise(tmp_path: Path) -> None:
    out = subprocess.run(
        [str(LOOMLAB), "run", "--perception", "blind", "--duration", "2", "--no-video",
         "--odometry-noise", "omega_bias_min=0.05,omega_bias_max=0.05,omega_bias_sign=-1",
         "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "heading bias -0.050 rad/s" in out.stdout
    metrics = json.loads((tmp_path / "results.json").read_text())["metrics"]
    assert metrics["odometry_noise"]["omega_bias"] == pytest.approx(-0.05)
    bad = subprocess.run([str(LOOMLAB), "run", "--odometry-noise", "bias=3"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "KEY one of" in bad.stderr


# -- the gap report in a wall corridor: the bands' τ errors -----------------------------------


def test_band_errors_measure_the_vision_against_an_independent_wall_truth() -> None:
    """``loomlab gap``'s band errors (trials.analysis.band_tau) in ``wall-corridor``: the
    truth of the extreme bands, which see only the side walls in the first metres, equals the
    trimmed mean of the exact τ of the same tracks' wall points from tests/wall_helpers.py's
    ray caster (written independently of vision.view and worlds.geometry), and the vision's
    bands lie close to it."""
    from scipy.stats import trim_mean
    from wall_helpers import WallCorridor

    from contract.percept import REGION_NAMES
    from trials.analysis.band_tau import BandErrors
    from vision.regions import region_members

    walls = WallCorridor(half_width=0.75, height=2.5)  # the world file's inner faces
    trial = Trial(TrialConfig(world="wall-corridor", seed=0, timeout_s=3.0, render_frames=False))
    run = trial.start()
    bands = BandErrors(trial.geometry)
    checked, errs = 0, []
    try:
        while not run.done:
            measured = {e.band: e for e in bands.measure(run)}
            est = run.subject.perceiver.estimator
            cam = run.subject.camera
            cfg = est.config.region_tau
            pose = run.pose
            speed = run.subject.rover.true_twist()[0]
            tracks = est.last.tracks if est.last is not None else None
            for k in (0, len(REGION_NAMES) - 1):  # the extreme bands
                name = REGION_NAMES[k]
                if name not in measured or tracks is None:
                    continue
                sel = region_members(tracks, est.view, cfg) == k
                truth = walls.pixel_tau(tracks.points[sel], (pose.x, pose.y, pose.theta), speed,
                                        cam.intrinsics, cam.mount.offset_m)
                truth = np.clip(truth[np.isfinite(truth)], -cfg.tau_clip_s, cfg.tau_clip_s)
                ref = float(trim_mean(truth, cfg.trim_fraction))
                assert measured[name].truth_tau_s == pytest.approx(ref, rel=1e-6)
                errs.append(abs(measured[name].tau_s - ref) / ref)
                checked += 1
            run.act()
    finally:
        run.close()
    assert checked > 100
    assert float(np.median(errs)) < 0.1


def test_gap_in_a_wall_corridor_reports_the_bands_tau_errors(capsys) -> None:
    """A wall corridor has no landmarks and its vision arm steers on the bands (tau balancing):
    the report gives the bands' τ errors (truth in the τ window) and says so; the command's
    table has rows, never a header followed by nothing."""
    from trials.cli.gap import tau_error_lines
    from trials.sim.task import TAU_WINDOW_S

    report, _ = gap_report(TrialConfig(world="wall-corridor", seed=0, timeout_s=4.0),
                           arms=("truth", "vision"))
    assert report["tau_errors_measured_on"] == "bands"
    bands = report["region_tau_errors_by_band"]
    assert bands["extreme_left"]["n"] > 50 and bands["extreme_right"]["n"] > 50
    assert sum(e["n"] for k, e in bands.items() if k != "all") == bands["all"]["n"]
    assert bands["all"]["median_rel_err"] < 0.1
    lines = tau_error_lines(report)
    assert "by region band" in lines[0] and f"{TAU_WINDOW_S[1]:g} s" in lines[0]
    assert len(lines) == 1 + len(bands) and lines[-1].split()[0] == "all"
    # nothing to report: one explicit line
    empty = {"tau_errors_measured_on": "bands", "tau_errors_by_primitive": {},
             "region_tau_errors_by_band": {}}
    assert len(tau_error_lines(empty)) == 1 and "none" in tau_error_lines(empty)[0]
    assert "none" in tau_error_lines({"tau_errors_measured_on": "landmarks",
                                      "tau_errors_by_primitive": {}})[0]
