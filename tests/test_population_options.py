"""``loomlab population``: each option reaches the population it asks for, and the printed
summary says what the files it writes hold.

Truth mode runs short kinematic populations, or a stand-in for ``run_truth_population`` that
returns the hand-worked tracks of :func:`tests.test_pathstats._lines_and_late_starters` (22
lines crossing the analysed range, 8 first seen past x = 0). Vision mode never starts PyBullet
here: a stand-in for ``run_vision_population`` records what it is asked for and returns two
straight rover tracks and a result with their outcomes and control modes.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pathstats.tracks import read_tracks
from tests.cli_helpers import fail
from tests.test_pathstats import _lines_and_late_starters, line
from trials.analysis import figures as trial_figures
from trials.cli.main import main
from trials.population import truth, vision
from trials.population.truth import PopulationResult
from trials.sim.config import default_supervisor_config
from worlds.loader import load_world

TICK = 1 / 131.5  # the truth population's control and sampling period (s)
FIGURES = {f"{n}.png" for n in ("mean_path", "groups", "paths", "rate", "correlations")}


def _population(capsys: pytest.CaptureFixture[str], *argv: str) -> list[str]:
    """``loomlab population ARGV``; must succeed; returns the printed lines."""
    capsys.readouterr()
    assert main(["population", *argv]) == 0
    return capsys.readouterr().out.splitlines()


def _stats(out: Path) -> dict:
    return json.loads((out / "stats.json").read_text())


def _r(v: float | None) -> str:
    return "n/a" if v is None else f"{v:+.3f}"


# --- truth mode -------------------------------------------------------------------------------

def test_the_printed_summary_says_what_stats_json_holds(tmp_path: Path, capsys) -> None:
    """Seed 4 over [0, 20] s: 28 vehicles, some of them crash, so the statistics (the goal's)
    hold fewer than paths.csv; --no-figures writes the three data files alone."""
    out = tmp_path / "o"
    lines = _population(capsys, "--window", "0", "20", "--seed", "4", "--no-figures",
                        "--out", str(out))
    assert {p.name for p in out.iterdir()} == {"paths.csv", "stats.json", "switches.json"}
    s = _stats(out)
    n = len(read_tracks(out / "paths.csv"))
    o = s["population"]["outcomes"]
    assert set(o) == {"collision", "goal"} and sum(o.values()) == n
    assert s["trajectories"] == o["goal"] < n
    assert lines[0] == (f"{n} vehicles in bamberger-corridor (collision {o['collision']}, "
                        f"goal {o['goal']}); {o['goal']} in the statistics (goal)")
    p, ks = s["emergence"]["counts"]["probabilities"], s["emergence"]["ks"]
    assert lines[1] == (f"emergence: P(0) {p['P0']:.3f}, P(1) {p['P1']:.3f}, "
                        f"P(>=2) {p['P2+']:.3f}; KS p = {ks['p']:.3f}")
    classes = s["classes"]
    assert lines[2] == (f"pairs {s['pairs']}, classes C1 {classes['C1']}, C2 {classes['C2']}, "
                        f"C3 {classes['C3']}, C4 {classes['C4']}")
    mp = s["mean_path"]  # 20 paths and more: the ellipses are drawn, no message
    assert not mp["message"] and mp["major_mean_m"] is not None
    g = s["groups"]
    assert g["G2_minus_G1_mean_y_m"] is not None and g["G2_minus_G1_route_m"] is not None
    assert lines[3] == (f"G2 - G1: mean y {_r(g['G2_minus_G1_mean_y_m'])} m, route "
                        f"{_r(g['G2_minus_G1_route_m'])} m")
    c = s["correlations"]
    assert lines[4] == (f"R: window {_r(c['window']['r'])}, mean y {_r(c['mean_y']['r'])}, "
                        f"route {_r(c['route']['r'])}")
    assert lines[5] == f"wrote {out}/paths.csv, stats.json, switches.json"
    assert len(lines) == 6


@pytest.fixture
def hand_worked(monkeypatch: pytest.MonkeyPatch) -> list:
    """``run_truth_population`` returns the 30 hand-worked tracks; the 22 lines reached the goal,
    the 8 late starters crashed. Returns the list of the configs it was called with."""
    configs: list = []

    def stand_in(world, config):
        configs.append(config)
        tracks, _, _ = _lines_and_late_starters()
        outcomes = {t.id: "collision" if t.id.startswith("late") else "goal" for t in tracks}
        return PopulationResult(world, config, np.array([t.emergence for t in tracks]),
                                tracks, outcomes)

    monkeypatch.setattr(truth, "run_truth_population", stand_in)
    return configs


def test_a_hand_worked_population_with_select_all(hand_worked: list, tmp_path: Path,
                                                  capsys) -> None:
    """--select all keeps the 8 crashed late starters, which the statistics then leave out
    (they start past x = 0). The emergences 0, 3, ..., 63 s and 100, 103, ..., 121 s fall in
    30 of the 130 bins of [0, 130] s, one in each: P(0) = 100/130, P(1) = 30/130; lines 3 s
    apart at 10.17 m/s never come within 10 m: no pairs, all 22 in C1, no G2."""
    out = tmp_path / "o"
    lines = _population(capsys, "--select", "all", "--window", "0", "130", "--rate", "0.5",
                        "--seed", "2", "--collision-target", "feature", "--no-figures",
                        "--out", str(out))
    [config] = hand_worked
    assert (config.rate, config.window, config.seed, config.times,
            config.collision_target) == (0.5, (0.0, 130.0), 2, None, "feature")
    s = _stats(out)
    assert s["population"]["selected"] == "all" and s["trajectories"] == 22
    assert lines[0] == ("30 vehicles in bamberger-corridor (collision 8, goal 22); 22 in the "
                        "statistics (all); 8 start past x = 0 m and are left out")
    ks = s["emergence"]["ks"]
    assert (ks["rate"], ks["estimated_rate"]) == (0.5, False)  # the --rate given
    assert lines[1] == f"emergence: P(0) 0.769, P(1) 0.231, P(>=2) 0.000; KS p = {ks['p']:.3f}"
    assert lines[2] == "pairs 0, classes C1 22, C2 0, C3 0, C4 0"
    assert lines[3] == "G2 - G1: mean y n/a m, route n/a m"
    assert lines[4].startswith("R: window ") and lines[4].endswith(", mean y n/a, route n/a")
    assert lines[5] == f"wrote {out}/paths.csv, stats.json, switches.json"
    assert len(read_tracks(out / "paths.csv")) == 30


def test_the_goal_is_the_default_selection(hand_worked: list, tmp_path: Path, capsys) -> None:
    """Without --select the crashed late starters are not in the statistics, so none is left
    out; the 22 lines are."""
    out = tmp_path / "o"
    lines = _population(capsys, "--window", "0", "130", "--no-figures", "--out", str(out))
    assert lines[0] == ("30 vehicles in bamberger-corridor (collision 8, goal 22); 22 in the "
                        "statistics (goal)")
    assert _stats(out)["left_out"] == {"start_past_x_min": 0, "never_reach_x_min": 0}


def test_the_times_of_a_file_are_the_vehicles_emergences(tmp_path: Path, capsys) -> None:
    """Four times, unsorted, under a header ``t`` with a comment: each vehicle's first sample is
    the first tick at or after its time. Their window [0.5, 9] s holds 8 whole 1 s bins from
    0.5 s; 0.5, 2 and 7.25 s fall in three of them (9 s is in the partial bin dropped):
    P(0) 5/8, P(1) 3/8. Vehicles 1.5 s and more apart never pair: 4 in C1, no G2, no
    correlation, and 4 paths are too few for the ellipses, which the summary says."""
    times = tmp_path / "times.csv"
    times.write_text("# emergences\nt\n7.25\n0.5\n9.0\n2.0\n")
    out = tmp_path / "o"
    lines = _population(capsys, "--times", str(times), "--no-figures", "--out", str(out))
    first = sorted(tr.t[0] for tr in read_tracks(out / "paths.csv"))
    for t, t_emerged in zip(first, (0.5, 2.0, 7.25, 9.0), strict=True):
        assert t_emerged - 1e-6 <= t < t_emerged + TICK
    s = _stats(out)
    assert s["emergence"]["window_s"] == [0.5, 9.0] and s["emergence"]["n"] == 4
    assert s["emergence"]["ks"]["rate"] == pytest.approx(4 / 8.5)
    assert s["population"]["config"]["times"] == 4
    assert lines[0] == "4 vehicles in bamberger-corridor (goal 4); 4 in the statistics (goal)"
    assert lines[1].startswith("emergence: P(0) 0.625, P(1) 0.375, P(>=2) 0.000; KS p = ")
    assert lines[2:] == ["pairs 0, classes C1 4, C2 0, C3 0, C4 0",
                         "ellipses skipped: at most 4 trajectories at any step (need 20)",
                         "G2 - G1: mean y n/a m, route n/a m",
                         "R: window n/a, mean y n/a, route n/a",
                         f"wrote {out}/paths.csv, stats.json, switches.json"]


def test_times_shorter_than_one_bin_have_no_counts(tmp_path: Path, capsys) -> None:
    """Emergences at 0 and 0.5 s: their window holds no whole 1 s bin, so no P(k)."""
    times = tmp_path / "times.txt"
    times.write_text("0\n0.5\n")
    out = tmp_path / "o"
    lines = _population(capsys, "--times", str(times), "--no-figures", "--out", str(out))
    assert _stats(out)["emergence"]["counts"] is None
    assert lines[1].startswith("emergence: P(0) n/a, P(1) n/a, P(>=2) n/a; KS p = ")


def test_rate_window_and_seed_reach_the_population(tmp_path: Path, capsys) -> None:
    """Every vehicle emerges within --window (it enters at the first tick from then); the
    tests take the --rate given; one seed gives one population, another a different one."""
    runs = {}
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        out = tmp_path / name
        _population(capsys, "--rate", "0.5", "--window", "2", "12", "--seed", seed,
                    "--no-figures", "--out", str(out))
        runs[name] = (out / "paths.csv").read_text()
        s = _stats(out)
        config = s["population"]["config"]
        assert (config["rate"], config["window"], config["seed"]) == (0.5, [2.0, 12.0],
                                                                      int(seed))
        assert s["emergence"]["window_s"] == [2.0, 12.0]
        assert (s["emergence"]["ks"]["rate"], s["emergence"]["ks"]["estimated_rate"]) == (
            0.5, False)
        starts = [tr.t[0] for tr in read_tracks(out / "paths.csv")]
        assert starts and all(2.0 <= t < 12.0 + TICK for t in starts)
    assert runs["a"] == runs["b"] != runs["c"]


def test_the_defaults_are_the_documented_ones(tmp_path: Path, monkeypatch, capsys) -> None:
    """No --out, --world, --seed, --rate, --select or --collision-target: out/population in
    the working folder, the Bamberger corridor, seed 0, θ = 0.961 1/s, the goal's vehicles,
    the leader plan's next primitive."""
    monkeypatch.chdir(tmp_path)
    _population(capsys, "--window", "0", "5", "--no-figures")
    out = tmp_path / "out" / "population"
    assert {p.name for p in out.iterdir()} == {"paths.csv", "stats.json", "switches.json"}
    s = _stats(out)
    p = s["population"]
    assert p["world"] == "bamberger-corridor" and p["selected"] == "goal"
    assert (p["config"]["seed"], p["config"]["rate"], p["config"]["collision_target"]) == (
        0, 0.961, "next")
    assert (s["emergence"]["ks"]["rate"], s["emergence"]["ks"]["estimated_rate"]) == (0.961,
                                                                                     False)


# --- vision mode (stand-ins for the PyBullet run) ----------------------------------------------

def _vision_result(outcomes: dict[str, str], modes: dict[str, list[str]]) -> SimpleNamespace:
    return SimpleNamespace(vehicle_metrics={n: {"outcome": o} for n, o in outcomes.items()},
                           logs={n: SimpleNamespace(mode=m) for n, m in modes.items()})


#: r1 follows r0 1 s (1 m) behind it and 0.1 m to its side; r1 steers with u_f 3 ticks of 4
ROVERS = [line("r0", 0.0, (-1.0, 0.5), speed=1.0, duration=14.0),
          line("r1", 1.0, (-1.0, 0.6), speed=1.0, duration=14.0)]
RESULT = _vision_result({"r0": "goal", "r1": "collision"},
                        {"r0": ["u_c[pole]"] * 4,
                         "r1": ["u_c[pole]", "u_f[leader]", "u_f[leader]", "u_f[leader]"]})


@pytest.fixture
def vision_run(monkeypatch: pytest.MonkeyPatch) -> SimpleNamespace:
    """Stand-ins for ``run_vision_population`` (returns :data:`RESULT` and :data:`ROVERS`, or
    ``calls.returns``) and the trajectory figure; ``calls`` records their arguments."""
    calls = SimpleNamespace(run=[], plot=[], returns=(RESULT, ROVERS))

    def run(n, **kw):
        calls.run.append((n, kw))
        return calls.returns

    monkeypatch.setattr(vision, "run_vision_population", run)
    monkeypatch.setattr(trial_figures, "plot_trajectory",
                        lambda result, path: calls.plot.append((result, path)))
    return calls


def test_a_vision_population_by_default(vision_run: SimpleNamespace, tmp_path: Path,
                                        capsys) -> None:
    """4 rovers at θ = 0.961 1/s, seed 0, in the Bamberger corridor; --no-figures writes
    paths.csv (the rovers' tracks) and stats.json alone. r0 leads r1 1 m ahead: one pair, r0
    in C2 (leader only), r1 in C4 (follower only)."""
    out = tmp_path / "o"
    lines = _population(capsys, "--perception", "vision", "--no-figures", "--out", str(out))
    assert vision_run.run == [(4, {"world": "bamberger-corridor", "seed": 0, "rate": 0.961})]
    assert vision_run.plot == []
    assert {p.name for p in out.iterdir()} == {"paths.csv", "stats.json"}
    back = read_tracks(out / "paths.csv")
    assert [tr.id for tr in back] == ["r0", "r1"]
    for tr, mine in zip(back, ROVERS, strict=True):
        np.testing.assert_allclose(tr.t, mine.t, atol=1e-6)
        np.testing.assert_allclose(tr.xy, mine.xy, atol=1e-4)
    s = _stats(out)
    assert (s["pairs"], s["classes"]) == (1, {"C1": 0, "C2": 1, "C3": 0, "C4": 1})
    assert lines == ["2 vision rovers in bamberger-corridor: r0 goal (following 0% of ticks), "
                     "r1 collision (following 75% of ticks)",
                     "pairs 1, classes C1 0, C2 1, C3 0, C4 1",
                     "ellipses skipped: at most 2 trajectories at any step (need 20)",
                     f"wrote {out}/paths.csv, stats.json"]


def test_a_vision_populations_options_reach_its_run(vision_run: SimpleNamespace,
                                                    tmp_path: Path, capsys) -> None:
    """--vehicles, --rate, --seed, --world, --set and --collision-target all reach the run;
    with figures, trajectory.png and the statistics' five figures are written."""
    out = tmp_path / "o"
    lines = _population(capsys, "--perception", "vision", "--vehicles", "2", "--rate", "0.5",
                        "--seed", "7", "--world", "bamberger-corridor-mirrored",
                        "--collision-target", "feature",
                        "--set", "vision.loom.fit_window_s=0.6",
                        "--set", "supervisor.safety_radius=0.4", "--out", str(out))
    [(n, kw)] = vision_run.run
    assert n == 2 and set(kw) == {"world", "seed", "rate", "vision", "supervisor"}
    assert (kw["world"], kw["seed"], kw["rate"]) == ("bamberger-corridor-mirrored", 7, 0.5)
    assert kw["vision"].loom.fit_window_s == 0.6
    assert (kw["supervisor"].safety_radius, kw["supervisor"].collision_target) == (0.4,
                                                                                   "feature")
    assert vision_run.plot == [(RESULT, out / "trajectory.png")]
    assert {p.name for p in out.iterdir()} == {"paths.csv", "stats.json"} | FIGURES
    assert lines[0].startswith("2 vision rovers in bamberger-corridor-mirrored: ")
    assert lines[-1] == f"wrote {out}/paths.csv, stats.json, trajectory.png and the figures"


@pytest.mark.parametrize(("option", "safety_radius", "target"), [
    (("--set", "supervisor.safety_radius=0.4"), 0.4, "next"),
    (("--collision-target", "feature"), None, "feature"),
])
def test_one_strategy_option_alone_reaches_the_run(vision_run: SimpleNamespace, tmp_path: Path,
                                                   capsys, option, safety_radius, target
                                                   ) -> None:
    """A --set supervisor.* alone, or --collision-target alone, changes only its own field of
    the world's strategy (None: the world's default); no estimator setting is passed."""
    _population(capsys, "--perception", "vision", "--no-figures", *option,
                "--out", str(tmp_path / "o"))
    [(_, kw)] = vision_run.run
    assert "vision" not in kw
    default = default_supervisor_config(load_world("bamberger-corridor"))
    expected = default.safety_radius if safety_radius is None else safety_radius
    assert (kw["supervisor"].safety_radius, kw["supervisor"].collision_target) == (expected,
                                                                                   target)


def test_a_rover_that_never_ticked_is_counted_and_named_as_left_out(
        vision_run: SimpleNamespace, tmp_path: Path, capsys) -> None:
    """The trial can end before the last rover enters: its log is empty and it has no track
    (``run_vision_population`` leaves it out). The summary counts the 3 rovers, says 2 are in
    the tracks, and names r2 as left out rather than as following 0 % of its ticks."""
    vision_run.returns = (_vision_result({"r0": "goal", "r1": "collision", "r2": "collision"},
                                         {"r0": ["u_c[pole]"] * 4,
                                          "r1": ["u_f[leader]"] * 4, "r2": []}), ROVERS)
    lines = _population(capsys, "--perception", "vision", "--vehicles", "3", "--no-figures",
                        "--out", str(tmp_path / "o"))
    assert lines[0] == ("3 vision rovers in bamberger-corridor (2 in the tracks): r0 goal "
                        "(following 0% of ticks), r1 collision (following 100% of ticks), r2 "
                        "collision (entered too late to move: not in the tracks)")


def test_the_rovers_are_listed_in_their_entry_order(vision_run: SimpleNamespace,
                                                    tmp_path: Path, capsys) -> None:
    """Twelve rovers r0..r11: listed r0, r1, ..., r10, r11 as they entered, not in text
    order (r0, r1, r10, r11, r2, ...)."""
    names = [f"r{i}" for i in range(12)]
    tracks = [line(n, float(i), (-1.0, 0.5 + 0.01 * i), speed=1.0, duration=14.0)
              for i, n in enumerate(names)]
    vision_run.returns = (_vision_result({n: "goal" for n in names},
                                         {n: ["u_c[pole]"] * 2 for n in names}), tracks)
    lines = _population(capsys, "--perception", "vision", "--vehicles", "12", "--no-figures",
                        "--out", str(tmp_path / "o"))
    head, listed = lines[0].split(": ", 1)
    assert head == "12 vision rovers in bamberger-corridor"
    assert [part.split()[0] for part in listed.split(", ")] == names


@pytest.mark.parametrize("mode", ["truth", "vision"])
def test_an_out_that_is_a_file_is_refused_before_the_run(vision_run: SimpleNamespace,
                                                         hand_worked: list, tmp_path: Path,
                                                         capsys, mode: str) -> None:
    """One line naming --out; neither population runs and the file is left as it was."""
    out = tmp_path / "taken"
    out.write_text("mine\n")
    fail(capsys, ["population", "--perception", mode, "--no-figures", "--out", str(out)],
         f"--out {out}: exists and is not a folder")
    assert vision_run.run == [] and hand_worked == []
    assert out.read_text() == "mine\n"
