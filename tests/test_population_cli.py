"""`loomlab population`, `loomlab stats` and `loomlab paper`: their files, their one-line errors
with nothing partly written, and the paper table built from populations."""

from __future__ import annotations

import contextlib
import io
import json
import math
import statistics
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pathstats.tracks import read_tracks, write_tracks
from trials.cli.main import main
from trials.population import paper
from trials.population.paper import paper_rows, run_seeds, to_markdown
from worlds.loader import load_world

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("mean_path", "groups", "paths", "rate", "correlations")


def _run(*args: str) -> SimpleNamespace:
    """``loomlab ARGS`` in this process: return code, stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


@pytest.fixture(scope="module")
def population(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pop")
    res = _run("population", "--window", "0", "40", "--seed", "3", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out


def test_population_writes_paths_stats_and_figures(population: Path) -> None:
    stats = json.loads((population / "stats.json").read_text())
    tracks = read_tracks(population / "paths.csv")
    assert len(tracks) == stats["population"]["vehicles"]
    assert sum(stats["population"]["outcomes"].values()) == len(tracks)
    assert stats["trajectories"] == stats["population"]["outcomes"].get("goal", 0)
    assert sum(stats["classes"].values()) == stats["trajectories"]
    for name in FIGURES:
        assert (population / f"{name}.png").read_bytes()[:8] == PNG
    assert not list(population.glob("*.partial"))
    switches = json.loads((population / "switches.json").read_text())
    assert {s["vehicle"] for s in switches} <= {t.id for t in tracks}


def test_population_takes_the_collision_courses_target(tmp_path: Path) -> None:
    """``--collision-target``: recorded in stats.json, and with ``feature`` fewer vehicles
    crash than with the default reading (seed 0 over 200 s: 198 vehicles, 31 and 4)."""
    runs = {}
    for target in ("next", "feature"):
        res = _run("population", "--seed", "0", "--collision-target", target, "--no-figures",
                   "--out", str(tmp_path / target))
        assert res.returncode == 0, res.stderr
        runs[target] = json.loads((tmp_path / target / "stats.json").read_text())["population"]
        assert runs[target]["config"]["collision_target"] == target
    assert runs["feature"]["vehicles"] == runs["next"]["vehicles"]
    crashes = {k: r["outcomes"].get("collision", 0) for k, r in runs.items()}
    assert crashes["feature"] < 0.5 * crashes["next"], crashes


def test_stats_on_the_populations_csv_agree_with_the_population(population: Path,
                                                              tmp_path: Path) -> None:
    res = _run("stats", str(population / "paths.csv"), "--window", "0", "40", "--rate",
               "0.961", "--no-figures", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    mine = json.loads((tmp_path / "stats.json").read_text())
    pop = json.loads((population / "stats.json").read_text())
    # the same emergences (the CSV holds every vehicle): the same Poisson statistics
    assert mine["emergence"]["ks"]["p"] == pytest.approx(pop["emergence"]["ks"]["p"], abs=1e-3)
    assert mine["trajectories"] >= pop["trajectories"]  # stats keep the collided ones too


def test_stats_with_fewer_than_20_paths_skips_the_ellipses(tmp_path: Path) -> None:
    t = np.arange(0, 1.5, 1 / 131.5)
    rows = ["id,t,x,y"] + [f"b{i},{tt + 2 * i:.6f},{-1 + 10 * tt:.4f},{1 + 0.1 * i:.3f}"
                           for i in range(5) for tt in t]
    csv = tmp_path / "few.csv"
    csv.write_text("\n".join(rows) + "\n")
    res = _run("stats", str(csv), "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    assert "ellipses skipped: at most 5 trajectories at any step (need 20)" in res.stdout
    assert (tmp_path / "out" / "mean_path.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize(("args", "message"), [
    (("population", "--rate", "0"), "rate (1/s) must be a finite number > 0, got 0.0"),
    (("population", "--rate", "-2"), "rate (1/s) must be a finite number > 0, got -2.0"),
    (("population", "--window", "5", "5"), "window [5, 5] s is empty"),
    (("population", "--perception", "vision", "--vehicles", "0"),
     "--vehicles must be an integer >= 1 and <= 32, got 0"),
    # options the mode would ignore
    (("population", "--times", "t.txt", "--rate", "1"), "--rate: not with --times"),
    (("population", "--times", "t.txt", "--window", "0", "10"), "--window: not with --times"),
    (("population", "--times", "t.txt", "--rate", "1", "--window", "0", "10"),
     "--rate and --window: not with --times"),
    (("population", "--perception", "vision", "--times", "t.txt"),
     "--times: applies to --perception truth only"),
    (("population", "--perception", "vision", "--window", "0", "10"),
     "--window: applies to --perception truth only"),
    (("population", "--perception", "vision", "--select", "all"),
     "--select: applies to --perception truth only"),
    (("population", "--perception", "vision", "--select", "goal", "--window", "0", "9"),
     "--window, --select: apply to --perception truth only"),
    (("population", "--vehicles", "3"), "--vehicles applies to --perception vision only"),
    (("population", "--set", "vision.loom.fit_window_s=1"),
     "--set applies to --perception vision only"),
    (("population", "--perception", "vision", "--set", "vision.loom.window=1"),
     "--set vision.loom.window: unknown field 'window' of LoomConfig"),
    (("population", "--perception", "vision", "--set", "camera.pixel_std=3"),
     "--set camera.pixel_std: loomlab population sets vision.* and supervisor.*"),
    # sizes: they ran out of memory, ran for minutes without a word, or crashed after them
    (("population", "--rate", "1e9"), "rate 1e+09 1/s over the window [0, 200] s is 2e+11 "
                                      "vehicles expected, more than a population's 20000"),
    (("population", "--perception", "vision", "--vehicles", "100000"),
     "--vehicles must be an integer >= 1 and <= 32, got 100000"),
    (("population", "--perception", "vision", "--rate", "1e-6", "--vehicles", "2"),
     "the last of 2 rovers enters at 1353622 s at rate 1e-06 1/s, and a trial lasts at most "
     "3600 s"),
    (("population", "--seed", "-1"), "--seed must be an integer >= 0 and <= 9223372036854775807, "
                                     "got -1"),
    (("paper", "--seeds", "1000000"), "--seeds must be an integer >= 2 and <= 1000"),
    (("paper", "--world", "open-field-pole", "--seeds", "2"),
     "world 'open-field-pole': no vehicle of a population reached the goal (198 timeout); the "
     "paper's path statistics are those of the vehicles that do"),
    # emergence-times files ({d}: the test's folder)
    (("population", "--times", "{d}"), "is a folder, not an emergence-times file"),
    (("population", "--times", "{d}/one.csv"), "one.csv: one emergence time at 3 s: need two "
                                               "distinct times at least"),
    (("population", "--times", "{d}/same.csv"), "same.csv: 3 emergence times, all at 1 s"),
    (("population", "--times", "{d}/word.csv"), "word.csv: line 2: emergence time 'abc' is not "
                                                "a number"),
])
def test_bad_population_input_is_one_line_and_writes_nothing(tmp_path: Path, args, message):
    out = tmp_path / "o"
    for name, text in (("one.csv", "3\n"), ("same.csv", "1\n1\n1\n"), ("word.csv", "t\nabc\n")):
        (tmp_path / name).write_text(text)
    args = tuple(a.replace("{d}", str(tmp_path)) for a in args)
    res = _run(*args, "--out", str(out))
    assert res.returncode == 1
    assert message in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_vision_populations_sets_and_collision_target_reach_its_trial() -> None:
    """``--set vision.* supervisor.*`` and ``--collision-target`` together: the population's
    trial gets the estimator's setting and one strategy with both changes."""
    import argparse

    from trials.cli.population import vision_population_settings
    from trials.population.vision import vision_population_config
    from worlds.loader import load_world

    args = argparse.Namespace(world="bamberger-corridor", collision_target="feature",
                              sets=["vision.loom.fit_window_s=0.6",
                                    "supervisor.safety_radius=0.4"])
    world = load_world(args.world)
    config = vision_population_config(2, **vision_population_settings(args, world))
    assert config.vision.loom.fit_window_s == 0.6
    assert (config.supervisor.safety_radius, config.supervisor.collision_target) == (0.4,
                                                                                     "feature")
    args.sets = []
    assert "vision" not in vision_population_settings(args, world)


