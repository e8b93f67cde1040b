"""What ``loomlab paper`` prints and writes, against hand-built population summaries.

A population takes about a second, so ``trials.population.paper.run_seeds`` is replaced by a
stand-in that records what it is asked for (world, seeds, configuration) and returns, for each
seed, one of two summaries written out below with only what the table reads; ``theorem2`` (a
10 s pair simulation) returns a fixed angle. Everything else is real: the noise study's levels
and rows, the table, the files and the progress line. Each expected line is worked by hand
from the two summaries. Real populations run in tests/test_population_cli.py.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
from pathlib import Path

import pytest

import pathstats.figures as figures
from tests.cli_helpers import fail
from trials.cli.main import main
from trials.population import paper
from trials.population.pipeline import NoVehicleAtGoal

PNG = b"\x89PNG\r\n\x1a\n"

#: seed 0 (and every even seed) of the stand-in
EVEN = {"emergence": {"counts": {"bins": 200,
                                 "probabilities": {"P0": 0.38, "P1": 0.37, "P2+": 0.10}},
                      "ks": {"p": 0.5}},
        "groups": {"G2_minus_G1_mean_y_m": 0.2, "G2_minus_G1_route_m": 0.1},
        "pair_route_diff_m": 0.3,
        "correlations": {"window": {"r": 0.9, "n": 17}, "mean_y": {"r": -0.5, "n": 100},
                         "route": {"r": -0.4, "n": 100}},
        "classes": {"C1": 1, "C2": 2, "C3": 3, "C4": 4},
        "mean_path": {"major_mean_m": 0.7}, "outcomes": {"goal": 10, "collision": 2},
        "woods_side": 1}

#: seed 1 (and every odd seed); its KS p of exactly 0.05 is not a pass (docs: p > 0.05), and
#: its class counts are twice as many as seed 0's
ODD = {"emergence": {"counts": {"bins": 200,
                                "probabilities": {"P0": 0.40, "P1": 0.35, "P2+": 0.12}},
                     "ks": {"p": 0.05}},
       "groups": {"G2_minus_G1_mean_y_m": 0.4, "G2_minus_G1_route_m": -0.3},
       "pair_route_diff_m": 0.5,
       "correlations": {"window": {"r": 0.7, "n": 17}, "mean_y": {"r": -0.3, "n": 120},
                        "route": {"r": 0.2, "n": 100}},
       "classes": {"C1": 6, "C2": 4, "C3": 2, "C4": 8},
       "mean_path": {"major_mean_m": 0.9}, "outcomes": {"goal": 8, "timeout": 1},
       "woods_side": 1}

#: ``theorem2``'s stand-in (deg)
ALPHA_DEG = 0.0123

#: the table of seeds 0 and 1. Probabilities: 400 windows pooled, 3 SE = 3 sqrt(p (1 - p) /
#: 400): 0.0729, 0.0723 and 0.0649; the two seeds differ by 0.02, a standard deviation of
#: 0.02 / sqrt(2) = 0.0141. P(>=2) is 0.11, 0.14 from the paper's. KS passes in seed 0 only.
#: G2 - G1 route -0.1 (one seed > 0), sd 0.4 / sqrt 2. R route: mean -0.1, one seed of the
#: paper's sign, within 2 sd (0.849) of -0.4589. Class shares: each seed's 0.1 / 0.2 / 0.3 /
#: 0.4 and 0.3 / 0.2 / 0.1 / 0.4, averaged; the paper's 7, 14, 4, 14 of 39.
TABLE = [
    "# The paper's claims against the simulation (2 seeds, θ = 0.961, window 0–200 s)",
    "",
    "| claim | paper | simulation | sign agrees | magnitude agrees | note |",
    "| --- | --- | --- | --- | --- | --- |",
    "| P(0) per 1 s window (Sec. 3.2) | 0.3825 | 0.3900 ± 0.0141 | n/a | yes | "
    "pooled over 400 windows, 3 SE = 0.0729 |",
    "| P(1) per 1 s window (Sec. 3.2) | 0.3676 | 0.3600 ± 0.0141 | n/a | yes | "
    "pooled over 400 windows, 3 SE = 0.0723 |",
    "| P(>=2) per 1 s window (Sec. 3.2) | 0.2499 | 0.1100 ± 0.0141 | n/a | **no** | "
    "pooled over 400 windows, 3 SE = 0.0649 |",
    "| KS test passes for a Poisson process at θ = 0.961 (Sec. 3.2) | passes | "
    "passes in 1 of 2 seeds | n/a | **no** | exact KS of the times given their number; "
    "p > 0.05 |",
    "| Theorem 2: u_f aligns the follower with a straight leader (α → 0) | α → 0 | "
    "|α| = 1.23e-02 deg after 10 s from 60° | n/a | yes | k = 2 1/m, 10.17 m/s |",
    "| the follower group G2 curves more toward the woods than G1 (Fig. 6) | G2 above G1 | "
    "+0.300 ± 0.141 m (2 of 2 seeds > 0) | yes | n/a | the paper prints no value |",
    "| the follower takes the longer route: G2 − G1 route in x ∈ [0, 12] m | G2 longer | "
    "-0.100 ± 0.283 m (1 of 2 seeds > 0) | **no** | n/a | the paper prints no value |",
    "| the follower takes the longer route: pairs, follower − leader | follower longer | "
    "+0.400 ± 0.141 m (2 of 2 seeds > 0) | yes | n/a | mean over pairs spanning x ∈ [0, 12] m |",
    "| R: mean y against the number in a 40 s window (Fig. 5) | +0.8894 | "
    "+0.800 ± 0.141 (2 of 2 seeds same sign) | yes | yes | n = 17 points per seed |",
    "| R: follower − leader mean y against initial distance | -0.5104 | "
    "-0.400 ± 0.141 (2 of 2 seeds same sign) | yes | yes | n = 110 points per seed |",
    "| R: follower − leader route against initial distance | -0.4589 | "
    "-0.100 ± 0.424 (1 of 2 seeds same sign) | **no** | yes | n = 100 points per seed |",
    "| class shares C1 / C2 / C3 / C4 (Table 1) | 0.18 / 0.36 / 0.10 / 0.36 | "
    "0.20 / 0.20 / 0.20 / 0.40 | n/a | n/a | 39 bats of one route class against every vehicle "
    "that reached the goal |",
    "| Fig. 11 against Fig. 1: the synthesized ellipses are slightly thinner (noiseless "
    "sensors) | thinner than the bats' | mean major semi-axis 0.800 ± 0.141 m | n/a | n/a | "
    "the bats' trajectories are not public: no comparison possible |",
    "| (simulation only) vehicle outcomes over all seeds | - | collision 2, goal 18, "
    "timeout 1 | n/a | n/a | statistics use the vehicles that reached the goal |",
]

#: ``--noise 0 0.05 --noise-seeds 2``: the stand-in's major semi-axes are 0.6 m + the white
#: noise's std, or 0.7 m + the constant error's std, and 0.02 m more in seed 1 (mean 0.01 m
#: above seed 0's, sd 0.02 / sqrt 2); 18 of the 21 vehicles reach the goal (86 %)
NOISE = [
    "",
    "## Beyond the paper: ellipse width against heading noise",
    "",
    "| heading noise | std (rad) | mean major semi-axis (m) | reached the goal |",
    "| --- | --- | --- | --- |",
    "| white, every tick | 0 | 0.610 ± 0.014 | 86% |",
    "| white, every tick | 0.05 | 0.660 ± 0.014 | 86% |",
    "| constant per vehicle | 0.05 | 0.760 ± 0.014 | 86% |",
]


class Populations:
    """``run_seeds``'s stand-in: each call as ``(world, seeds, config)``; ``fail_on``: a
    configuration key whose populations reach no goal."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, list[int], dict]] = []
        self.fail_on: str | None = None

    def __call__(self, world, seeds, *, done=None, **config) -> list[dict]:
        seeds = list(seeds)
        self.calls.append((world.name, seeds, config))
        if self.fail_on in config:
            raise NoVehicleAtGoal("12 collision")
        runs = []
        for s in seeds:
            run = copy.deepcopy(ODD if s % 2 else EVEN)
            if "heading_noise_std" in config or "heading_bias_std" in config:
                major = (0.6 + config.get("heading_noise_std", 0.0)
                         + 0.1 * ("heading_bias_std" in config)
                         + config.get("heading_bias_std", 0.0) + 0.02 * (s % 2))
                run["mean_path"]["major_mean_m"] = major
            runs.append(run)
            if done is not None:
                done()
        return runs


