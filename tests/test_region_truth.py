"""Region truth (trials.sim.region_truth) against a hand-worked wall: a plane ``x = X`` across
the world, rays worked out by hand from the pinhole model of a forward camera, the hit point's
distance ahead of the body origin over the speed (docs/math.md, "Region time-to-transit")."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from robots.camera_model import CameraIntrinsics, CameraMount
from trials.sim.region_truth import feature_truth_tau, obstacle_extents
from vision.view import CameraView

WALL_X, WALL_TOP = 6.0, 1.0
INTR = CameraIntrinsics(320, 240, 160.0, 160.0, 159.5, 119.5)
MOUNT = CameraMount("forward", (0.2, 0.05, 0.15))


class _Wall:
    """A wall ``x = WALL_X`` of height ``WALL_TOP``; ``cast_rays`` as WorldGeometry's: the
    horizontal distance from ``origin`` along each unit direction, and the id hit."""

    def cast_rays(self, origin, dirs):
        dirs = np.asarray(dirs, float)
        with np.errstate(divide="ignore"):
            d = (WALL_X - origin[0]) / dirs[:, 0]
        d = np.where(dirs[:, 0] > 0, d, np.inf)
        return d, ["wall" if np.isfinite(v) else None for v in d]


def _hand_tau(u: float, v: float, pos, theta: float, speed: float) -> float:
    """tau of the wall point behind pixel (u, v), by hand (NaN above the wall or below the
    ground)."""
    # forward camera: image right = -y, image down = -z, optical axis = +x (body)
    bx, by, bz = 1.0, -(u - INTR.cx) / INTR.fx, -(v - INTR.cy) / INTR.fy
    c, s = math.cos(theta), math.sin(theta)
    dx, dy, dz = MOUNT.offset_m
    ox, oy = pos[0] + c * dx - s * dy, pos[1] + s * dx + c * dy
    wx, wy = c * bx - s * by, s * bx + c * by
    t = (WALL_X - ox) / wx  # along the (unnormalised) ray, one unit of horizontal bx, by
    hx, hy = ox + t * wx, oy + t * wy
    z = dz + t * bz
    if not 0.0 <= z <= WALL_TOP:
        return math.nan
    return ((hx - pos[0]) * c + (hy - pos[1]) * s) / speed


def test_feature_tau_is_the_hit_points_distance_ahead_over_the_speed() -> None:
    """Pixels over the image of a turned rover: tau as worked out by hand, NaN where the ray
    passes over the wall or meets the ground first."""
    view = CameraView.from_camera(INTR, MOUNT)
    pos, theta, speed = (1.0, -0.4), 0.25, 0.8
    us, vs = np.meshgrid(np.linspace(0, 319, 9), np.linspace(0, 239, 31))
    pts = np.column_stack([us.ravel(), vs.ravel()])
    got = feature_truth_tau(_Wall(), view, pts, pos, (math.cos(theta), math.sin(theta)), speed,
                            extents={"wall": (0.0, WALL_TOP)})
    want = np.array([_hand_tau(u, v, pos, theta, speed) for u, v in pts])
    assert np.isnan(want).any() and np.isfinite(want).sum() > 30  # both kinds of pixel
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = np.isfinite(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-9)


def test_obstacle_extents_are_each_obstacles_bottom_and_top() -> None:
    """Landmarks stand on the ground; a solid spans from its own bottom to its top."""
    world = SimpleNamespace(obstacles=lambda: [SimpleNamespace(id="pole", height=2.5)],
                            solids=[SimpleNamespace(id="shelf", z=0.5, top=1.25)])
    assert obstacle_extents(world) == {"pole": (0.0, 2.5), "shelf": (0.5, 1.25)}


def test_a_raised_solid_is_not_seen_below_its_bottom() -> None:
    """A wall raised 0.3 m off the ground: a ray meeting it below 0.3 m sees nothing."""
    view = CameraView.from_camera(INTR, MOUNT)
    pts = np.array([[159.5, 119.5], [159.5, 200.0]])  # level (z = 0.15), and looking down
    got = feature_truth_tau(_Wall(), view, pts, (0.0, 0.0), (1.0, 0.0), 1.0,
                            extents={"wall": (0.3, WALL_TOP)})
    assert np.isnan(got).all()
    got = feature_truth_tau(_Wall(), view, pts[:1], (0.0, 0.0), (1.0, 0.0), 1.0,
                            extents={"wall": (0.0, WALL_TOP)})
    assert got[0] == pytest.approx(WALL_X)


class _HalfWall(_Wall):
    """The wall ``x = WALL_X`` only on one side of ``y = y_edge`` (``side`` +1: y > y_edge)."""

    def __init__(self, y_edge: float, side: float) -> None:
        self.y_edge, self.side = y_edge, side
        self.world = SimpleNamespace(obstacles=lambda: [],
                                     solids=[SimpleNamespace(id="wall", z=0.0, top=WALL_TOP)])

    def cast_rays(self, origin, dirs):
        d, ids = super().cast_rays(origin, dirs)
        y = origin[1] + d * np.asarray(dirs, float)[:, 1]
        d = np.where(self.side * (y - self.y_edge) > 0, d, np.inf)
        return d, [i if np.isfinite(v) else None for i, v in zip(ids, d, strict=True)]


def _band_support(fraction: float, side: float, k: int = 2) -> tuple[bool, int]:
    """(valid, support) of band ``k`` when the wall covers ``fraction`` of its columns from its
    right edge (``side`` = -1, image right = -y) or its left edge (``side`` = +1)."""
    from trials.sim.region_truth import RegionTruth
    from vision.regions import RegionConfig

    edges = np.asarray(RegionConfig().edges) * INTR.width - 0.5  # pixel coordinates
    lo, hi = edges[k], edges[k + 1]
    u_edge = hi - fraction * (hi - lo) if side < 0 else lo + fraction * (hi - lo)
    dx, dy, _ = MOUNT.offset_m
    y_edge = dy - (u_edge - INTR.cx) / INTR.fx * (WALL_X - dx)  # the ray through u_edge
    truth = RegionTruth(_HalfWall(y_edge, side), INTR, MOUNT)
    band = list(truth.regions((0.0, 0.0), (1.0, 0.0), 1.0).values())[k]
    return band.valid, band.support


def test_a_band_needs_at_least_half_its_rays_on_a_surface() -> None:
    """A wall over 70 % of the centre band's columns: valid; over 30 %: invalid, however exact
    the few rays that hit."""
    assert _band_support(0.7, -1.0)[0]
    valid, support = _band_support(0.3, -1.0)
    assert not valid and support > 0


def test_the_rays_are_spread_symmetrically_over_each_band() -> None:
    """A wall covering all but 2 % of a band from either side is met by the same number of
    rays: the columns sit symmetrically about the band's centre."""
    for k in range(5):
        assert _band_support(0.98, -1.0, k)[1] == _band_support(0.98, 1.0, k)[1], k