@pytest.mark.parametrize(("text", "message"), [
    ("id,t,x\na,0,1\n", "row 1: missing column(s) y"),
    ("id,t,x,y\na,0,1,2\na,0.1,1,NaN\n", "row 3: field 'y' is NaN (must be finite)"),
    ("id,t,x,y\na,0.1,1,2\na,0.1,1.1,2\n", "row 3: field 't' = 0.1 of id 'a' is not after row 2"),
])
def test_bad_trajectory_csv_is_one_line_naming_file_row_field(tmp_path: Path, text, message):
    csv = tmp_path / "bad.csv"
    csv.write_text(text)
    out = tmp_path / "o"
    res = _run("stats", str(csv), "--out", str(out))
    assert res.returncode == 1
    assert f"{csv}: {message}" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()


def test_paper_rows_from_populations() -> None:
    calls = []
    runs = run_seeds(load_world("bamberger-corridor"), [0, 1], window=(0.0, 40.0),
                     done=lambda: calls.append(len(calls)))
    assert calls == [0, 1] and len(runs) == 2
    rows = paper_rows(runs)
    claims = " ".join(r["claim"] for r in rows)
    for needle in ("P(0)", "P(1)", "P(>=2)", "KS test", "Theorem 2", "G2 curves more",
                   "longer route", "40 s window", "initial distance", "Fig. 11"):
        assert needle in claims
    theorem = next(r for r in rows if r["claim"].startswith("Theorem 2"))
    assert theorem["magnitude"] == "yes"
    fig11 = next(r for r in rows if r["claim"].startswith("Fig. 11"))
    assert "not public" in fig11["note"]
    md = to_markdown(rows, seeds=2)
    assert md.count("\n|") == len(rows) + 2


