"""Wooded regions on either side: edge + side, polygons, several regions, bundled corridors."""

from __future__ import annotations

import numpy as np
import pytest

from trials.sim.trial import Trial, TrialConfig
from worlds.geometry import WOODS, WorldGeometry
from worlds.loader import load_world
from worlds.schema import WorldFileError, parse_world

MINIMAL = """
name = "w"
[bounds]
x = [0.0, 20.0]
y = [-10.0, 10.0]
[start]
entry = [[0.0, -1.0], [0.0, 1.0]]
[goal]
line = [[18.0, -10.0], [18.0, 10.0]]
[[landmarks]]
id = "p"
kind = "pole"
position = [10.0, 0.0]
radius = 0.2
height = 3.0
side = "right"
[plan]
default = "u_c[p]"
"""


def _mirror(p: np.ndarray) -> np.ndarray:
    return np.asarray(p, float) * np.array([1.0, -1.0])


def test_mirrored_corridor_is_the_default_reflected():
    default = load_world("bamberger-corridor")
    mirrored = load_world("bamberger-corridor-mirrored")
    # Scenery: same ids, positions reflected across y = 0 (same seeds, same arc lengths).
    assert [s.id for s in mirrored.scenery] == [s.id for s in default.scenery]
    np.testing.assert_allclose(
        [s.position for s in mirrored.scenery], _mirror([s.position for s in default.scenery]),
        atol=1e-9,
    )
    # Geometry: membership and distances agree at reflected points.
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-3, 18, 500), rng.uniform(-5, 10, 500)])
    g0, g1 = WorldGeometry(default), WorldGeometry(mirrored)
    np.testing.assert_array_equal(g1.in_woods(_mirror(pts)), g0.in_woods(pts))
    np.testing.assert_allclose(g1.distance_to_wood_edge(_mirror(pts)),
                               g0.distance_to_wood_edge(pts), atol=1e-12)
    np.testing.assert_allclose(g1.clearance(_mirror(pts)), g0.clearance(pts), atol=1e-12)
    # Sides and plan mirrored: the pole is passed on the left now.
    assert [p.side for p in mirrored.plan] == [-p.side for p in default.plan]
    # No scenery in the corridor: the start region is clear of the woods.
    assert not g1.in_woods(np.array([mirrored.start.mean]))[0]


def test_both_sides_corridor_has_two_regions_and_a_clear_corridor():
    world = load_world("bamberger-corridor-both-sides")
    default = load_world("bamberger-corridor")
    assert [r.side for r in world.wooded_regions] == [1, -1]
    geo = WorldGeometry(world)
    # Points straight above the left edge and below the right edge are in the woods.
    left, right = world.wooded_regions
    for x in np.linspace(0.0, 17.0, 18):
        y_top, y_bottom = float(left.y_at(x)), float(right.y_at(x))
        assert geo.in_woods(np.array([[x, y_top + 0.1], [x, y_bottom - 0.1]])).all()
        mid = 0.5 * (y_top + y_bottom)
        assert not geo.in_woods(np.array([[x, mid]]))[0]
        assert geo.distance_to_wood_edge(np.array([[x, mid]]))[0] <= 0.5 * (y_top - y_bottom)
    # The first region's scenery is the default world's; the second's trees are below its edge.
    first = [s for s in world.scenery if s.id.startswith("woods-")]
    assert [s.position for s in first] == [s.position for s in default.scenery]
    second = [s for s in world.scenery if s.id.startswith("woods1-")]
    assert second and all(s.position[1] < float(right.y_at(s.position[0])) for s in second)
    # A ray cast straight down from the corridor meets the right-hand edge.
    hit = geo.cast_ray((6.0, 0.0), (0.0, -1.0), include_woods=True)
    assert hit.id in (WOODS, *geo.ids)
    assert hit.distance <= -float(right.y_at(6.0)) + 1e-9


