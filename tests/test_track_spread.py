"""Where new tracks go when the tracker has less room than candidates
(``vision.features.DetectorConfig.fill_cells_to``).

The spreading is checked against a plain greedy loop (one candidate at a time: the least
filled cell first, the strongest corner among equals), and in the loop: with a VGA camera in
the wall corridor the strongest corners lie on the right-hand wall and the box, and without
the rule they took every track within 3 s, leaving the left-hand bands empty.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trials.sim.perception import VisionPerceiver
from trials.sim.trial import Trial, TrialConfig
from vision.estimator import EstimatorConfig
from vision.features import DetectorConfig, FeatureExtractor
from vision.tracks import TrackerConfig

SHAPE = (240, 320)


def greedy(pts: np.ndarray, resp: np.ndarray, live: np.ndarray, max_points: int,
           config: DetectorConfig) -> list[int]:
    """The reference: pick one candidate at a time, the one whose cell holds the fewest points
    (live and picked, counted up to ``fill_cells_to``), the strongest among equals; at most
    ``per_cell`` picks per cell."""
    gx, gy = config.grid
    h, w = SHAPE

    def cell(p: np.ndarray) -> int:
        return (min(int(p[1] * gy / h), gy - 1) * gx + min(int(p[0] * gx / w), gx - 1))

    held = [0] * (gx * gy)
    for p in live:
        held[cell(p)] += 1
    picked_in = [0] * (gx * gy)
    left = list(range(len(pts)))
    out: list[int] = []
    to = config.fill_cells_to

    def key(i: int) -> tuple[float, float]:
        c = cell(pts[i])
        return (min(held[c] + picked_in[c], to), -float(resp[i]))

    while left and len(out) < max_points:
        ok = [i for i in left if picked_in[cell(pts[i])] < config.per_cell]
        if not ok:
            break
        best = min(ok, key=key)
        out.append(best)
        picked_in[cell(pts[best])] += 1
        left.remove(best)
    return out


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 60), n_live=st.integers(0, 40), room=st.integers(0, 50),
       to=st.integers(0, 4), seed=st.integers(0, 2**31))
def test_spread_is_the_greedy_fill(n: int, n_live: int, room: int, to: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    # candidates bunched into a few cells, as corners on one textured object are
    pts = np.column_stack([rng.choice([20.0, 60.0, 300.0], n) + rng.uniform(0, 30, n),
                           rng.uniform(0, 239, n)]).astype(np.float32)
    resp = (10.0 + rng.permutation(n)).astype(np.float32)  # distinct: no ties to break
    live = rng.uniform([0, 0], [319, 239], (n_live, 2)).astype(np.float32)
    config = DetectorConfig(grid=(8, 6), per_cell=3, fill_cells_to=to)
    got = FeatureExtractor(config).spread(pts, resp, SHAPE, room, live)
    want = greedy(pts, resp, live, room, config)
    assert sorted(got.tolist()) == sorted(want)


def test_the_empty_cell_gets_room_before_a_full_cells_strong_corners() -> None:
    """Twelve strong corners in a cell that already holds five tracks, two weak ones in an
    empty cell, room for four: the empty cell gets its two (``fill_cells_to=2``) and none
    with 0, which gives all four to the strong corners."""
    strong = np.column_stack([np.linspace(250, 275, 12), np.full(12, 20.0)])
    weak = np.array([[10.0, 20.0], [30.0, 20.0]])
    pts = np.vstack([strong, weak]).astype(np.float32)
    resp = np.array([90.0] * 12 + [15.0, 14.0], np.float32)
    live = np.column_stack([np.linspace(245, 279, 5), np.full(5, 30.0)]).astype(np.float32)
    for to, weak_picked in ((2, 2), (0, 0)):
        ex = FeatureExtractor(DetectorConfig(per_cell=6, fill_cells_to=to))
        got = ex.spread(pts, resp, SHAPE, 4, live)
        assert len(got) == 4 and int((got >= 12).sum()) == weak_picked


def test_fill_cells_to_is_checked() -> None:
    with pytest.raises(ValueError, match="fill_cells_to"):
        DetectorConfig(fill_cells_to=-1)


def left_share(fill_cells_to: int) -> float:
    """The share of the tracks in the left half of a VGA image after 3 s in the wall
    corridor."""
    seen: dict[str, VisionPerceiver] = {}

    def vision(ctx):  # the trial's vision perceiver, with the detector setting changed
        intr, mount = ctx.calibration
        config = EstimatorConfig(tracker=TrackerConfig(
            detector=DetectorConfig(fill_cells_to=fill_cells_to)))
        seen["p"] = VisionPerceiver.build(intr, mount, dict(ctx.landmarks), None,
                                          config=config)
        return seen["p"]

    Trial(TrialConfig(world="wall-corridor", perception=vision, width=640, height=480,
                      timeout_s=3.0)).run()
    x = seen["p"].last.tracks.points[:, 0]
    return float(np.mean(x < 320))


def test_a_vga_camera_keeps_tracks_on_both_walls() -> None:
    """The default keeps over a fifth of the tracks (measured: 0.30) on the left-hand wall's
    half of the image; without the rule (``fill_cells_to=0``) under a twentieth (0.011)."""
    assert left_share(DetectorConfig().fill_cells_to) > 0.2
    assert left_share(0) < 0.05


# --- detection rules by hand ------------------------------------------------------------------

def _texture(seed: int = 3) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.integers(0, 256, (SHAPE[0] // 4, SHAPE[1] // 4), np.uint8),
                     SHAPE[::-1], interpolation=cv2.INTER_LINEAR)
    return cv2.GaussianBlur(img, (3, 3), 0)


def test_occupancy_marks_the_cell_of_a_track_and_its_eight_neighbours() -> None:
    """Cells of min_distance_px = 6: a track at (30, 30) px is in cell (row 5, column 5);
    the cells within one of it (rows and columns 4-6) are occupied, no others."""
    fx = FeatureExtractor(DetectorConfig(min_distance_px=6.0))
    occ = fx.occupancy(SHAPE, np.array([[30.0, 30.0]], np.float32))
    expect = np.zeros_like(occ)
    expect[4:7, 4:7] = True
    np.testing.assert_array_equal(occ, expect)


def test_raw_keypoints_keep_border_px_from_every_image_border() -> None:
    """FAST finds corners up to the image's edges; raw() keeps only those at least
    border_px (6) from each of the four borders."""
    import cv2

    gray = _texture()
    h, w = gray.shape
    b = 6
    every = cv2.KeyPoint_convert(cv2.FastFeatureDetector_create(12, True).detect(gray))
    near = [(every[:, 0] < b).any(), (every[:, 0] > w - 1 - b).any(),
            (every[:, 1] < b).any(), (every[:, 1] > h - 1 - b).any()]
    assert all(near)  # the check below has something to remove on every side
    pts, _ = FeatureExtractor(DetectorConfig(border_px=b)).raw(gray)
    assert len(pts) and pts[:, 0].min() >= b and pts[:, 0].max() <= w - 1 - b
    assert pts[:, 1].min() >= b and pts[:, 1].max() <= h - 1 - b


def test_candidates_keep_the_strongest_corner_of_each_cell() -> None:
    """Non-maximum suppression at the min_distance_px cell size: of the raw keypoints in each
    6 px cell exactly one is a candidate, one with the cell's largest response (a plain loop
    over the raw keypoints is the reference)."""
    fx = FeatureExtractor(DetectorConfig(min_distance_px=6.0))
    gray = _texture()
    raw, resp = fx.raw(gray)
    best: dict[tuple[int, int], float] = {}
    for (u, v), r in zip(raw.tolist(), resp.tolist(), strict=True):
        key = (int(u // 6), int(v // 6))
        best[key] = max(best.get(key, -np.inf), r)
    pts, got = fx.candidates(gray, None)
    cells = [(int(u // 6), int(v // 6)) for u, v in pts.tolist()]
    assert sorted(cells) == sorted(best)  # one per cell that has any
    assert all(r == best[c] for c, r in zip(cells, got.tolist(), strict=True))
    assert np.all(np.diff(got) <= 0)  # strongest first