def test_paper_rows_measure_y_toward_the_woods_of_a_mirrored_world() -> None:
    """In the mirrored corridor the woods are at -y: the claims about curving toward the
    woods and the mean-y correlations read y toward them, so the mirror image of the default
    corridor agrees with the paper where the default corridor does."""
    runs = run_seeds(load_world("bamberger-corridor-mirrored"), [0, 1], window=(0.0, 40.0))
    assert {r["woods_side"] for r in runs} == {-1}
    rows = {r["claim"]: r for r in paper_rows(runs)}
    g2 = next(r for c, r in rows.items() if c.startswith("the follower group G2"))
    assert all(r["groups"]["G2_minus_G1_mean_y_m"] < 0 for r in runs)  # G2 nearer -y ...
    assert g2["sign"] == "yes" and "toward the woods is -y" in g2["note"]  # ... the woods
    mean_y = next(r for c, r in rows.items() if c.endswith("mean y against initial distance"))
    assert float(mean_y["simulation"].split()[0]) == pytest.approx(
        -np.mean([r["correlations"]["mean_y"]["r"] for r in runs]), abs=1e-3)
    route = next(r for c, r in rows.items() if c.endswith("route against initial distance"))
    assert "toward the woods" not in route["note"]


#: the paper's R (Sec. 3.3, Fig. 5): a seed with these agrees in sign and magnitude
_PAPER_R = {"window": 0.8894, "mean_y": -0.5104, "route": -0.4589}


def _summary(*, p0=0.3825, bins=200, ks_p=0.5, g2_y=0.1, g2_route=0.1, pair_route=0.1,
             r=None, side=1):
    """One seed's :func:`run_seeds` summary, with only what :func:`paper_rows` reads."""
    return {"emergence": {"counts": {"bins": bins,
                                     "probabilities": {"P0": p0, "P1": 0.3676, "P2+": 0.2499}},
                          "ks": {"p": ks_p}},
            "groups": {"G2_minus_G1_mean_y_m": g2_y, "G2_minus_G1_route_m": g2_route},
            "pair_route_diff_m": pair_route,
            "correlations": {k: {"r": v, "n": 12} for k, v in (r or _PAPER_R).items()},
            "classes": {"C1": 7, "C2": 14, "C3": 4, "C4": 14},
            "mean_path": {"major_mean_m": 0.5}, "outcomes": {"goal": 39}, "woods_side": side}