def test_polygon_region_inside_distance_and_scenery():
    text = MINIMAL + """
[[woods]]
polygon = [[2.0, 3.0], [8.0, 3.0], [8.0, 7.0], [2.0, 7.0]]
tree_density = 1.0
foliage_density = 0.0
depth = 1.0
seed = 5
"""
    world = parse_world(text)
    geo = WorldGeometry(world)
    inside = geo.in_woods(np.array([[5.0, 5.0], [2.5, 3.5], [9.0, 5.0], [5.0, 2.0]]))
    assert inside.tolist() == [True, True, False, False]
    # Distance from (5, 0) to the square's lower side y = 3, from (5, 5) to its nearest side.
    np.testing.assert_allclose(geo.distance_to_wood_edge(np.array([[5.0, 0.0], [5.0, 5.0]])),
                               [3.0, 2.0])
    assert world.scenery and all(geo.in_woods(np.array([s.position]))[0] for s in world.scenery)
    # The same square written clockwise gives the same region and scenery inside it.
    cw = parse_world(text.replace("[[2.0, 3.0], [8.0, 3.0], [8.0, 7.0], [2.0, 7.0]]",
                                  "[[2.0, 7.0], [8.0, 7.0], [8.0, 3.0], [2.0, 3.0]]"))
    assert all(geo.in_woods(np.array([s.position]))[0] for s in cw.scenery)


def test_polygon_region_is_closed_by_its_last_side():
    """The side from the polygon's last point back to its first is an edge like the others:
    the square's left side x = 2 (from (2, 7) to (2, 3)) is 2 m from (0, 5) and a ray from
    there along +x meets it after 2 m (hand geometry: the other sides are sqrt(2^2 + 2^2) m
    from (0, 5) or more, and that ray would meet the right side x = 8 next)."""
    world = parse_world(MINIMAL + """
[[woods]]
polygon = [[2.0, 3.0], [8.0, 3.0], [8.0, 7.0], [2.0, 7.0]]
tree_density = 0.0
foliage_density = 0.0
""")
    geo = WorldGeometry(world)
    p = np.array([[0.0, 5.0]])
    assert geo.distance_to_wood_edge(p)[0] == pytest.approx(2.0, abs=1e-12)
    assert geo.clearance(p)[0] == pytest.approx(2.0, abs=1e-12)  # (the pole is 10 m away)
    hit = geo.cast_ray((0.0, 5.0), (1.0, 0.0))
    assert hit.id == WOODS and hit.distance == pytest.approx(2.0, abs=1e-12)
    d, ids = geo.cast_rays((0.0, 5.0), [(1.0, 0.0)])
    assert ids == [WOODS] and d[0] == pytest.approx(2.0, abs=1e-12)
    # (2.5, 5) is inside, 0.5 m from the closing side and 2 m or more from the others
    assert geo.clearance(np.array([[2.5, 5.0]]))[0] == pytest.approx(-0.5, abs=1e-12)


def test_edge_on_the_right_is_the_region_below_it():
    world = parse_world(MINIMAL + """
[[woods]]
edge = [[0.0, -3.0], [20.0, -3.0]]
side = "right"
foliage_density = 0.0
""")
    geo = WorldGeometry(world)
    assert geo.in_woods(np.array([[5.0, -3.5], [5.0, -2.5]])).tolist() == [True, False]
    assert all(s.position[1] < -3.0 for s in world.scenery)


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ('[[woods]]\nedge = [[0.0, -3.0], [20.0, -3.0]]\n', "woods[0].side"),
        ('[[woods]]\nside = "left"\n', "woods[0].edge"),
        ('[[woods]]\npolygon = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]\n', "woods[0].polygon"),
        ('[[woods]]\nedge = [[5.0, -3.0], [1.0, -3.0]]\nside = "left"\n', "woods[0].edge[1]"),
        ('[[woods]]\nedge = [[0.0, -3.0], [20.0, -3.0]]\nside = "up"\n', "woods[0].side"),
        ('woods = 3\n', "woods"),
    ],
)
def test_bad_woods_tables_name_the_key(extra, key):
    text = extra + MINIMAL if extra.startswith("woods =") else MINIMAL + extra
    with pytest.raises(WorldFileError) as info:
        parse_world(text, "w.toml")
    assert info.value.key == key


@pytest.mark.parametrize("world", ["bamberger-corridor-mirrored", "bamberger-corridor-both-sides"])
def test_truth_trial_reaches_the_goal(world):
    result = Trial(TrialConfig(world=world, seed=0, perception="truth")).run()
    assert result.outcome == "goal"
    assert result.metrics["min_clearance_m"] > 0.3


@pytest.mark.slow
@pytest.mark.parametrize("world", ["bamberger-corridor-mirrored", "bamberger-corridor-both-sides"])
def test_vision_succeeds_on_ten_seeds(world):
    outcomes = [Trial(TrialConfig(world=world, seed=s)).run().outcome for s in range(10)]
    assert outcomes.count("goal") == 10, outcomes
