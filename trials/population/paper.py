"""``loomlab paper``: each quantitative claim of the paper against the simulation.

The default world's truth population (θ = 0.961 over [0, 200] s) is run for ``seeds`` seeds; a
claim about a statistic is compared with the statistic's mean and standard deviation over the
seeds. Agreement rules (docs/populations.md):

- a probability agrees in magnitude when it is within 3 pooled standard errors of the paper's;
- a correlation agrees in sign when the mean over seeds has the paper's sign and at least 80 % of
  the seeds do; in magnitude when the mean is within 2 standard deviations (at least 0.05) of the
  paper's R;
- a directional claim ("G2 curves more toward the woods", "the follower takes the longer route")
  agrees when the mean difference has the claimed sign and at least 80 % of the seeds do;
- claims needing the bats' data, which are not public, say so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from controllers.laws import Following
from robots.odometry import Pose2D
from trials.analysis.pairs import simulate_pair
from trials.population.emergence import PAPER_RATE, PAPER_WINDOW
from trials.population.pipeline import analyse_population
from trials.population.truth import PopulationConfig, run_truth_population
from vision.geometry import pair_geometry
from worlds.types import World

PAPER_P = {"P0": 0.3825, "P1": 0.3676, "P2+": 0.2499}
PAPER_R = {"window": 0.8894, "mean_y": -0.5104, "route": -0.4589}
PAPER_CLASSES = {"C1": 7, "C2": 14, "C3": 4, "C4": 14}


def _ms(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None], float)
    if len(v) == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0


def _yes(b: bool | None) -> str:
    return "n/a" if b is None else ("yes" if b else "**no**")


def theorem2(k: float = 2.0, speed: float = 10.17) -> float:
    """|α| (deg) after 10 s of ``u_f`` behind a straight leader from α = 60°, 5 m behind and
    3 m aside, at bat speed."""
    traj = simulate_pair(Following(k=k), Pose2D(-5.0, 3.0, math.radians(-60.0)),
                         Pose2D(0.0, 0.0, 0.0), follower_speed=speed, leader_speed=speed,
                         duration=10.0, dt=1 / 131.5)
    g = pair_geometry(traj.follower_position[-1], traj.follower_heading[-1],
                      traj.leader_position[-1], traj.leader_heading[-1])
    return abs(math.degrees(float(g.alpha)))


def run_seeds(world: World, seeds: Sequence[int], *, done: Callable[[], None] | None = None,
              **config) -> list[dict]:
    """The statistics summary of one population per seed; ``done()`` is called after each."""
    out = []
    for s in seeds:
        res = run_truth_population(world, PopulationConfig(seed=s, **config))
        an = analyse_population(res)
        d = an.to_dict()
        d["outcomes"] = res.outcome_counts()
        by_id = {p.id: p for p in an.paths}
        dl = [by_id[p.follower].length_m - by_id[p.leader].length_m for p in an.pairs
              if by_id[p.follower].complete and by_id[p.leader].complete]
        d["pair_route_diff_m"] = float(np.mean(dl)) if dl else None
        # the paper's y is toward the woods: +y unless the world's woods are on the right
        d["woods_side"] = -1 if world.wood_edge is not None and world.wood_edge.side < 0 else 1
        out.append(d)
        if done is not None:
            done()
    return out


def paper_rows(runs: list[dict]) -> list[dict]:
    """The table's rows from :func:`run_seeds` output."""
    rows = []
    n = len(runs)
    side = runs[0].get("woods_side", 1) if runs else 1  # -1: toward the woods is -y
    toward = "" if side > 0 else "; y toward the woods is -y in this world"
    bins = sum(r["emergence"]["counts"]["bins"] for r in runs)
    for key, paper in PAPER_P.items():
        vals = [r["emergence"]["counts"]["probabilities"][key] for r in runs]
        m, sd = _ms(vals)
        se = math.sqrt(paper * (1 - paper) / bins)
        rows.append({"claim": f"{key.replace('P2+', 'P(>=2)').replace('P0', 'P(0)')}"
                              .replace("P1", "P(1)") + " per 1 s window (Sec. 3.2)",
                     "paper": f"{paper:.4f}", "simulation": f"{m:.4f} ± {sd:.4f}",
                     "sign": "n/a", "magnitude": _yes(abs(m - paper) < 3 * se),
                     "note": f"pooled over {bins} windows, 3 SE = {3 * se:.4f}"})
    ps = [r["emergence"]["ks"]["p"] for r in runs]
    passed = sum(p > 0.05 for p in ps)
    rows.append({"claim": "KS test passes for a Poisson process at θ = 0.961 (Sec. 3.2)",
                 "paper": "passes", "simulation": f"passes in {passed} of {n} seeds",
                 "sign": "n/a", "magnitude": _yes(passed >= 0.9 * n),
                 "note": "exact KS of the times given their number; p > 0.05"})
    a = theorem2()
    rows.append({"claim": "Theorem 2: u_f aligns the follower with a straight leader (α → 0)",
                 "paper": "α → 0", "simulation": f"|α| = {a:.2e} deg after 10 s from 60°",
                 "sign": "n/a", "magnitude": _yes(a < 0.1), "note": "k = 2 1/m, 10.17 m/s"})
    for label, key, paper_text in (
            ("the follower group G2 curves more toward the woods than G1 (Fig. 6)",
             "G2_minus_G1_mean_y_m", "G2 above G1"),
            ("the follower takes the longer route: G2 − G1 route in x ∈ [0, 12] m",
             "G2_minus_G1_route_m", "G2 longer")):
        flip = side if key.endswith("mean_y_m") else 1
        vals = [None if r["groups"][key] is None else flip * r["groups"][key] for r in runs]
        m, sd = _ms(vals)
        pos = sum(v is not None and v > 0 for v in vals)
        rows.append({"claim": label, "paper": paper_text,
                     "simulation": f"{m:+.3f} ± {sd:.3f} m ({pos} of {n} seeds > 0)",
                     "sign": _yes(m > 0 and pos >= 0.8 * n), "magnitude": "n/a",
                     "note": "the paper prints no value" + (toward if flip < 0 else "")})
    vals = [r["pair_route_diff_m"] for r in runs]
    m, sd = _ms(vals)
    pos = sum(v is not None and v > 0 for v in vals)
    rows.append({"claim": "the follower takes the longer route: pairs, follower − leader",
                 "paper": "follower longer", "simulation": f"{m:+.3f} ± {sd:.3f} m "
                 f"({pos} of {n} seeds > 0)", "sign": _yes(m > 0 and pos >= 0.8 * n),
                 "magnitude": "n/a", "note": "mean over pairs spanning x ∈ [0, 12] m"})
    names = {"window": "R: mean y against the number in a 40 s window (Fig. 5)",
             "mean_y": "R: follower − leader mean y against initial distance",
             "route": "R: follower − leader route against initial distance"}
    for key, paper in PAPER_R.items():
        flip = side if key in ("window", "mean_y") else 1
        vals = [None if r["correlations"][key]["r"] is None
                else flip * r["correlations"][key]["r"] for r in runs]
        m, sd = _ms(vals)
        same = sum(v is not None and np.sign(v) == np.sign(paper) for v in vals)
        rows.append({"claim": names[key], "paper": f"{paper:+.4f}",
                     "simulation": f"{m:+.3f} ± {sd:.3f} ({same} of {n} seeds same sign)",
                     "sign": _yes(np.sign(m) == np.sign(paper) and same >= 0.8 * n),
                     "magnitude": _yes(abs(m - paper) <= 2 * max(sd, 0.05)),
                     "note": f"n = {int(np.mean([r['correlations'][key]['n'] for r in runs]))}"
                             " points per seed" + (toward if flip < 0 else "")})
    total = sum(PAPER_CLASSES.values())
    sim = {c: _ms([r["classes"][c] / max(1, sum(r["classes"].values())) for r in runs])[0]
           for c in PAPER_CLASSES}
    rows.append({"claim": "class shares C1 / C2 / C3 / C4 (Table 1)",
                 "paper": " / ".join(f"{v / total:.2f}" for v in PAPER_CLASSES.values()),
                 "simulation": " / ".join(f"{sim[c]:.2f}" for c in PAPER_CLASSES),
                 "sign": "n/a", "magnitude": "n/a",
                 "note": "39 bats of one route class against every vehicle that reached the goal"})
    widths = _ms([r["mean_path"]["major_mean_m"] for r in runs])
    rows.append({"claim": "Fig. 11 against Fig. 1: the synthesized ellipses are slightly "
                          "thinner (noiseless sensors)",
                 "paper": "thinner than the bats'",
                 "simulation": f"mean major semi-axis {widths[0]:.3f} ± {widths[1]:.3f} m",
                 "sign": "n/a", "magnitude": "n/a",
                 "note": "the bats' trajectories are not public: no comparison possible"})
    outcome = {}
    for r in runs:
        for k, v in r["outcomes"].items():
            outcome[k] = outcome.get(k, 0) + v
    rows.append({"claim": "(simulation only) vehicle outcomes over all seeds", "paper": "-",
                 "simulation": ", ".join(f"{k} {v}" for k, v in sorted(outcome.items())),
                 "sign": "n/a", "magnitude": "n/a",
                 "note": "statistics use the vehicles that reached the goal"})
    return rows