def _rows(runs, monkeypatch):
    monkeypatch.setattr(paper, "theorem2", lambda: 0.0)  # its own test runs it
    return paper_rows(runs)


def _row(rows, start):
    [row] = [r for r in rows if r["claim"].startswith(start)]
    return row


def test_a_probability_agrees_within_three_pooled_standard_errors(monkeypatch):
    """5 seeds of 200 bins pool 1,000 bins: the standard error of the paper's P(0) = 0.3825
    is sqrt(0.3825 · 0.6175 / 1000) = 0.01537; 2.5 of them off agrees, 3.5 do not."""
    se = math.sqrt(0.3825 * 0.6175 / 1000)
    for k, agrees in ((2.5, "yes"), (-2.5, "yes"), (3.5, "**no**"), (-3.5, "**no**")):
        row = _row(_rows([_summary(p0=0.3825 + k * se)] * 5, monkeypatch), "P(0)")
        assert row["magnitude"] == agrees, k
        assert "pooled over 1000 windows" in row["note"]


def test_a_directional_claim_needs_80_percent_of_the_seeds(monkeypatch):
    """G2 - G1 mean y over 5 seeds: 4 of them positive (80 %) with a positive mean agrees,
    3 do not; the spread shown is the sample standard deviation."""
    four = [0.1, 0.2, 0.3, 0.4, -0.2]
    row = _row(_rows([_summary(g2_y=v) for v in four], monkeypatch), "the follower group G2")
    assert row["sign"] == "yes"
    assert row["simulation"] == (f"{statistics.mean(four):+.3f} ± "
                                 f"{statistics.stdev(four):.3f} m (4 of 5 seeds > 0)")
    three = [0.1, 0.2, 0.5, -0.05, -0.05]
    assert _row(_rows([_summary(g2_y=v) for v in three], monkeypatch),
                "the follower group G2")["sign"] == "**no**"


@pytest.mark.parametrize(("field", "start"), [
    ("g2_y", "the follower group G2"), ("g2_route", "the follower takes the longer route: G2"),
    ("pair_route", "the follower takes the longer route: pairs")])
def test_a_directional_claim_needs_its_sign_in_the_mean_too(monkeypatch, field, start):
    """4 of 5 seeds (80 %) at +0.1 m, one at -1 m: the mean, -0.12 m, has the other sign, so
    the claim does not agree."""
    vals = [0.1, 0.1, 0.1, 0.1, -1.0]
    row = _row(_rows([_summary(**{field: v}) for v in vals], monkeypatch), start)
    assert row["simulation"].startswith("-0.120 ± ") and "(4 of 5 seeds > 0)" in row["simulation"]
    assert row["sign"] == "**no**"


def test_a_correlation_agrees_in_sign_only_when_its_mean_has_the_papers(monkeypatch):
    """R route: 4 of 5 seeds at -0.1 (the paper's sign, 80 %), one at +0.9: the mean, +0.1,
    has the other sign."""
    runs = [_summary(r={**_PAPER_R, "route": v}) for v in (-0.1, -0.1, -0.1, -0.1, 0.9)]
    row = _row(_rows(runs, monkeypatch), "R: follower − leader route")
    assert row["simulation"].startswith("+0.100 ± ")
    assert "(4 of 5 seeds same sign)" in row["simulation"] and row["sign"] == "**no**"


def test_theorem_2_disagrees_when_the_relative_heading_stays_away_from_0(monkeypatch):
    """A follower still 30 deg off its leader's heading after 10 s has not aligned."""
    monkeypatch.setattr(paper, "theorem2", lambda: 30.0)
    row = _row(paper_rows([_summary()] * 2), "Theorem 2")
    assert row["simulation"] == "|α| = 3.00e+01 deg after 10 s from 60°"
    assert row["magnitude"] == "**no**"


def test_a_correlation_agrees_in_magnitude_within_two_sd_of_at_least_0_05(monkeypatch):
    """Every seed with the same R (standard deviation 0, taken as 0.05): 0.08 from the paper's
    agrees, 0.12 does not."""
    for off, agrees in ((0.08, "yes"), (0.12, "**no**")):
        r = {**_PAPER_R, "route": _PAPER_R["route"] + off}
        row = _row(_rows([_summary(r=r)] * 4, monkeypatch),
                   "R: follower − leader route")
        assert row["magnitude"] == agrees and row["sign"] == "yes", off