def test_a_bands_truth_is_over_the_members_with_a_surface_only(monkeypatch) -> None:
    """Four members of band 0, two on the wall and two looking over it: the band's truth is
    the mean of the two wall points' tau (by hand) and its count 2; the other bands are empty."""
    import trials.sim.region_truth as rt
    from vision.regions import RegionConfig

    pts = np.array([[150.0, 110.0], [170.0, 115.0], [150.0, 0.0], [170.0, 5.0]])
    monkeypatch.setattr(rt, "region_members", lambda tracks, view, config: np.zeros(4, int))
    view = CameraView.from_camera(INTR, MOUNT)
    config = RegionConfig(trim_fraction=0.0)
    means, counts = rt.member_truth_tau(_Wall(), SimpleNamespace(points=pts), view, view,
                                        config, (0.0, 0.0), (1.0, 0.0), 1.0,
                                        extents={"wall": (0.0, WALL_TOP)})
    want = [_hand_tau(u, v, (0.0, 0.0), 0.0, 1.0) for u, v in pts]
    assert np.isfinite(want[:2]).all() and np.isnan(want[2:]).all()
    assert counts[0] == 2 and means[0] == pytest.approx(np.mean(want[:2]), rel=1e-9)
    assert list(counts[1:]) == [0, 0, 0, 0]