@pytest.fixture
def populations(monkeypatch: pytest.MonkeyPatch) -> Populations:
    stand = Populations()
    monkeypatch.setattr(paper, "run_seeds", stand)
    monkeypatch.setattr(paper, "theorem2", lambda: ALPHA_DEG)
    return stand


def _paper(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[list[str], str]:
    """``loomlab paper ARGV``; must succeed; returns the printed lines and stderr."""
    capsys.readouterr()
    assert main(["paper", *argv]) == 0
    out = capsys.readouterr()
    return out.out.splitlines(), out.err


def _progress(err: str) -> list[str]:
    """The counts of the progress lines on stderr (``3/8``)."""
    return [line.split("] ")[1].split(" populations")[0]
            for line in err.splitlines() if line.startswith("loomlab paper [")]


def test_the_table_is_printed_and_written_with_the_noise_study(tmp_path: Path, capsys,
                                                               populations) -> None:
    out = tmp_path / "o"
    lines, err = _paper(capsys, "--seeds", "2", "--noise", "0", "0.05", "--noise-seeds", "2",
                        "--out", str(out))
    assert lines == [*TABLE, *NOISE, "", f"wrote {out}/paper.md, paper.json, noise.png"]
    assert (out / "paper.md").read_text(encoding="utf-8") == "\n".join(TABLE + NOISE) + "\n"
    data = json.loads((out / "paper.json").read_text(encoding="utf-8"))
    assert data["runs"] == [EVEN, ODD]
    assert [f"| {r['claim']} | {r['paper']} | {r['simulation']} | {r['sign']} | "
            f"{r['magnitude']} | {r['note']} |" for r in data["rows"]] == TABLE[4:]
    expected = [("white", 0.0, 0.61), ("white", 0.05, 0.66), ("bias", 0.05, 0.76)]
    assert [(r["kind"], r["noise_rad"], r["seeds"]) for r in data["noise"]] == [
        (kind, sd, 2) for kind, sd, _ in expected]
    for row, (_, _, major) in zip(data["noise"], expected, strict=True):
        assert row["major_mean_m"] == pytest.approx(major)
        assert row["major_sd_m"] == pytest.approx(0.02 / 2 ** 0.5)
        assert row["goal_share"] == pytest.approx(18 / 21)
    assert (out / "noise.png").read_bytes()[:8] == PNG
    assert sorted(p.name for p in out.iterdir()) == ["noise.png", "paper.json", "paper.md"]
    assert _progress(err) == [f"{k}/8" for k in range(1, 9)]  # 2 + 2 x 3 populations
    assert "failed" not in err  # a population has no failed count of its own


def test_each_population_gets_the_world_seeds_and_collision_target(tmp_path: Path, capsys,
                                                                    populations) -> None:
    """The claims' populations are seeds 0, 1, 2; the noise study's, at each level, seeds 0
    and 1; all in ``--world`` with ``--collision-target``."""
    lines, err = _paper(capsys, "--world", "bamberger-corridor-mirrored", "--seeds", "3",
                        "--noise", "0.02", "--noise-seeds", "2", "--collision-target",
                        "feature", "--out", str(tmp_path))
    world, target = "bamberger-corridor-mirrored", {"collision_target": "feature"}
    assert populations.calls == [
        (world, [0, 1, 2], target),
        (world, [0, 1], {**target, "heading_noise_std": 0.02}),
        (world, [0, 1], {**target, "heading_bias_std": 0.02}),
    ]
    assert lines[0].startswith("# The paper's claims against the simulation (3 seeds, ")
    assert _progress(err) == [f"{k}/7" for k in range(1, 8)]


def test_the_defaults_are_those_of_the_docs(tmp_path: Path, monkeypatch, capsys,
                                            populations) -> None:
    """docs/populations.md: the default world, seeds 0-9, and the noise study's 5 x 3
    populations: white noise at 0, 0.03 and 0.1 rad, a constant error at 0.03 and 0.1 rad,
    seeds 0-2 each; ``--out out/paper``."""
    monkeypatch.chdir(tmp_path)
    lines, err = _paper(capsys)
    world, target = "bamberger-corridor", {"collision_target": "next"}
    assert populations.calls == [(world, list(range(10)), target)] + [
        (world, [0, 1, 2], {**target, key: sd})
        for key, sd in (("heading_noise_std", 0.0), ("heading_noise_std", 0.03),
                        ("heading_noise_std", 0.1), ("heading_bias_std", 0.03),
                        ("heading_bias_std", 0.1))]
    assert _progress(err)[-1] == "25/25"
    assert lines[0].startswith("# The paper's claims against the simulation (10 seeds, ")
    folder = Path("out", "paper")
    assert lines[-1] == f"wrote {folder}/paper.md, paper.json, noise.png"
    assert sorted(p.name for p in (tmp_path / folder).iterdir()) == [
        "noise.png", "paper.json", "paper.md"]


def test_noise_with_no_value_skips_the_study(tmp_path: Path, capsys, populations) -> None:
    lines, err = _paper(capsys, "--seeds", "2", "--noise", "--out", str(tmp_path))
    assert lines == [*TABLE, "", f"wrote {tmp_path}/paper.md, paper.json"]
    assert len(populations.calls) == 1 and _progress(err) == ["1/2", "2/2"]
    assert json.loads((tmp_path / "paper.json").read_text(encoding="utf-8"))["noise"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.json", "paper.md"]


def test_one_noise_level_above_0_is_studied_as_white_and_constant(tmp_path: Path, capsys,
                                                                  populations) -> None:
    lines, _ = _paper(capsys, "--seeds", "2", "--noise", "0.05", "--noise-seeds", "2",
                      "--out", str(tmp_path))
    assert lines[len(TABLE):] == [*NOISE[:5], NOISE[6], NOISE[7], "",
                                  f"wrote {tmp_path}/paper.md, paper.json, noise.png"]
    assert (tmp_path / "noise.png").read_bytes()[:8] == PNG


def test_the_noise_figure_plots_each_kind_against_its_std(tmp_path: Path, monkeypatch, capsys,
                                                          populations) -> None:
    """Mean major semi-axis with its standard deviation as error bars; the constant error's
    curve starts from the noiseless population (std 0), which is white noise's first point."""
    made, real_grid = [], figures.grid

    def grid(*args, **kwargs):
        fig, axes = real_grid(*args, **kwargs)
        made.append(fig)
        return fig, axes

    monkeypatch.setattr(figures, "grid", grid)
    _paper(capsys, "--seeds", "2", "--noise", "0", "0.05", "--noise-seeds", "2",
           "--out", str(tmp_path))
    [fig] = made
    curves = {}
    for bars in fig.axes[0].containers:
        line, _, (verticals,) = bars.lines
        tops = [segment[1][1] - segment[0][1] for segment in verticals.get_segments()]
        curves[bars.get_label()] = (list(line.get_xdata()), list(line.get_ydata()),
                                    [t / 2 for t in tops])
    sd = pytest.approx([0.02 / 2 ** 0.5] * 2)
    assert curves == {"white noise every tick": ([0.0, 0.05], pytest.approx([0.61, 0.66]), sd),
                      "constant per vehicle": ([0.0, 0.05], pytest.approx([0.61, 0.76]), sd)}


@pytest.mark.parametrize(("argv", "words"), [
    (["--seeds", "1"], ("--seeds must be an integer >= 2 and <= 1000, got 1",)),
    (["--seeds", "1001"], ("--seeds must be an integer >= 2 and <= 1000, got 1001",)),
    (["--noise-seeds", "1"], ("--noise-seeds must be an integer >= 2 and <= 1000, got 1",)),
    (["--noise-seeds", "1001"], ("--noise-seeds must be an integer >= 2 and <= 1000, got 1001",)),
    (["--noise", "0", "-0.01"], ("--noise (rad)", ">= 0", "-0.01")),
    (["--noise", "nan"], ("--noise (rad)", "nan")),
    (["--world", "no-such-world"], ("no-such-world",)),
])
def test_a_bad_option_is_one_line_and_nothing_runs(tmp_path: Path, capsys, populations,
                                                   argv: list[str], words) -> None:
    out = tmp_path / "o"
    fail(capsys, ["paper", *argv, "--out", str(out)], *words)
    assert populations.calls == [] and not out.exists()


@pytest.mark.parametrize(("argv", "last"), [
    (["--seeds", "1000", "--noise"], "1000/1000"),
    (["--noise", "0", "--noise-seeds", "1000"], "1010/1010"),  # 10 seeds + 1000 at 0 rad
])
def test_the_largest_counts_are_accepted(tmp_path: Path, capsys, populations, argv,
                                         last: str) -> None:
    """``--seeds`` and ``--noise-seeds`` take 2 to 1000 (their help)."""
    _, err = _paper(capsys, *argv, "--out", str(tmp_path))
    assert _progress(err)[-1] == last


def test_an_output_folder_that_is_a_file_is_refused_before_any_population(
        tmp_path: Path, capsys, populations) -> None:
    out = tmp_path / "taken"
    out.write_text("not a folder")
    fail(capsys, ["paper", "--out", str(out)], "--out", str(out))
    assert populations.calls == [] and out.read_text() == "not a folder"


@pytest.mark.parametrize("where", ["collision_target", "heading_bias_std"])
def test_no_vehicle_at_the_goal_is_one_line_and_writes_nothing(tmp_path: Path, capsys,
                                                               populations, where) -> None:
    """In the claims' populations (every call has ``collision_target``) or in the noise
    study's last: the line names the world and says why, without ``--select`` (``paper`` has
    none)."""
    populations.fail_on = where
    out = tmp_path / "o"
    line = fail(capsys, ["paper", "--seeds", "2", "--noise", "0.05", "--noise-seeds", "2",
                         "--out", str(out)],
                "world 'bamberger-corridor': no vehicle of a population reached the goal "
                "(12 collision); the paper's path statistics are those of the vehicles that do")
    assert "--select" not in line and not out.exists()


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("where", [None, "heading_bias_std"])
def test_on_a_terminal_the_bar_ends_its_line_before_the_table_or_the_error(
        tmp_path: Path, monkeypatch, populations, where) -> None:
    """The bar redraws one line in place (``\\r``); the table (stdout) or the error line
    (stderr) must start on a line of its own."""
    populations.fail_on = where
    term = Terminal()
    monkeypatch.setattr("sys.stderr", term)
    monkeypatch.setattr("sys.stdout", io.StringIO())
    with pytest.raises(SystemExit) if where else contextlib.nullcontext():
        main(["paper", "--seeds", "2", "--noise", "0.05", "--noise-seeds", "2",
              "--out", str(tmp_path / "o")])
    text = term.getvalue()
    assert text.startswith("\rloomlab paper [")
    if where:
        assert text.endswith("\nloomlab paper: error: world 'bamberger-corridor': no vehicle "
                             "of a population reached the goal (12 collision); the paper's "
                             "path statistics are those of the vehicles that do\n")
    else:
        assert "6/6 populations" in text and text.endswith("\n")


def test_new_files_replace_old_ones_whole(tmp_path: Path, capsys, populations) -> None:
    """Each file is written under another name and renamed into place: an old one (here also
    linked under a second name) is replaced, never overwritten where it lies."""
    for name in ("paper.json", "paper.md", "noise.png"):
        (tmp_path / name).write_text(f"old {name}")
        os.link(tmp_path / name, tmp_path / f"kept-{name}")
    _paper(capsys, "--seeds", "2", "--noise", "0", "--noise-seeds", "2", "--out", str(tmp_path))
    for name in ("paper.json", "paper.md", "noise.png"):
        assert (tmp_path / f"kept-{name}").read_bytes() == f"old {name}".encode()
        assert (tmp_path / name).read_bytes() != f"old {name}".encode()
    assert len(list(tmp_path.iterdir())) == 6