def test_the_ks_claim_needs_p_above_5_percent_in_90_percent_of_the_seeds(monkeypatch):
    """10 seeds: 9 with p = 0.5 and one with p = 0.01 pass (9 of 10); 8 do not."""
    for passing, agrees in ((9, "yes"), (8, "**no**")):
        ps = [0.5] * passing + [0.01] * (10 - passing)
        row = _row(_rows([_summary(ks_p=p) for p in ps], monkeypatch), "KS test")
        assert row["simulation"] == f"passes in {passing} of 10 seeds"
        assert row["magnitude"] == agrees


def test_a_mirrored_world_reads_the_window_and_mean_y_correlations_toward_the_woods(
        monkeypatch):
    """Woods at -y: a seed whose R are the paper's with y flipped (window and mean y) agrees
    in sign and magnitude; the route correlation has no y and is read as it is."""
    r = {"window": -0.8894, "mean_y": 0.5104, "route": -0.4589}
    rows = _rows([_summary(r=r, side=-1)] * 3, monkeypatch)
    for start, shown in (("R: mean y against", "+0.889"), ("R: follower − leader mean y", "-0.510"),
                         ("R: follower − leader route", "-0.459")):
        row = _row(rows, start)
        assert (row["sign"], row["magnitude"]) == ("yes", "yes"), start
        assert row["simulation"].startswith(shown), row["simulation"]


@pytest.mark.slow
def test_paper_command_over_ten_seeds(tmp_path: Path) -> None:
    res = _run("paper", "--out", str(tmp_path), "--noise")
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "paper.json").read_text())
    assert len(data["runs"]) == 10
    assert "| R: follower − leader route" in (tmp_path / "paper.md").read_text()
    assert "10/10 populations" in res.stderr  # the progress counts every population


