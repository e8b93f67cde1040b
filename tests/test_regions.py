"""Region time-to-transit (vision.regions) on rendered wall corridors, against the exact
time-to-transit of the wall points behind the tracked features (tests/wall_helpers.py, a ray
caster independent of vision.view), and the contract's optional ``regions`` field."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import trim_mean
from test_vision_synthetic import Intr, Odo, drive
from wall_helpers import WallCorridor

from contract.percept import REGION_NAMES, Percept, RegionTau, percept_from_dict, percept_to_dict
from vision.errors import VisionConfigError
from vision.estimator import EstimatorConfig, LoomEstimator
from vision.loom import INCONSISTENT, VALID, LoomConfig, TrackLoom
from vision.regions import RegionConfig, region_members, region_taus, trimmed_means
from vision.view import CameraView

CAM = (0.2, 0.0, 0.3)


def _run(odo: list[Odo], scene: WallCorridor, derotate: bool = True, skip: int = 10):
    """Per frame and band: (estimated τ, truth τ) for valid bands, and the bands' validity."""
    intr = Intr()
    view = CameraView(intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height, "forward",
                      CAM)
    cfg = EstimatorConfig(loom=LoomConfig(derotate=derotate))
    est = LoomEstimator(None, view, config=cfg)
    pairs, valid = [], []
    for k, o in enumerate(odo):
        p = est.update(scene.render((o.x, o.y, o.theta), intr, CAM), o)
        if k < skip:
            continue
        tl = est.last.tracks
        band = region_members(tl, view, cfg.region_tau)
        truth = scene.pixel_tau(tl.points, (o.x, o.y, o.theta), o.v, intr, CAM)
        truth = np.clip(truth, -cfg.region_tau.tau_clip_s, cfg.region_tau.tau_clip_s)
        valid.append([p.regions[name].valid for name in REGION_NAMES])
        for i, name in enumerate(REGION_NAMES):
            region = p.regions[name]
            sel = (band == i) & np.isfinite(truth)
            if region.valid and sel.sum() >= 3:
                pairs.append((i, region.time_to_transit,
                              float(trim_mean(truth[sel], cfg.region_tau.trim_fraction))))
    return np.array(pairs), np.array(valid)


def _rel(pairs: np.ndarray) -> np.ndarray:
    return np.abs(pairs[:, 1] - pairs[:, 2]) / np.abs(pairs[:, 2])


@pytest.fixture(scope="module")
def corridor() -> WallCorridor:
    return WallCorridor(end_x=14.0)


def test_region_tau_matches_the_walls_driving_straight(corridor) -> None:
    pairs, valid = _run(drive(50, 1.0, 0.0, y0=0.2), corridor)
    assert np.median(_rel(pairs)) <= 0.10
    # the extreme bands see a near wall in every frame; the middle ones, looking farther
    # along the walls, in most (the centre's far end wall gives too few trackable features)
    assert valid[:, [0, 4]].mean() >= 0.95 and valid[:, [1, 3]].mean() >= 0.5
    # nearer wall on the left (y0 = 0.2): smaller τ in the left bands than in the right ones
    by_band = {i: np.median(pairs[pairs[:, 0] == i, 1]) for i in (0, 1, 3, 4)}
    assert by_band[0] < by_band[4] and by_band[1] < by_band[3]


def test_derotation_is_what_makes_region_tau_work_while_turning(corridor) -> None:
    odo = drive(45, 1.0, 0.3, y0=-0.3, th0=-0.1)
    with_rot, _ = _run(odo, corridor)
    without, _ = _run(odo, corridor, derotate=False)
    assert np.median(_rel(with_rot)) <= 0.12
    assert len(without) == 0 or np.median(_rel(without)) > 2 * np.median(_rel(with_rot))


def test_blank_frames_give_invalid_bands_with_no_support() -> None:
    intr = Intr()
    est = LoomEstimator(intr, "forward")
    for k in range(6):
        p = est.update(np.full((240, 320, 3), 128, np.uint8), Odo(k / 30, 1.0, 0.0, k / 30))
    assert set(p.regions) == set(REGION_NAMES)
    assert all(not r.valid and r.support == 0 and r.reason for r in p.regions.values())


def test_regions_are_optional_and_survive_the_percept_dict() -> None:
    plain = Percept(t=0.0, speed=1.0)
    assert "regions" not in percept_to_dict(plain) and plain.region("left") is None
    bands = {"left": RegionTau("left", 2.5, True, 12), "centre": RegionTau("centre", 0.0, False,
                                                                          2, "too few")}
    p = Percept(t=1.0, speed=1.0, regions=bands)
    back = percept_from_dict(percept_to_dict(p))
    assert back.regions == p.regions and back.region("left").time_to_transit == 2.5
    assert back.region("centre") is None
    with pytest.raises(ValueError, match="name must be one of"):
        RegionTau("middle", 1.0)
    with pytest.raises(ValueError, match="differs from its name"):
        Percept(t=0.0, speed=1.0, regions={"left": RegionTau("right", 1.0)})
    with pytest.raises(ValueError, match="time_to_transit"):
        RegionTau("left", float("nan"))


