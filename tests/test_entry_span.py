"""Entry draws never start a vehicle touching the woods or an obstacle.

The Gaussian entry draw is clipped to the clear part of the entry line
(:meth:`worlds.geometry.WorldGeometry.entry_span`), not to the whole segment, whose far end lies
on the wood edge in the corridor worlds. The reference is independent of the sphere tracing:
:meth:`WorldGeometry.clearance` of each drawn point, and the old rule (clip to the whole
segment) computed here for the draws that it never clipped.
"""

from __future__ import annotations

import numpy as np
import pytest

from robots.urdf import RoverSpec
from trials.population.truth import PopulationConfig, entry_states, run_truth_population
from trials.sim.trial import Trial, TrialConfig
from worlds.geometry import WorldGeometry
from worlds.loader import load_world
from worlds.tables import WorldFileError

CORRIDORS = ("bamberger-corridor", "bamberger-corridor-mirrored",
             "bamberger-corridor-both-sides")
FOOTPRINT = RoverSpec().footprint_radius  # the leader's spec has the same chassis


def _old_rule(world, seed: int) -> tuple[np.ndarray, float, bool]:
    """The entry point of a trial's draw clipped to the whole segment, and whether it was."""
    st = world.start
    p0, p1 = np.asarray(st.entry[0], float), np.asarray(st.entry[1], float)
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    raw = float(np.dot(np.subtract(st.mean, p0), u)) + np.random.default_rng(seed).normal(
        0.0, st.position_std)
    s = min(max(raw, 0.0), float(np.linalg.norm(p1 - p0)))
    return p0 + s * u, float(raw), s != raw


@pytest.mark.parametrize("name", CORRIDORS)
def test_trial_entries_of_seeds_0_to_1999_clear_the_footprint(name: str) -> None:
    trial = Trial(TrialConfig(world=name))
    ref = WorldGeometry(load_world(name))
    kept, changed, too_close = 0, [], []
    for seed in range(2000):
        pose = trial._entry_pose(np.random.default_rng(seed), FOOTPRINT)
        xy = np.array([[pose.x, pose.y]])
        assert ref.clearance(xy)[0] >= FOOTPRINT, (seed, pose)
        old, _, clipped = _old_rule(trial.world, seed)
        old_clear = ref.clearance(old[None])[0] >= FOOTPRINT
        if not old_clear:
            too_close.append(seed)
        if not clipped and old_clear:
            assert (pose.x, pose.y) == (old[0], old[1]), seed  # not clipped: unchanged
            kept += 1
        if (pose.x, pose.y) != (old[0], old[1]):
            changed.append(seed)
    # exactly the draws the old rule left closer than the footprint move (by the independent
    # clearance), the one clipped to the open end stays where it was
    assert changed == too_close
    # Regression list, not a derived value: the seeds this loop found moving when the entry span
    # was introduced (commit a142698, run over seeds 0-1999 of the three corridors): the draws
    # closer than the footprint to the wood edge (108, 235, 374 and 430 were inside the woods,
    # clipped to its edge); the other 1989 are kept (and one clipped to the open end). It
    # changes whenever the entry draw's random numbers or the corridor worlds change.
    assert changed == [108, 235, 374, 430, 481, 534, 684, 988, 1839, 1950]
    assert kept == 1989


def test_seed_108_no_longer_starts_in_the_woods() -> None:
    world = load_world("bamberger-corridor")
    old, _, _ = _old_rule(world, 108)
    assert WorldGeometry(world).clearance(old[None])[0] - FOOTPRINT < 0  # the defect
    pose = Trial(TrialConfig(seed=108))._entry_pose(np.random.default_rng(108), FOOTPRINT)
    assert WorldGeometry(world).clearance(np.array([[pose.x, pose.y]]))[0] >= FOOTPRINT


@pytest.mark.parametrize("name", CORRIDORS)
def test_population_entries_clear_the_body(name: str) -> None:
    world = load_world(name)
    body = PopulationConfig().body_radius
    pos, _, _ = entry_states(world, 200_000, np.random.default_rng(0), 0.5, body_radius=body)
    c = WorldGeometry(world).clearance(pos)
    assert c.min() >= body
    st = world.start
    s = (pos - np.asarray(st.entry[0])) @ st.direction
    assert (s > st.length - 0.5).any()  # the draw reaches the clipped end


def test_truth_population_seed_0_has_no_one_point_tracks() -> None:
    result = run_truth_population(load_world("bamberger-corridor"), PopulationConfig(seed=0))
    short = [tr.id for tr in result.tracks if len(tr.xy) < 2]
    assert short == []  # were v0022 at (0.02, 3.20) and v0073, in the woods at emergence


def test_a_mean_entry_closer_than_the_footprint_is_a_world_error() -> None:
    geo = WorldGeometry(load_world("bamberger-corridor"))
    with pytest.raises(WorldFileError, match=r"start\.mean.*footprint radius 1\.8"):
        geo.entry_span(1.8)  # the mean (0, 1.5) is 1.7 m from the wood edge