def test_paper_counts_its_populations_as_it_goes(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    """``paper`` runs 2 to 1000 populations and more with ``--noise``; its progress line
    counts them all: 2 seeds plus 2 noise seeds x (2 white + 1 constant noise levels)."""
    assert main(["paper", "--seeds", "2", "--noise", "0", "0.05", "--noise-seeds", "2",
                 "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    counts = [line.split("] ")[1].split(" populations")[0]
              for line in err.splitlines() if line.startswith("loomlab paper [")]
    assert counts == [f"{k}/8" for k in range(1, 9)], err
    assert "failed" not in err
    assert len(json.loads((tmp_path / "paper.json").read_text())["noise"]) == 3


def test_stats_say_how_many_tracks_start_past_x_0(tmp_path: Path) -> None:
    from tests.test_pathstats import _lines_and_late_starters

    tracks, b, _ = _lines_and_late_starters()
    csv = tmp_path / "late.csv"
    write_tracks(csv, tracks)
    res = _run("stats", str(csv), "--no-figures", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    assert (f"30 trajectories in {csv}, 22 reach the analysed x range (8 start past x = 0 m "
            "and are left out);") in res.stdout
    stats = json.loads((tmp_path / "out" / "stats.json").read_text())
    assert stats["trajectories"] == 22
    assert stats["left_out"] == {"start_past_x_min": 8, "never_reach_x_min": 0}
    assert stats["mean_path"]["major_mean_m"] == pytest.approx(np.std(b, ddof=1), rel=1e-6)


def test_stats_window_beyond_the_emergences_is_refused_or_warned(tmp_path: Path, capsys, caplog
                                                                ) -> None:
    """30 tracks emerge at 0-63 s and 100-121 s. A window holding none of them is refused; one
    running 879 s past the last, which a Poisson process at its rate 30/1000 s leaves empty
    with probability exp(-0.03 x 879) = 3.5e-12, is warned of; one ending 4 s after (0.38)
    is not."""
    from tests.test_pathstats import _lines_and_late_starters

    tracks, _, _ = _lines_and_late_starters()
    assert sorted(tr.emergence for tr in tracks)[-1] == 121.0
    csv = tmp_path / "t.csv"
    write_tracks(csv, tracks)
    argv = ["stats", str(csv), "--no-figures", "--out", str(tmp_path / "o"), "--window"]
    with pytest.raises(SystemExit) as exc:
        main([*argv, "500", "600"])
    assert exc.value.code == 1
    assert capsys.readouterr().err.strip().endswith(
        f"--window [500, 600] s holds none of the 30 emergence times of {csv} (0 to 121 s)")
    assert not (tmp_path / "o").exists()
    with caplog.at_level("WARNING", logger="trials.cli.stats"):
        assert main([*argv, "0", "1000"]) == 0
    [warning] = [r.getMessage() for r in caplog.records]
    assert warning.startswith("--window [0, 1000] s: its end holds no emergence for 879 s, "
                              "which a Poisson process at the window's rate 0.03/s leaves "
                              "with probability 3.5e-12")
    caplog.clear()
    with caplog.at_level("WARNING", logger="trials.cli.stats"):
        assert main([*argv, "0", "125"]) == 0
    assert not caplog.records


def test_population_times_test_the_gaps_at_the_rate_of_every_emergence(tmp_path: Path) -> None:
    """With ``--times`` the emergence tests use every vehicle's time and estimate the rate as
    n / T from them (it was the rate of the vehicles that reached the goal, marked given)."""
    # a population's own first sample times (131.5 Hz ticks, 6 decimals): about half fall just
    # after a tick, so the vehicle enters a tick later, its first sample a whole tick's travel
    # past x = 0 (about its first step): it stays in the path statistics
    ticks = np.sort(np.random.default_rng(5).choice(40 * 131, 38, replace=False))
    path = tmp_path / "t38.txt"
    path.write_text("".join(f"{k / 131.5:.6f}\n" for k in ticks))  # as paths.csv writes t
    back = np.loadtxt(path)
    out = tmp_path / "out"
    res = _run("population", "--times", str(path), "--no-figures", "--out", str(out))
    assert res.returncode == 0, res.stderr
    stats = json.loads((out / "stats.json").read_text())
    outcomes = stats["population"]["outcomes"]
    assert outcomes.get("collision", 0) > 0  # fewer reach the goal than emerge: the two differ
    ks = stats["emergence"]["ks"]
    assert ks["n"] == stats["emergence"]["n"] == len(back) == 38
    assert ks["rate"] == pytest.approx(len(back) / (back.max() - back.min()), rel=1e-9)
    assert ks["estimated_rate"] is True
    assert stats["emergence"]["window_s"] == pytest.approx([back.min(), back.max()])
    assert stats["left_out"] == {"start_past_x_min": 0, "never_reach_x_min": 0}
    assert stats["trajectories"] == outcomes["goal"]


def test_population_with_its_rate_says_the_rate_was_given(population: Path) -> None:
    ks = json.loads((population / "stats.json").read_text())["emergence"]["ks"]
    assert ks["rate"] == 0.961 and ks["estimated_rate"] is False


def test_the_rate_figure_and_the_tests_see_every_emergence() -> None:
    from trials.population.pipeline import analyse_population
    from trials.population.truth import PopulationConfig, run_truth_population

    result = run_truth_population(load_world("bamberger-corridor"),
                                  PopulationConfig(seed=1, window=(0.0, 40.0)))
    an = analyse_population(result)
    assert len(an.paths) < len(result.tracks)  # some did not reach the goal
    assert an.emergence_times == result.emergence.tolist()  # rate.png's θ̄(t) and the tests
    assert an.emergence["n"] == len(result.tracks)


def test_a_population_where_no_vehicle_reaches_the_goal_says_so(tmp_path: Path) -> None:
    """open-field-pole's vehicles circle the pole until the window ends: the error names the
    outcomes and --select all, not an x range no trajectory reaches."""
    out = tmp_path / "o"
    res = _run("population", "--world", "open-field-pole", "--window", "0", "5",
               "--no-figures", "--out", str(out))
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "no vehicle reached the goal (" in res.stderr and "timeout" in res.stderr
    assert "--select all analyses every vehicle" in res.stderr
    assert not out.exists() or not any(out.iterdir())  # (the folder is made before the run)
