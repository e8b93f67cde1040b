"""Truth-mode populations: the vectorised strategy makes the same decisions as one scalar
Supervisor per vehicle on the same percepts; Poisson emergence passes the paper's tests; lanes
batched side by side give the result of one global run; bad settings are one clear error."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from contract.protocols import VehicleState
from controllers.supervisor import Supervisor
from pathstats.emergence import ks_poisson, poisson_probabilities, window_counts
from robots.kinematics import heading_from_angle, step_arc
from trials.population import truth
from trials.population.emergence import check_expected_count, poisson_times, read_times
from trials.population.strategy import VectorStrategy
from trials.population.truth import (
    PopulationConfig,
    entry_states,
    lanes_of,
    percept_landmarks,
    run_truth_population,
)
from trials.sim.config import default_supervisor_config
from trials.sim.perception import TruthPerception
from worlds.loader import load_world


@pytest.fixture(scope="module")
def world():
    return load_world("bamberger-corridor")


@pytest.mark.parametrize(("which", "target"), [("plan", "next"), ("all", "next"),
                                             ("plan", "feature"), ("all", "feature")])
def test_vector_strategy_matches_one_supervisor_per_vehicle(world, which, target):
    rng = np.random.default_rng(11)
    n = 12
    pos, theta, speed = entry_states(world, n, rng, 0.5, body_radius=0.15)
    pos[:, 0] -= np.sort(rng.uniform(0.0, 9.0, n))  # staggered: leaders ahead of followers
    head = heading_from_angle(theta)
    lms = percept_landmarks(world, which)
    cfg = replace(default_supervisor_config(world), collision_target=target)
    vec = VectorStrategy(lms, world.plan, world.leader_plan, cfg)
    sups = [Supervisor(world.plan, world.leader_plan, cfg) for _ in range(n)]
    truth_p = TruthPerception(lms)
    stage, last_u = vec.initial_stage(n), np.zeros(n)
    dt = 1 / 131.5
    seen = set()
    for k in range(300):
        t = k * dt
        states = [VehicleState(pos[i], head[i], float(speed[i])) for i in range(n)]
        res = vec.step(pos, head, speed, stage, last_u)
        for i in range(n):
            lead = states[res.leader[i]] if res.leader[i] >= 0 else None
            u = sups[i](truth_p.percept(t, states[i], lead))
            assert u == pytest.approx(res.u[i], abs=1e-9), (k, i)
            assert sups[i].active == vec.labels[stage[i]], (k, i)
            seen.add(vec.labels[stage[i]])
        pos, head = step_arc(pos, head, speed, res.u, dt)
    # the comparison covered following, circling and distance maintenance, and collision
    # courses with the target's switch
    assert {"u_f[leader]", "u_c[pole]", "u_d[b,c]"} <= seen
    courses = {(s.from_primitive, s.to_primitive) for sup in sups for s in sup.switches
               if "collision course" in s.reason}
    assert ("u_f[leader]", "u_c[pole]" if target == "feature" else "u_d[b,c]") in courses


def test_grouped_leader_search_equals_one_search_per_group(world):
    rng = np.random.default_rng(3)
    vec = VectorStrategy(percept_landmarks(world), world.plan, world.leader_plan,
                         default_supervisor_config(world))
    pos = rng.uniform(0, 12, (60, 2))
    head = heading_from_angle(rng.normal(0, 0.5, 60))
    group = rng.integers(0, 7, 60)
    lead, rx = vec.leaders(pos, head, group)
    for g in range(7):
        idx = np.flatnonzero(group == g)
        ref, ref_rx = vec.leaders(pos[idx], head[idx])
        np.testing.assert_array_equal(lead[idx], np.where(ref >= 0, idx[ref], -1))
        np.testing.assert_allclose(rx[idx], ref_rx)


def test_the_leader_is_the_nearest_vehicle_ahead_within_the_intersubjective_distance(world):
    """Vehicles heading +x, by hand: v0 at (0, 0) has v2 (2.5 m away) and v3 (3 m) ahead and
    v1 behind: its leader is v2, r_x = 2; v1's is v0 (1 m), v2's is v3 (1.8 m), v3 has none.
    Far off (y = 100, 200 m): one vehicle 0.01 m beyond the intersubjective distance ahead is
    no leader, one 0.01 m within it is. The same with 130 copies (the k-d tree search)."""
    cfg = default_supervisor_config(world)
    lim = cfg.intersubjective_distance
    vec = VectorStrategy(percept_landmarks(world), world.plan, world.leader_plan, cfg)
    pos = np.array([[0.0, 0.0], [-1.0, 0.0], [2.0, 1.5], [3.0, 0.0],
                    [0.0, 100.0], [lim + 0.01, 100.0], [0.0, 200.0], [lim - 0.01, 200.0]])
    want_leader = [2, 0, 3, -1, -1, -1, 7, -1]
    want_rx = [2.0, 1.0, 1.0, 0.0, 0.0, 0.0, lim - 0.01, 0.0]
    for copies in (1, 130):
        shift = np.repeat(np.arange(copies) * 1000.0, len(pos))
        p = np.tile(pos, (copies, 1)) + np.column_stack([np.zeros_like(shift), shift])
        head = np.tile([1.0, 0.0], (len(p), 1))
        leader, r_x = vec.leaders(p, head)
        base = np.repeat(np.arange(copies) * len(pos), len(pos))
        expect = np.where(np.tile(want_leader, copies) >= 0, np.tile(want_leader, copies) + base,
                          -1)
        np.testing.assert_array_equal(leader, expect)
        np.testing.assert_allclose(r_x, np.tile(want_rx, copies), atol=1e-12)


@pytest.mark.parametrize("grouped", [False, True])
def test_tree_leader_search_equals_comparing_every_pair(world, grouped):
    rng = np.random.default_rng(4)
    vec = VectorStrategy(percept_landmarks(world), world.plan, world.leader_plan,
                         default_supervisor_config(world))
    n = 600
    pos = np.column_stack([rng.uniform(0, 30, n), rng.uniform(-2, 6, n)])  # dense and sparse
    pos[:50] = rng.uniform(100, 101, (50, 2))  # a tight cluster: every neighbour in range
    head = heading_from_angle(rng.normal(0, 0.4, n))
    head[:50] = heading_from_angle(np.full(50, np.pi))  # ... all facing away from most
    group = rng.integers(0, 5, n) if grouped else None
    tree = vec._leaders_tree(pos, head, group)
    pairs = vec._leaders_pairs(pos, head, group)
    np.testing.assert_array_equal(tree[0], pairs[0])
    np.testing.assert_allclose(tree[1], pairs[1])
    assert (tree[0] >= 0).mean() > 0.5


def test_a_population_in_a_world_without_a_supervisor_plan_says_why():
    with pytest.raises(ValueError, match="a population flies the supervisor's plan, and world "
                                         "'wall-corridor' has no"):
        run_truth_population(load_world("wall-corridor"))


def test_poisson_emergence_passes_the_papers_tests_over_20_seeds():
    counts, passed, bins = {"P0": 0.0, "P1": 0.0, "P2+": 0.0}, 0, 0
    for seed in range(20):
        times = poisson_times(0.961, (0.0, 200.0), np.random.default_rng(seed))
        w = window_counts(times, (0.0, 200.0))
        for k in counts:
            counts[k] += w["probabilities"][k] * w["bins"]
        bins += w["bins"]
        passed += ks_poisson(times, (0.0, 200.0), 0.961)["p"] > 0.05
    expected = poisson_probabilities(0.961)
    for k, c in counts.items():
        p = c / bins
        se = np.sqrt(expected[k] * (1 - expected[k]) / bins)
        assert abs(p - expected[k]) < 3 * se, (k, p, expected[k])
    assert passed >= 18


def test_poisson_times_lie_uniformly_in_a_window_not_starting_at_zero():
    """Window [100, 300] s: every time inside it, sorted, uniform on it (scipy's KS test
    against U(100, 300)); the test above uses windows from 0 only."""
    times = poisson_times(0.961, (100.0, 300.0), np.random.default_rng(0))
    assert 100.0 <= times.min() and times.max() <= 300.0
    assert np.all(np.diff(times) >= 0)
    assert stats.kstest(times, stats.uniform(100.0, 200.0).cdf).pvalue > 0.01
    # the count is Poisson(0.961 · 200): within 4 standard deviations of its mean
    assert abs(len(times) - 192.2) < 4 * np.sqrt(192.2)


def test_the_expected_count_is_the_rate_times_the_windows_length():
    """10/s over 1,000 s late in the day is 10,000 vehicles (not 10/s times the end time);
    25/s is 25,000, over the limit."""
    assert check_expected_count(10.0, (9e5, 9e5 + 1000.0)) == pytest.approx(10_000)
    with pytest.raises(ValueError, match="2.5e\\+04 vehicles expected, more than a "
                                         "population's 20000"):
        check_expected_count(25.0, (9e5, 9e5 + 1000.0))


def test_a_new_lane_starts_more_than_the_gap_after_the_previous_spawn():
    """Gap 5 ticks: spawns 5 ticks apart share a lane, 6 apart do not."""
    np.testing.assert_array_equal(lanes_of(np.array([0, 5, 10, 16, 17, 30]), 5),
                                  [0, 0, 0, 1, 1, 2])
    assert lanes_of(np.array([], int), 5).tolist() == []


def test_lanes_side_by_side_equal_one_global_run(world, monkeypatch):
    cfg = PopulationConfig(window=(0.0, 30.0), seed=5)
    lanes = run_truth_population(world, cfg)
    monkeypatch.setattr(truth, "LANE_GAP_S", 1e6)  # a single lane: one global simulation
    one = run_truth_population(world, cfg)
    assert [t.id for t in lanes.tracks] == [t.id for t in one.tracks]
    for a, b in zip(lanes.tracks, one.tracks, strict=True):
        np.testing.assert_allclose(a.t, b.t, atol=1e-9)
        np.testing.assert_allclose(a.xy, b.xy, atol=1e-9)
    assert lanes.switches == one.switches
    assert lanes.outcomes == one.outcomes


def test_a_population_flies_at_bat_speed_and_samples_at_the_camera_rate(world):
    res = run_truth_population(world, PopulationConfig(window=(0.0, 20.0), seed=2))
    assert len(res.tracks) == len(res.emergence)
    for tr in res.tracks:
        np.testing.assert_allclose(np.diff(tr.t), 1 / 131.5, rtol=1e-6)
        speed = np.hypot(*np.diff(tr.xy, axis=0).T) * 131.5
        assert abs(speed.mean() - world.vehicle.speed) < 2.5  # 10.17 m/s, 0.5 m/s spread
        assert abs(tr.t[0] - res.emergence[int(tr.id[1:])]) < 1 / 131.5
    assert sum(res.leader_ticks.values()) > 0  # someone followed someone


def test_entry_speeds_have_the_configured_spread(world):
    """Speeds are Gaussian about the world's speed with standard deviation ``speed_std``: over
    4,000 draws the sample standard deviation is within 5 % of 0.5 m/s (its standard error
    is 0.5 / sqrt(2 · 3999) m/s, 1.1 %)."""
    _, _, speed = entry_states(world, 4000, np.random.default_rng(0), 0.5, body_radius=0.15)
    assert np.std(speed, ddof=1) == pytest.approx(0.5, rel=0.05)
    assert np.mean(speed) == pytest.approx(world.vehicle.speed, abs=4 * 0.5 / np.sqrt(4000))


def test_a_vehicle_is_first_seen_past_the_entry_line_by_its_flight_since_emerging(world):
    """A vehicle emerges at its time on the entry line x = 0 and is first sampled at the next
    tick, as far past the line as it flew in between: lag / dt of one tick's travel (its
    heading is within a few degrees of +x)."""
    res = run_truth_population(world, PopulationConfig(window=(0.0, 10.0), seed=2))
    dt = 1 / 131.5
    assert len(res.tracks) > 3
    for tr in res.tracks:
        lag = tr.t[0] - res.emergence[int(tr.id[1:])]
        assert 0.0 <= lag < dt
        flown = np.hypot(*(tr.xy[1] - tr.xy[0])) * lag / dt
        assert 0.9 * flown - 1e-9 <= tr.xy[0, 0] <= flown + 1e-9, (tr.id, lag, tr.xy[0])


def test_a_vehicle_times_out_at_its_first_sample_past_max_time():
    """open-field-pole's vehicles circle the pole until they time out: each at its first
    sample more than ``max_time_s`` = 2 s after its first, so its track lasts 2 s and one
    tick."""
    res = run_truth_population(load_world("open-field-pole"),
                               PopulationConfig(window=(0.0, 3.0), seed=0, max_time_s=2.0))
    dt = 1 / 131.5
    assert res.tracks and set(res.outcomes.values()) == {"timeout"}
    for tr in res.tracks:
        assert 2.0 + 0.5 * dt < tr.t[-1] - tr.t[0] < 2.0 + 1.5 * dt, tr.id


@pytest.mark.parametrize(("kw", "match"), [
    ({"rate": 0.0}, r"rate \(1/s\) must be a finite number > 0, got 0.0"),
    ({"rate": -1.0}, r"rate \(1/s\) must be"),
    ({"window": (5.0, 5.0)}, r"window \[5, 5\] s is empty"),
    ({"window": (10.0, 0.0)}, r"window \[10, 0\] s is empty"),
])
def test_bad_population_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        PopulationConfig(**kw)


def test_emergence_times_from_a_file(tmp_path):
    f = tmp_path / "times.csv"
    f.write_text("id,t\nb1,0.5\nb2,0.25  # comment\n\nb3,3\n")
    assert read_times(f).tolist() == [0.25, 0.5, 3.0]
    f.write_text("0.5\nabc\n")
    with pytest.raises(ValueError, match=r"times.csv: line 2: emergence time"):
        read_times(f)


def test_an_emergence_times_header_after_comments_and_blank_lines_is_a_header(tmp_path):
    """Comments and blank lines are skipped, so the header is the first line left: here line 3
    (it was read as a time, "line 3: emergence time 'id' is not a number"); a word after it
    is still an error."""
    f = tmp_path / "times.csv"
    f.write_text("# emergences of one night\n\nid,t\nb1,0.5\nb2,2\n")
    assert read_times(f).tolist() == [0.5, 2.0]
    f.write_text("# times\nt\n1.5\nlate\n")
    with pytest.raises(ValueError, match=r"times.csv: line 4: emergence time 'late'"):
        read_times(f)


def test_the_features_own_primitive_on_a_collision_course_spares_the_followers(world):
    """The collision-course rule read as "the feature's own primitive" (u_c[pole]) instead of
    the leader plan's next (u_d[b,c], which climbs toward the woods from the entry): over
    seeds 0-2 the share of vehicles that crash falls from over a tenth to under 3 %
    (docs/populations.md: 296 and 26 of 1,955 over seeds 0-9)."""
    crashed = {}
    for target in ("next", "feature"):
        outcomes = [o for s in range(3) for o in run_truth_population(
            world, PopulationConfig(seed=s, collision_target=target)).outcomes.values()]
        crashed[target] = outcomes.count("collision") / len(outcomes)
    assert crashed["next"] > 0.1 and crashed["feature"] < 0.03, crashed


def test_the_woods_on_the_right_of_travel_collide_where_they_are():
    """Every wooded region counts, on its own side of travel: the mirrored corridor's woods
    are below its edge (vehicles entering on its axis are not in them), and the both-sides
    corridor's second region is woods too."""
    mirrored = load_world("bamberger-corridor-mirrored")
    hits = truth._Obstacles(mirrored, 0.15)
    assert hits.hit(np.array([[0.0, -1.5], [5.0, 0.0]])).tolist() == [False, False]
    assert hits.hit(np.array([[0.0, -3.5], [8.0, -5.8]])).tolist() == [True, True]
    result = run_truth_population(mirrored, PopulationConfig(seed=0, window=(0.0, 8.0)))
    assert result.outcome_counts().get("goal", 0) > 0
    both = load_world("bamberger-corridor-both-sides")
    edge = both.woods[0]
    x = 9.0
    inside = np.array([[x, float(edge.y_at(x)) - 0.5]])
    assert truth._Obstacles(both, 0.15).hit(inside).tolist() == [True]
    assert not truth._Obstacles(load_world("bamberger-corridor"), 0.15).hit(inside)[0]