def noise_levels(levels: Sequence[float]) -> list[tuple[str, float]]:
    """The populations' noise of :func:`noise_rows`: white noise at each level, and a constant
    error per vehicle at each level above 0."""
    return [("white", v) for v in levels] + [("bias", v) for v in levels if v > 0]


def noise_rows(world: World, levels: Sequence[float], seeds: Sequence[int], *,
               done: Callable[[], None] | None = None, **config) -> list[dict]:
    """Ellipse width against noise on the truth percepts' heading (beyond the paper): white
    noise every tick, and a constant error per vehicle, each at the given standard deviations
    (``config``: further :class:`~trials.population.truth.PopulationConfig` fields);
    ``done()`` is called after each population."""
    rows = []
    for kind, sd in noise_levels(levels):
        key = "heading_noise_std" if kind == "white" else "heading_bias_std"
        runs = run_seeds(world, seeds, done=done, **config, **{key: sd})
        m, s = _ms([r["mean_path"]["major_mean_m"] for r in runs])
        goal = sum(r["outcomes"].get("goal", 0) for r in runs)
        total = sum(sum(r["outcomes"].values()) for r in runs)
        rows.append({"kind": kind, "noise_rad": sd, "major_mean_m": m, "major_sd_m": s,
                     "goal_share": goal / max(total, 1), "seeds": len(seeds)})
    return rows


def to_markdown(rows: list[dict], noise: list[dict] | None = None, seeds: int = 0) -> str:
    lines = [f"# The paper's claims against the simulation ({seeds} seeds, θ = {PAPER_RATE}, "
             f"window {PAPER_WINDOW[0]:g}–{PAPER_WINDOW[1]:g} s)", "",
             "| claim | paper | simulation | sign agrees | magnitude agrees | note |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['simulation']} | {r['sign']} | "
              f"{r['magnitude']} | {r['note']} |" for r in rows]
    if noise:
        lines += ["", "## Beyond the paper: ellipse width against heading noise", "",
                  "| heading noise | std (rad) | mean major semi-axis (m) | reached the goal |",
                  "| --- | --- | --- | --- |"]
        kinds = {"white": "white, every tick", "bias": "constant per vehicle"}
        lines += [f"| {kinds[r['kind']]} | {r['noise_rad']:g} | {r['major_mean_m']:.3f} ± "
                  f"{r['major_sd_m']:.3f} | {r['goal_share']:.0%} |" for r in noise]
    return "\n".join(lines) + "\n"
