"""The one-point fast paths of WorldGeometry (worlds/point_queries.py and the per-point memo)
against its array forms: the same bits for every bundled world, and answers that callers may
change without harm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from worlds.geometry import WorldGeometry
from worlds.loader import list_worlds, load_world

GEOMETRIES = {name: WorldGeometry(load_world(name)) for name in list_worlds()}


def _special_points(g: WorldGeometry) -> list[tuple[float, float]]:
    """Points where ties and exact zeros happen: circle centres and surfaces, segment ends."""
    pts = [tuple(c) for c in g.centres.tolist()]
    pts += [(c[0] + r, c[1]) for c, r in zip(g.centres.tolist(), g.radii.tolist(), strict=True)]
    for e in g.wood_edges:
        pts += [tuple(q) for q in e.tolist()]
    return pts


def _array_answer(g: WorldGeometry, x: float, y: float):
    """The array forms' answer for (x, y): asked with a second point, so no one-point path."""
    two = np.array([[x, y], [x + 0.37, y - 0.21]])
    ids, d = g.nearest(two)
    ids_o, d_o = g.nearest(two, include_woods=False)
    return ids[0], d[0], ids_o[0], d_o[0], g.in_woods(two)[0], g.distance_to_wood_edge(two)[0]


def _point_answer(g: WorldGeometry, x: float, y: float):
    p = np.array([x, y])
    ids, d = g.nearest(p)
    ids_o, d_o = g.nearest(p, include_woods=False)
    return ids[0], d[0], ids_o[0], d_o[0], g.in_woods(p)[0], g.distance_to_wood_edge(p)[0]


def _same(a, b) -> bool:
    return all((u == v) or (isinstance(u, float) and math.isnan(u) and math.isnan(v))
               for u, v in zip(a, b, strict=True))


@pytest.mark.parametrize("name", sorted(GEOMETRIES))
def test_one_point_answers_equal_the_array_forms_at_special_points(name):
    g = GEOMETRIES[name]
    for x, y in _special_points(g):
        g._memo.clear()
        assert _same(_point_answer(g, x, y), _array_answer(g, x, y)), (name, x, y)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(sorted(GEOMETRIES)), u=st.floats(-0.1, 1.1), w=st.floats(-0.1, 1.1))
def test_one_point_answers_equal_the_array_forms(name, u, w):
    g = GEOMETRIES[name]
    b = g.bounds
    x, y = b.x_min + u * (b.x_max - b.x_min), b.y_min + w * (b.y_max - b.y_min)
    first = _point_answer(g, x, y)  # computed (or remembered from an earlier example)
    assert _same(first, _array_answer(g, x, y))
    assert _same(_point_answer(g, x, y), first)  # remembered: the same answer


def test_remembered_answers_are_copies():
    g = WorldGeometry(load_world())
    p = np.array([2.0, 0.3])
    ids, d = g.nearest(p)
    d[0], ids[0] = -99.0, "changed"
    g.in_woods(p)[0] = True
    g.distance_to_wood_edge(p)[0] = -1.0
    ids2, d2 = g.nearest(p)
    fresh = WorldGeometry(load_world())
    assert ids2 == fresh.nearest(p)[0] and d2[0] == fresh.nearest(p)[1][0]
    assert g.in_woods(p)[0] == fresh.in_woods(p)[0]
    assert g.distance_to_wood_edge(p)[0] == fresh.distance_to_wood_edge(p)[0]