@pytest.mark.parametrize("kwargs, match", [
    ({"edges": (0.0, 0.5, 1.0)}, "6 column fractions"),
    ({"edges": (0.0, 0.3, 0.2, 0.6, 0.8, 1.0)}, "increase"),
    ({"edges": (0.0, 0.2, 0.4, 0.6, 0.8, 1.5)}, r"edges\[5\]"),
    ({"trim_fraction": 0.5}, "trim_fraction"),
    ({"min_support": 0}, "min_support"),
    ({"tau_clip_s": 0.0}, "tau_clip_s"),
])
def test_region_config_errors_name_the_setting(kwargs, match) -> None:
    with pytest.raises(VisionConfigError, match=match):
        RegionConfig(**kwargs)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(-1, 4), st.floats(-30, 30)), max_size=80),
       st.floats(0.0, 0.45))
def test_trimmed_means_agree_with_scipy_per_band(members, fraction) -> None:
    band = np.array([m[0] for m in members], np.int64)
    values = np.array([m[1] for m in members], float)
    means, counts = trimmed_means(band, values, 5, fraction)
    for k in range(5):
        vals = values[band == k]
        assert counts[k] == len(vals)
        if len(vals) and len(vals) - 2 * int(fraction * len(vals)) > 0:
            assert means[k] == pytest.approx(trim_mean(vals, fraction), abs=1e-9)


# ---------------------------------------------------------------- band membership, by hand

#: A square 320 x 240 forward camera: the default edges (0, 3, 5, 7, 9, 12 twelfths) cut it at
#: the columns 80, 133.3, 186.7 and 240.
SQUARE = CameraView(160.0, 160.0, 160.0, 120.0, 320, 240, "forward", CAM)


def _tracks(u, q=10.0, tau=2.0, status=VALID, flow_ok=True, rms=0.5) -> TrackLoom:
    """Tracks at columns ``u`` (row 100), every other per-track field given or broadcast."""
    u = np.asarray(u, float)
    n = len(u)

    def full(x, dtype=float):
        return np.broadcast_to(np.asarray(x, dtype), (n,)).copy()

    z = np.zeros(n)
    tau = full(tau)
    return TrackLoom(np.arange(n), np.column_stack([u, np.full(n, 100.0)]).astype(np.float32),
                     z, z, full(q), z, z, tau, 1.0 / tau, z, np.zeros(n, bool),
                     full(status, np.int8), z, np.ones(n, bool), full(rms), full(flow_ok, bool))


def test_a_track_on_a_band_edge_belongs_to_the_band_it_starts() -> None:
    """Band k spans [edges[k] w, edges[k+1] w): column 80 (= 3/12 of 320) is the left band's
    first column, 79.5 the extreme left's last; 240 (= 9/12) starts the extreme right."""
    band = region_members(_tracks([0.0, 79.5, 80.0, 240.0, 319.5]), SQUARE, RegionConfig())
    assert band.tolist() == [0, 0, 1, 4, 4]
    assert region_members(_tracks([80.0, 240.0]), SQUARE,
                          RegionConfig(square_bands=False)).tolist() == [1, 4]


def test_a_track_counts_up_to_the_residual_limit_and_from_the_horizon() -> None:
    """Not VALID (its line fit's residual too large) but flow_ok: it counts with a residual of
    at most max_residual_px (equal counts); and a track exactly at q = min_q_px counts."""
    cfg = RegionConfig(max_residual_px=2.0, min_q_px=5.0)
    tl = _tracks([10.0, 10.0, 10.0, 10.0, 10.0], q=[10.0, 10.0, 10.0, 5.0, 4.9],
                 status=[INCONSISTENT, INCONSISTENT, VALID, VALID, VALID],
                 rms=[2.0, 2.01, 9.0, 0.5, 0.5])
    assert region_members(tl, SQUARE, cfg).tolist() == [0, -1, 0, 0, -1]
    # and a track whose flow itself fails counts nowhere, whatever its residual
    assert region_members(_tracks([10.0], status=INCONSISTENT, flow_ok=False, rms=0.1),
                          SQUARE, cfg).tolist() == [-1]


def test_band_tau_clips_each_feature_and_is_valid_from_min_support() -> None:
    """Four centre tracks at τ = 1, 1, 1 and 1000 s with τ clipped to 10 s and nothing
    trimmed: (1 + 1 + 1 + 10) / 4 = 3.25 s, valid with exactly min_support = 4 tracks; three
    tracks are too few."""
    cfg = RegionConfig(trim_fraction=0.0, tau_clip_s=10.0, min_support=4)
    out = region_taus(_tracks([160.0] * 4, tau=[1.0, 1.0, 1.0, 1000.0]), SQUARE, cfg)
    assert out["centre"].valid and out["centre"].support == 4
    assert out["centre"].time_to_transit == pytest.approx(3.25, abs=1e-12)
    three = region_taus(_tracks([160.0] * 3), SQUARE, cfg)["centre"]
    assert not three.valid and three.support == 3 and three.reason == "too few features"
