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
from vision.loom import LoomConfig
from vision.regions import RegionConfig, region_members, trimmed_means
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
