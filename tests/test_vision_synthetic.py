"""Vision core on synthetic image sequences.

The scene here is test scaffolding: a tiny numpy ray caster (textured vertical cylinders on a
textured ground plane, optional flat-coloured boxes), written independently of ``vision.view``
so that a projection mistake there cannot cancel out. Its tests check the tracker, the per-track
loom, derotation, voting and the estimator against the exact geometry of the cylinders.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

# --------------------------------------------------------------------------------------------
# Synthetic scene (scaffolding)
# --------------------------------------------------------------------------------------------


def _texture_pyramid(rng: np.random.Generator, size: tuple[int, int], levels: int = 4,
                     sigma: float = 1.2) -> list[np.ndarray]:
    from scipy.ndimage import gaussian_filter

    noise = rng.random(size).astype(np.float32)
    tex = gaussian_filter(noise, sigma, mode="wrap")
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    out = [tex]
    for _ in range(levels - 1):
        prev = out[-1]
        nxt = gaussian_filter(prev, 2.0 ** len(out) * 0.6, mode="wrap")
        out.append(nxt)  # same resolution, blurred: a "mip level" without resizing
    return out


def _sample(pyr: list[np.ndarray], tu: np.ndarray, tv: np.ndarray, level: np.ndarray
            ) -> np.ndarray:
    """Bilinear, wrapped texture lookup at float texel coordinates, per-pixel blur level."""
    h, w = pyr[0].shape
    out = np.empty(tu.shape, np.float32)
    for lv, tex in enumerate(pyr):
        sel = level == lv
        if not sel.any():
            continue
        u, v = tu[sel], tv[sel]
        u0, v0 = np.floor(u), np.floor(v)
        fu, fv = (u - u0).astype(np.float32), (v - v0).astype(np.float32)
        u0 = u0.astype(np.int64) % w
        v0 = v0.astype(np.int64) % h
        u1, v1 = (u0 + 1) % w, (v0 + 1) % h
        out[sel] = ((tex[v0, u0] * (1 - fu) + tex[v0, u1] * fu) * (1 - fv)
                    + (tex[v1, u0] * (1 - fu) + tex[v1, u1] * fu) * fv)
    return out


@dataclass
class Box:
    """A flat-coloured vertical box: centre (x, y), yaw, half lengths, z range, RGB colour."""

    x: float
    y: float
    yaw: float
    half_length: float
    half_width: float
    z0: float
    z1: float
    rgb: tuple[int, int, int] = (255, 110, 0)


@dataclass
class Scene:
    """Textured vertical cylinders ``(x, y, radius, height)`` on a textured ground, plus boxes."""

    cylinders: np.ndarray
    seed: int = 0
    texel_m: float = 0.012
    ground_texel_m: float = 0.03
    ground: bool = True
    boxes: list[Box] = field(default_factory=list)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.cylinders = np.atleast_2d(np.asarray(self.cylinders, float))
        self._tex = [_texture_pyramid(rng, (256, 256)) for _ in range(3)]
        self._ground = _texture_pyramid(rng, (512, 512), sigma=1.5)

    def render(self, x: float, y: float, theta: float, intr, kind: str = "forward",
               cam_offset=(0.0, 0.0, 0.3)) -> np.ndarray:
        """RGB uint8 image of a level camera of ``kind`` on a vehicle at ``(x, y, theta)``."""
        w, h = intr.width, intr.height
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        xn = (uu - intr.cx) / intr.fx  # camera X (right)
        yn = (vv - intr.cy) / intr.fy  # camera Y (down)
        # Body-frame directions (a ahead, c left, h up), level camera.
        if kind == "forward":
            da, dc = np.ones_like(xn), -xn
        elif kind == "left":
            da, dc = xn, np.ones_like(xn)
        else:
            da, dc = -xn, -np.ones_like(xn)
        dh = -yn
        ct, st = math.cos(theta), math.sin(theta)
        dx, dy = ct * da - st * dc, st * da + ct * dc
        ox = x + ct * cam_offset[0] - st * cam_offset[1]
        oy = y + st * cam_offset[0] + ct * cam_offset[1]
        oz = cam_offset[2]
        best = np.full(xn.shape, np.inf)
        val = np.full(xn.shape, 0.8, np.float32)  # sky
        rgb = None
        hnorm = np.hypot(dx, dy)  # horizontal length of the ray direction per unit t
        # ground
        if self.ground:
            down = dh < -1e-9
            tg = np.where(down, -oz / np.where(down, dh, -1.0), np.inf)
            gx, gy = ox + tg * dx, oy + tg * dy
            foot = tg * np.sqrt(dx * dx + dy * dy + dh * dh) / intr.fx / self.ground_texel_m
            foot = foot / np.maximum(np.abs(dh) / np.sqrt(dx * dx + dy * dy + dh * dh), 0.05)
            lvl = np.clip(np.floor(np.log2(np.maximum(foot, 1e-6)) + 1), 0, 3).astype(int)
            sel = np.isfinite(tg)
            val[sel] = 0.25 + 0.5 * _sample(self._ground, gx[sel] / self.ground_texel_m,
                                            gy[sel] / self.ground_texel_m, lvl[sel])
            best = np.where(sel, tg, best)
        for k, (px, py, rad, height) in enumerate(self.cylinders):
            ex, ey = ox - px, oy - py
            a = dx * dx + dy * dy
            b = 2.0 * (dx * ex + dy * ey)
            c = ex * ex + ey * ey - rad * rad
            if c <= 0:
                continue
            disc = b * b - 4 * a * c
            hit = disc >= 0
            if not hit.any():
                continue
            t = np.where(hit, (-b - np.sqrt(np.where(hit, disc, 0.0))) / (2 * a), np.inf)
            z = oz + t * dh
            hit &= (t > 0) & (z >= 0) & (z <= height) & (t < best)
            if not hit.any():
                continue
            hx, hy = ex + t[hit] * dx[hit], ey + t[hit] * dy[hit]
            phi = np.arctan2(hy, hx)
            foot = t[hit] * hnorm[hit] / intr.fx / self.texel_m
            lvl = np.clip(np.floor(np.log2(np.maximum(foot, 1e-6)) + 1), 0, 3).astype(int)
            tex = self._tex[k % len(self._tex)]
            val[hit] = 0.1 + 0.8 * _sample(tex, phi * rad / self.texel_m,
                                           z[hit] / self.texel_m, lvl)
            best[hit] = t[hit]
        img = np.repeat((val * 255.0)[..., None], 3, axis=2)
        for box in self.boxes:
            cb, sb = math.cos(box.yaw), math.sin(box.yaw)
            # ray in box frame
            lx, ly = cb * (ox - box.x) + sb * (oy - box.y), -sb * (ox - box.x) + cb * (oy - box.y)
            ldx, ldy = cb * dx + sb * dy, -sb * dx + cb * dy
            tmin = np.zeros_like(dx)
            tmax = np.full(dx.shape, np.inf)
            for o_, d_, half in ((lx, ldx, box.half_length), (ly, ldy, box.half_width)):
                with np.errstate(divide="ignore", invalid="ignore"):
                    t1 = (-half - o_) / d_
                    t2 = (half - o_) / d_
                lo = np.where(np.abs(d_) < 1e-12, np.where(abs(o_) <= half, -np.inf, np.inf),
                              np.minimum(t1, t2))
                hi = np.where(np.abs(d_) < 1e-12, np.where(abs(o_) <= half, np.inf, -np.inf),
                              np.maximum(t1, t2))
                tmin, tmax = np.maximum(tmin, lo), np.minimum(tmax, hi)
            z = oz + tmin * dh
            hit = (tmin <= tmax) & (tmin > 0) & (z >= box.z0) & (z <= box.z1) & (tmin < best)
            img[hit] = box.rgb
            best[hit] = tmin[hit]
        del rgb
        return np.clip(img, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Intr:
    """Duck-typed intrinsics (what a calibration file would give)."""

    fx: float = 277.0
    fy: float = 277.0
    cx: float = 159.5
    cy: float = 119.5
    width: int = 320
    height: int = 240


@dataclass(frozen=True)
class Odo:
    """Duck-typed odometry reading."""

    t: float
    v: float
    omega: float
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


def drive(n: int, v: float, u: float, rate_hz: float = 30.0, x0: float = 0.0, y0: float = 0.0,
          th0: float = 0.0) -> list[Odo]:
    """Exact-arc poses of a unicycle at speed ``v`` and curvature ``u``."""
    from robots.kinematics import heading_from_angle, step_arc

    out = []
    pos, head = np.array([x0, y0]), heading_from_angle(th0)
    th = th0
    for k in range(n):
        out.append(Odo(k / rate_hz, v, v * u, float(pos[0]), float(pos[1]), th))
        pos, head = step_arc(pos, head, v, u, 1.0 / rate_hz)
        th += v * u / rate_hz
    return out


def corridor_trees(seed: int = 1, n: int = 8, spacing: float = 2.5, lateral: float = 1.4,
                   x0: float = 3.0) -> np.ndarray:
    """Two rows of trunks ``(x, y, r, height)`` along the x axis."""
    rng = np.random.default_rng(seed)
    rows = []
    for side in (1, -1):
        for i in range(n):
            rows.append((x0 + i * spacing + rng.uniform(-0.3, 0.3) + (0.0 if side > 0 else 1.2),
                         side * (lateral + rng.uniform(-0.2, 0.2)), rng.uniform(0.1, 0.16), 3.0))
    return np.array(rows)


CAM_OFFSET = (0.0, 0.0, 0.3)


def _forward_view():
    from vision.view import CameraView

    i = Intr()
    return CameraView(i.fx, i.fy, i.cx, i.cy, i.width, i.height, "forward", (0.2, 0.0, 0.3))


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------


def test_scene_projects_a_cylinder_where_the_pinhole_model_says() -> None:
    intr = Intr()
    scene = Scene(np.array([[4.0, 1.0, 0.2, 3.0]]), ground=False)
    img = scene.render(0.0, 0.0, 0.0, intr, cam_offset=CAM_OFFSET)
    dark = img[:, :, 0].astype(float) < 0.8 * 255 - 1  # the trunk, not the sky
    cols = np.nonzero(dark[100])[0]
    # Trunk centre at bearing atan(1/4) to the left: u = cx - fx * 1/4.
    assert abs(cols.mean() - (intr.cx - intr.fx * 0.25)) < 1.5
    # Apparent width between the tangent bearings eta0 +- asin(r / range).
    eta0, beta = math.atan2(1.0, 4.0), math.asin(0.2 / math.hypot(4.0, 1.0))
    width = intr.fx * (math.tan(eta0 + beta) - math.tan(eta0 - beta))
    assert abs(len(cols) - width) < 2.0


def test_view_rotation_matches_the_rover_camera_mounts() -> None:
    from robots.camera import CameraMount
    from vision.view import body_from_camera

    for mount in (CameraMount.forward(12.0), CameraMount.left(-5.0), CameraMount.right(20.0)):
        ours = body_from_camera(mount.kind, math.radians(mount.pitch_deg))
        assert np.allclose(ours, mount.rotation, atol=1e-12)


def test_view_offsets_follow_math_md_for_level_cameras() -> None:
    from vision.view import CameraView

    intr = Intr()
    # A point at body coordinates relative to the camera (a, c, h) = (4, 1, 0.5).
    fwd = CameraView.from_camera(intr, "forward")
    u = intr.cx - intr.fx * 1.0 / 4.0
    v = intr.cy - intr.fy * 0.5 / 4.0
    s, q, ok = fwd.offsets(fwd.rays(np.array([u, v])))
    assert ok and abs(s - intr.fx * 1.0 / 4.0) < 1e-9 and abs(q - intr.fx * 0.5 / 4.0) < 1e-9
    assert abs(s - (intr.cx - u)) < 1e-9  # s = cx - u for a level forward camera
    left = CameraView.from_camera(intr, "left")
    # Left camera, point 1 m ahead and 2 m to the left: u = cx + fx a / c.
    s, _, ok = left.offsets(left.rays(np.array([intr.cx + intr.fx * 0.5, intr.cy])))
    assert ok and abs(s - intr.fx * 0.5) < 1e-9


# --- tracker ------------------------------------------------------------------------------------

def _texture_image(seed: int, shape=(240, 320)) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    img = gaussian_filter(rng.random((shape[0] + 40, shape[1] + 40)), 2.0)
    img = (img - img.min()) / (img.max() - img.min()) * 255
    return img.astype(np.float32)


def _shift(img: np.ndarray, dx: float, dy: float, shape=(240, 320)) -> np.ndarray:
    import cv2

    m = np.float32([[1, 0, dx], [0, 1, dy]])
    out = cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), flags=cv2.INTER_CUBIC)
    return np.clip(out[20:20 + shape[0], 20:20 + shape[1]], 0, 255).astype(np.uint8)


def test_tracker_follows_subpixel_motion_and_keeps_ids() -> None:
    from vision.tracks import Tracker

    base = _texture_image(3)
    tr = Tracker()
    step = np.array([0.37, -0.21])
    tab = tr.update(_shift(base, 0, 0), 0.0)
    first = {int(i): p.copy() for i, p in zip(tab.ids, tab.points, strict=True)}
    assert 100 <= len(tab) <= tr.config.max_tracks
    for k in range(1, 11):
        tab = tr.update(_shift(base, *(k * step)), k / 30)
    err = [np.linalg.norm(p - first[int(i)] - 10 * step)
           for i, p in zip(tab.ids, tab.points, strict=True) if int(i) in first]
    assert len(err) >= 0.8 * len(first)  # most tracks survive ten frames
    assert np.median(err) < 0.1  # px, accumulated over ten frames (3.7 px of subpixel motion)
    # history holds the path, current frame last
    assert np.all(np.isfinite(tab.history[:, -1]))


def test_forward_backward_check_drops_tracks_on_an_unrelated_frame() -> None:
    from vision.tracks import Tracker

    tr = Tracker()
    tab0 = tr.update(_shift(_texture_image(4), 0, 0), 0.0)
    tab1 = tr.update(_shift(_texture_image(5), 0, 0), 1 / 30)
    survivors = set(tab0.ids.tolist()) & set(tab1.ids.tolist())
    assert len(survivors) < 0.1 * len(tab0)
    assert len(tab1) >= tr.config.min_tracks  # re-detected at once


def test_freak_reassociates_features_after_a_brief_occlusion() -> None:
    from vision.tracks import Tracker, TrackerConfig

    base = _texture_image(6)
    tr = Tracker(TrackerConfig(lost_frames=8))  # re-association on (the default), explicitly
    frames = [_shift(base, 0.3 * k, 0) for k in range(6)]
    for k in range(3):
        tab = tr.update(frames[k], k / 30)
    before = {int(i): p for i, p in zip(tab.ids, tab.points, strict=True)}
    occluded = frames[3].copy()
    occluded[:, 100:220] = 0  # a dark pole passes in front
    tab_occ = tr.update(occluded, 3 / 30)
    lost = set(before) - set(tab_occ.ids.tolist())
    assert len(lost) >= 20
    tab = tr.update(frames[4], 4 / 30)
    back = set(tab.ids[tab.reassociated].tolist()) & lost
    assert len(back) >= 0.3 * len(lost)  # same ids again after re-detection
    # and they are where they should be (0.6 px further along)
    err = [np.linalg.norm(p - before[int(i)] - (0.6, 0.0))
           for i, p in zip(tab.ids, tab.points, strict=True) if int(i) in back]
    assert max(err) < 0.3


# --- loom on synthetic drives -------------------------------------------------------------------

@dataclass
class _Run:
    rel: list
    in_view: int
    valid: int
    supports: list
    lateral_rel: list


def _run_landmarks(odo, scene, intr, kind="forward", cam_offset=(0.2, 0.0, 0.3), derotate=True,
                   skip=8, images=None) -> _Run:
    from vision.estimator import EstimatorConfig, LoomEstimator
    from vision.geometry import truth_landmark_percept
    from vision.loom import LoomConfig
    from vision.view import CameraView

    view = CameraView(intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height, kind,
                      cam_offset)
    lms = {f"t{i}": tuple(r[:3]) for i, r in enumerate(scene.cylinders)}
    est = LoomEstimator(None, view, lms, config=EstimatorConfig(loom=LoomConfig(derotate=derotate)))
    run = _Run([], 0, 0, [], [])
    for k, o in enumerate(odo):
        img = images[k] if images is not None else scene.render(o.x, o.y, o.theta, intr, kind,
                                                                 cam_offset)
        p = est.update(img, o)
        if k < skip:
            continue
        heading = (math.cos(o.theta), math.sin(o.theta))
        for lid, lp in p.landmarks.items():
            tru = truth_landmark_percept(lid, (o.x, o.y), heading, o.v, lms[lid][:2])
            if not 0.3 < tru.time_to_transit < 5.0 or lp.reason in ("out of view", "out of range"):
                continue
            run.in_view += 1
            if lp.valid:
                run.valid += 1
                run.rel.append(abs(lp.time_to_transit - tru.time_to_transit)
                               / tru.time_to_transit)
                run.supports.append(lp.support)
                assert math.isfinite(lp.loom) and math.isfinite(lp.time_to_transit)
                if lp.lateral is not None:
                    run.lateral_rel.append(abs(lp.lateral - tru.lateral) / abs(tru.lateral))
    return run


@pytest.fixture(scope="module")
def corridor_scene() -> Scene:
    return Scene(corridor_trees())


def test_straight_driving_tau_per_landmark(corridor_scene) -> None:
    run = _run_landmarks(drive(90, 1.0, 0.0), corridor_scene, Intr())
    assert run.in_view >= 100
    assert np.median(run.rel) <= 0.05
    assert run.valid / run.in_view >= 0.9
    assert np.median(run.supports) >= 5


def test_derotation_is_what_makes_turning_work(corridor_scene) -> None:
    odo = drive(75, 1.0, 0.3, y0=-0.3, th0=-0.3)
    intr = Intr()
    images = [corridor_scene.render(o.x, o.y, o.theta, intr, "forward", (0.2, 0.0, 0.3))
              for o in odo]
    with_rot = _run_landmarks(odo, corridor_scene, intr, images=images)
    without = _run_landmarks(odo, corridor_scene, intr, derotate=False, images=images)
    assert with_rot.in_view >= 40
    assert np.median(with_rot.rel) <= 0.10
    assert with_rot.valid / with_rot.in_view >= 0.8
    # Without derotation the yaw-induced flow swamps the loom: far fewer tracks pass, and
    # those that do are off.
    assert without.in_view >= 40
    assert without.valid / without.in_view < 0.5 * with_rot.valid / with_rot.in_view or (
        np.median(without.rel) > 3 * np.median(with_rot.rel))


def test_side_camera_gives_tau_and_lateral_distance() -> None:
    # A row of trunks 1.5 m to the left, passing the left camera.
    trees = np.array([[x, 1.5, 0.12, 3.0] for x in (1.5, 2.7, 3.9)])
    run = _run_landmarks(drive(75, 1.0, 0.0), Scene(trees, seed=2), Intr(), kind="left",
                         cam_offset=(0.05, 0.12, 0.3))
    assert run.in_view >= 30
    assert np.median(run.rel) <= 0.10
    assert run.valid / run.in_view >= 0.9
    assert run.lateral_rel and np.median(run.lateral_rel) <= 0.05


# --- voting ---------------------------------------------------------------------------------------

def test_vote_finds_the_cluster_among_noise_and_negative_looms() -> None:
    from vision.voting import VotingConfig, vote_loom

    rng = np.random.default_rng(7)
    cluster = rng.normal(0.8, 0.03, 30)
    outliers = rng.uniform(-1.0, 3.0, 15)
    v = vote_loom(np.concatenate([outliers, cluster, [np.nan, np.inf]]))
    assert v.valid and not v.fallback
    assert abs(v.loom - 0.8) < 0.03 and v.support >= 25
    assert int(v.members.sum()) == v.support
    # A far landmark: noise larger than the loom, so many values are negative (Fig. 12b).
    noisy = rng.normal(0.2, 0.2, 80)
    assert (noisy < 0).sum() >= 5
    v = vote_loom(noisy)
    assert v.valid and abs(v.loom - 0.2) < 0.06
    assert abs(np.mean(noisy[noisy > 0]) - 0.2) > abs(v.loom - 0.2)  # dropping negatives biases
    assert vote_loom(noisy, VotingConfig(bin_width=0.05)).valid


def test_vote_fallback_and_invalid_cases() -> None:
    from vision.voting import VotingConfig, vote_loom

    cfg = VotingConfig(min_support=3, min_support_fallback=2)
    v = vote_loom([0.5, 0.52], cfg)
    assert v.valid and v.fallback and abs(v.loom - 0.51) < 1e-9 and v.support == 2
    v = vote_loom([0.5, 2.5], cfg)  # two tracks that disagree
    assert not v.valid and v.support == 0 and v.loom == 0.0
    assert not vote_loom([], cfg).valid
    assert not vote_loom([np.nan, 50.0, -30.0], cfg).valid  # outside the histogram


def test_region_votes_follow_the_image_columns() -> None:
    from vision.voting import vote_regions

    rng = np.random.default_rng(1)
    u = np.concatenate([rng.uniform(0, 159, 40), rng.uniform(160, 319, 40)])
    lam = np.concatenate([rng.normal(0.4, 0.02, 40), rng.normal(1.5, 0.05, 40)])
    left, right = vote_regions(u, lam, 320, 2)
    assert abs(left.loom - 0.4) < 0.03 and abs(right.loom - 1.5) < 0.06
    assert left.support >= 35 and right.support >= 35
    assert len(vote_regions(u, lam, 320, 8)) == 8
    # columns on or past the image's border (a point tracked to u = 320 of a 320 px image)
    # count in the strip at that border: three votes each, enough for a regular vote
    left, right = vote_regions([-5.0, 0.0, 1.0, 319.9, 320.0, 330.0],
                               [0.4, 0.4, 0.4, 1.5, 1.5, 1.5], 320, 2)
    assert (left.valid, left.fallback, left.support, left.loom) == (True, False, 3, 0.4)
    assert (right.valid, right.fallback, right.support, right.loom) == (True, False, 3, 1.5)


# --- leader -----------------------------------------------------------------------------------

def _leader_run(alpha_deg: float, gap0: float, v_l: float, n: int = 75):
    from vision.estimator import LoomEstimator
    from vision.geometry import truth_leader_percept
    from vision.leader import LeaderAppearance
    from vision.view import CameraView

    intr = Intr()
    off = (0.2, 0.0, 0.15)
    view = CameraView(intr.fx, intr.fy, intr.cx, intr.cy, 320, 240, "forward", off)
    est = LoomEstimator(None, view, leader=LeaderAppearance(height_m=0.24,
                                                            face_to_origin_m=0.16))
    al = math.radians(alpha_deg)
    x_l = np.array([math.cos(-al), math.sin(-al)])  # x_l . y_f = -sin(alpha)
    base = Scene(corridor_trees())
    out = []
    for o in drive(n, 1.0, 0.0):
        r_l = np.array([gap0, 0.2]) + x_l * v_l * o.t
        base.boxes = [Box(r_l[0], r_l[1], -al, 0.16, 0.11, 0.03, 0.27)]
        p = est.update(base.render(o.x, o.y, o.theta, intr, cam_offset=off), o)
        out.append((p.leader, truth_leader_percept((o.x, o.y), (1.0, 0.0), 1.0, r_l, x_l, v_l)))
    return out


# the virtual loom's bars (1/s, median and largest |λ - λ_truth| over the valid frames) from
# measurements: 2.7e-6 / 1.2e-4 (truth 0), 4.1e-4 / 1.0e-3 (truth 3.2e-3), 3.8e-4 / 2.3e-3
# (truth 4.4e-3 to 6.0e-3; a leader faster than the follower, so v_l in place of v_f is seen)
@pytest.mark.parametrize(("alpha_deg", "gap0", "v_l", "lam_median", "lam_max"),
                         [(0.0, 2.0, 1.5, 3e-5, 5e-4), (8.0, 3.0, 1.0, 8e-4, 2.5e-3),
                          (-10.0, 2.5, 1.4, 8e-4, 4e-3)])
def test_leader_alpha_and_rx_from_colour_size_and_motion(alpha_deg, gap0, v_l, lam_median,
                                                         lam_max) -> None:
    run = _leader_run(alpha_deg, gap0, v_l)
    valid = [(p, t) for p, t in run if p is not None and p.valid]
    assert len(valid) >= 0.85 * len(run)
    a_err = np.median([abs(math.degrees(p.alpha - t.alpha)) for p, t in valid])
    rx_err = np.median([abs(p.r_x - t.r_x) / t.r_x for p, t in valid])
    assert a_err <= 3.0 and rx_err <= 0.10
    assert all(p.virtual_loom_valid == t.virtual_loom_valid for p, t in valid)
    lam_err = np.abs([p.virtual_loom - t.virtual_loom for p, t in valid])
    assert np.median(lam_err) <= lam_median and lam_err.max() <= lam_max
    assert all(2.0 <= t.r_x <= 6.5 for _, t in run)


def test_leader_first_frames_and_absence() -> None:
    run = _leader_run(0.0, 3.0, 1.0, n=3)
    assert all(p is not None and not p.valid and "few frames" in p.reason for p, _ in run)
    from vision.estimator import LoomEstimator
    from vision.leader import LeaderAppearance

    est = LoomEstimator(Intr(), "forward", leader=LeaderAppearance())
    img = Scene(corridor_trees()).render(0.0, 0.0, 0.0, Intr())
    assert est.update(img, Odo(0.0, 1.0, 0.0)).leader is None  # nothing orange in view


# --- feature-poor frames and bad input -----------------------------------------------------------

def _assert_finite(p) -> None:
    for lm in p.landmarks.values():
        for x in (lm.bearing, lm.time_to_transit, lm.loom):
            assert math.isfinite(x)


def test_blank_wall_and_black_frames_give_invalid_percepts() -> None:
    from vision.estimator import LoomEstimator
    from vision.leader import LeaderAppearance

    intr = Intr()
    lms = {"a": (3.0, 0.5, 0.1), "b": (5.0, -0.4)}
    for value in (0, 128, 255):
        est = LoomEstimator(intr, "forward", lms, leader=LeaderAppearance())
        for k in range(12):
            frame = np.full((240, 320, 3), value, np.uint8)
            p = est.update(frame, Odo(k / 30, 1.0, 0.0, k / 30, 0.0, 0.0))
            _assert_finite(p)
            assert not any(lm.valid for lm in p.landmarks.values())
            assert p.leader is None
            assert est.last is not None and len(est.last.tracks.ids) == 0
    # Textured frames, then the lights go out: the percepts turn invalid, nothing stale stays.
    scene = Scene(np.array([[3.0, 0.5, 0.1, 3.0], [5.0, -0.4, 0.1, 3.0]]))
    est = LoomEstimator(None, _forward_view(), lms)
    odo = drive(30, 1.0, 0.0)
    valid_before = 0
    for k, o in enumerate(odo):
        img = scene.render(o.x, o.y, o.theta, intr, cam_offset=(0.2, 0.0, 0.3))
        if k >= 20:
            img = np.zeros_like(img)
        p = est.update(img, o)
        _assert_finite(p)
        if 10 <= k < 20:
            valid_before += sum(lm.valid for lm in p.landmarks.values())
        if k >= 21:
            assert not any(lm.valid for lm in p.landmarks.values())
    assert valid_before >= 10


def test_bad_input_raises_clear_errors() -> None:
    from vision.errors import VisionConfigError, VisionInputError
    from vision.estimator import EstimatorConfig, LoomEstimator

    est = LoomEstimator(Intr(), "forward")
    with pytest.raises(VisionInputError, match="320x240"):
        est.update(np.zeros((100, 100, 3), np.uint8), Odo(0.0, 1.0, 0.0))
    with pytest.raises(VisionInputError, match="omega"):
        est.update(np.zeros((240, 320, 3), np.uint8), Odo(0.0, 1.0, float("nan")))
    with pytest.raises(VisionInputError, match="no time t"):
        est.update(np.zeros((240, 320, 3), np.uint8), object())
    est.update(np.zeros((240, 320), np.float32), Odo(0.0, 1.0, 0.0))  # gray float is fine
    with pytest.raises(VisionInputError, match="increase"):
        est.update(np.zeros((240, 320, 3), np.uint8), Odo(0.0, 1.0, 0.0))
    with pytest.raises(VisionConfigError, match="fx"):
        LoomEstimator(Intr(fx=0.0), "forward")
    with pytest.raises(VisionConfigError, match="mount"):
        LoomEstimator(Intr(), "upward")
    with pytest.raises(VisionConfigError, match="landmark 'p'"):
        LoomEstimator(Intr(), "forward", {"p": (1.0, "two")})
    with pytest.raises(VisionConfigError, match="lacks"):
        LoomEstimator(object(), "forward")
    with pytest.raises(VisionConfigError, match="config must be an EstimatorConfig"):
        LoomEstimator(Intr(), "forward", config={"loom.fit_window_s": 0.5})
    for bad, words in (({"n_regions": 0}, "n_regions must be an integer >= 1"),
                       ({"n_regions": 2.5}, "n_regions must be an integer"),
                       ({"leader_margin_px": -5}, "leader_margin_px must be an integer >= 0"),
                       ({"correct_pose": "no"}, "correct_pose must be True or False"),
                       ({"loom": {"fit_window_s": 0.5}}, "loom must be a LoomConfig"),
                       ({"region_tau": 5}, "region_tau must be a RegionConfig or None")):
        with pytest.raises(VisionConfigError, match=words):
            EstimatorConfig(**bad)


def test_odometry_may_be_a_dict() -> None:
    from vision.errors import VisionInputError
    from vision.estimator import LoomEstimator

    a, b = LoomEstimator(Intr(), "forward"), LoomEstimator(Intr(), "forward")
    rng = np.random.default_rng(0)
    for k in range(3):
        img = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
        pa = a.update(img, Odo(0.1 * k, 1.0, 0.2))
        pb = b.update(img, {"t": 0.1 * k, "v": 1.0, "omega": 0.2, "x": 0.0, "y": 0.0,
                            "theta": 0.0})
        assert a.last.odometry == b.last.odometry and pa == pb
    with pytest.raises(VisionInputError, match="odometry v must be a number"):
        b.update(img, {"t": 1.0, "v": "fast", "omega": 0.0})


# --- per-track loom on exact projections ---------------------------------------------------------

def _project_track(points_xy_h, path, view):
    """Pixel histories (N, H, 2) of world points ``(x, y, h)`` seen along ``path``."""
    hist = []
    for o in path:
        ct, st = math.cos(o.theta), math.sin(o.theta)
        rows = []
        for x, y, h in points_xy_h:
            dx, dy = x - o.x, y - o.y
            body = np.array([ct * dx + st * dy, -st * dx + ct * dy, h])
            rows.append(view.project_body(body))
        hist.append(rows)
    return np.transpose(np.array(hist, np.float32), (1, 0, 2))


@pytest.mark.parametrize("u", [0.0, 0.3])
def test_track_loom_is_exact_on_projected_tracks_and_flags_bad_ones(u) -> None:
    from vision.geometry import truth_landmark_percept
    from vision.loom import LoomConfig, TrackStatus, track_loom
    from vision.view import CameraView

    intr = Intr()
    view = CameraView(intr.fx, intr.fy, intr.cx, intr.cy, 320, 240, "forward", (0.2, 0.0, 0.3))
    path = drive(9, 1.0, u)
    pts = [(3.0, 0.8, 1.0), (4.0, -1.0, 0.1), (2.5, 0.4, 0.6), (6.0, 1.5, 2.0)]
    hist = _project_track(pts, path, view)
    times = np.array([o.t for o in path])
    speeds = np.ones(len(path))
    yaw = np.full(len(path), u * 1.0)
    ids = np.arange(len(pts))
    tl = track_loom(view, ids, hist, times, speeds, yaw, LoomConfig())
    o = path[-1]
    for k, (x, y, _) in enumerate(pts):
        truth = truth_landmark_percept("p", (o.x, o.y), (math.cos(o.theta), math.sin(o.theta)),
                                       1.0, (x, y))
        assert tl.status[k] == TrackStatus.VALID
        # measured: straight <= 7.6e-7 (1.2e-3 without the bias correction), turning <= 2.6e-3;
        # a window-mean yaw rate is exact only when straight
        tol = 1e-5 if u == 0.0 else 0.006
        assert abs(tl.tau[k] - truth.time_to_transit) / truth.time_to_transit < tol
        # derotated with the right yaw rate: no rotational flow left for the compass
        assert abs(tl.cross_flow[k] / (tl.q[k] * view.f)) < 2e-3
    # The same tracks spoiled: too short, static, receding, jittery.
    bad = hist[:4].copy()
    bad[0, :-2] = np.nan                                  # two observations only
    bad[1] = bad[1, -1]                                   # no image motion at all
    bad[2] = hist[2, ::-1]                                # flowing towards the centre
    bad[3] += np.random.default_rng(0).normal(0, 2.0, bad[3].shape).astype(np.float32)
    tl = track_loom(view, ids, bad, times, speeds, yaw, LoomConfig())
    if u == 0.0:
        assert [int(s) for s in tl.status] == [TrackStatus.TOO_SHORT, TrackStatus.TOO_SLOW,
                                                TrackStatus.BEHIND, TrackStatus.INCONSISTENT]
    else:  # turning, a pixel that stands still is a feature turning with the vehicle
        assert tl.status[0] == TrackStatus.TOO_SHORT and tl.status[3] == TrackStatus.INCONSISTENT
        assert TrackStatus.VALID not in [int(s) for s in tl.status]
    assert np.all(np.isfinite(tl.tau)) and np.all(np.isfinite(tl.loom))
    # Standing still: nothing is valid, everything stays finite.
    tl = track_loom(view, ids, hist, times, speeds * 0.0, yaw * 0.0, LoomConfig())
    assert np.all(tl.status == TrackStatus.TOO_SLOW) and np.all(np.isfinite(tl.tau))


def test_bias_correction_removes_the_hyperbola_bias_of_near_tracks() -> None:
    """Near features (τ ≈ 1 s) trace a hyperbola the line fit over-reads (docs/math.md step 5):
    without the correction τ is off by ~0.6 %, with it by a few 1e-6 of the truth percept."""
    from vision.geometry import truth_landmark_percept
    from vision.loom import LoomConfig, TrackStatus, track_loom
    from vision.view import CameraView

    intr = Intr()
    view = CameraView(intr.fx, intr.fy, intr.cx, intr.cy, 320, 240, "forward", (0.2, 0.0, 0.3))
    path = drive(9, 1.0, 0.0)
    # about 1 m ahead at the last frame, close enough to the centre for a line fit's residual
    pts = [(1.27, 0.1, 0.3), (1.27, -0.08, 0.38), (1.25, 0.0, 0.2), (1.3, 0.06, 0.24)]
    hist = _project_track(pts, path, view)
    times = np.array([o.t for o in path])
    speeds, yaw = np.ones(len(path)), np.zeros(len(path))
    ids = np.arange(len(pts))
    o = path[-1]
    truth = np.array([truth_landmark_percept("p", (o.x, o.y), (1.0, 0.0), 1.0, (x, y))
                      .time_to_transit for x, y, _ in pts])
    assert np.all(np.abs(truth - 1.0) < 0.05)
    errors = {}
    for on in (True, False):
        tl = track_loom(view, ids, hist, times, speeds, yaw, LoomConfig(bias_correction=on))
        assert np.all(tl.status == TrackStatus.VALID)
        errors[on] = (tl.tau - truth) / truth
    # measured: corrected +3.4e-6 to +4.0e-6, uncorrected -5.7e-3 to -6.4e-3
    assert np.abs(errors[True]).max() < 1e-4
    # the uncorrected fit over-reads the loom, so τ comes out short
    assert errors[False].max() < -2e-3


@pytest.mark.parametrize("detector", ["fast", "agast", "orb"])
def test_every_detector_option_tracks(detector) -> None:
    from vision.features import DetectorConfig
    from vision.tracks import Tracker, TrackerConfig

    base = _texture_image(8)
    tr = Tracker(TrackerConfig(detector=DetectorConfig(detector=detector)))
    for k in range(4):
        tab = tr.update(_shift(base, 0.5 * k, 0.2 * k), k / 30)
    assert len(tab) >= 60
    assert (tab.age >= 4).sum() >= 40  # tracked through all four frames


# --- the tracker's history against the loom fit window ------------------------------------------

def _percept_taus(scene, n: int, rate_hz: float, fit_window_s: float, history: int) -> list:
    from vision.estimator import EstimatorConfig, LoomEstimator
    from vision.loom import LoomConfig
    from vision.tracks import TrackerConfig

    intr = Intr()
    cfg = EstimatorConfig(tracker=TrackerConfig(history=history),
                          loom=LoomConfig(fit_window_s=fit_window_s))
    lms = {f"t{i}": tuple(r[:3]) for i, r in enumerate(scene.cylinders)}
    est = LoomEstimator(intr, "forward", lms, config=cfg)
    taus = []
    for o in drive(n, 1.0, 0.0, rate_hz):
        p = est.update(scene.render(o.x, o.y, o.theta, intr, "forward", (0.0, 0.0, 0.3)), o)
        taus.append(sorted((k, round(lp.time_to_transit, 9)) for k, lp in p.landmarks.items()
                           if lp.valid))
    return taus


def test_a_history_shorter_than_the_fit_window_is_reported_once(corridor_scene, caplog) -> None:
    """The history is counted in frames and the fit window in seconds, so which is longer
    depends on the camera's rate. A 1 s window at 40 Hz needs 41 frames: with fewer, the fits
    are cut short (the percepts differ from those of a history that spans the window) and the
    estimator says so once, naming the setting that fixes it; once the history spans the
    window, more history changes nothing."""
    with caplog.at_level(logging.WARNING, logger="vision.estimator"):
        short = _percept_taus(corridor_scene, 60, 40.0, 1.0, 16)
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warned) == 1 and "vision.tracker.history to at least 41" in warned[0]
    assert "0.375 s" in warned[0]  # 15 frame intervals of 25 ms
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="vision.estimator"):
        spanning = _percept_taus(corridor_scene, 60, 40.0, 1.0, 41)
        longer = _percept_taus(corridor_scene, 60, 40.0, 1.0, 64)
    assert not caplog.records
    assert spanning == longer
    assert spanning[-1] and short[-1] != spanning[-1]


@pytest.mark.parametrize("rate_hz, warns", [(30.0, False), (60.0, False), (85.0, False),
                                            (88.0, False), (90.0, True)])
def test_the_default_history_spans_the_default_window_up_to_85_hz(rate_hz, warns, caplog) -> None:
    """Cameras log at 30 or 60 Hz: the default settings must not cut their fits short. The 24
    frames hold every frame of the 0.27 s window while the 25th back, 24 intervals old, is
    outside it: at 88 Hz 24/88 = 0.273 s (no warning), at 90 Hz 24/90 = 0.267 s (warned)."""
    from vision.estimator import LoomEstimator

    est = LoomEstimator(Intr(), "forward")
    img = _shift(_texture_image(3), 0.0, 0.0)
    with caplog.at_level(logging.WARNING, logger="vision.estimator"):
        for k in range(40):
            est.update(img, Odo(k / rate_hz, 1.0, 0.0))
    assert bool(caplog.records) == warns
    if warns:  # frames 0 ... 24 intervals back lie inside the window: 25 of them
        assert caplog.records[0].getMessage().endswith("vision.tracker.history to at least 25")


def test_a_history_holding_the_whole_window_is_not_reported(corridor_scene, caplog) -> None:
    """At 88 Hz the default 24 frames span 0.261 s, less than the 0.27 s window, but the next
    frame back would be 0.273 s old: the fits are not cut (the percepts equal those of a
    history twice as long), so nothing is reported. The estimator used to warn and ask for
    25 frames, half a frame interval being its margin."""
    with caplog.at_level(logging.WARNING, logger="vision.estimator"):
        default = _percept_taus(corridor_scene, 36, 88.0, 0.27, 24)
        longer = _percept_taus(corridor_scene, 36, 88.0, 0.27, 48)
    assert not caplog.records
    assert default == longer and default[-1]


# --- leader: detection and the tracker on blobs made by hand -----------------------------------

def _hsv_frame(blobs, shape=(120, 160)) -> np.ndarray:
    """An RGB frame of dark grey with rectangles ``(x, y, w, h, (hue, sat, val))`` painted in
    OpenCV HSV."""
    import cv2

    hsv = np.zeros((*shape, 3), np.uint8)
    hsv[..., 2] = 60
    for x, y, w, h, colour in blobs:
        hsv[y:y + h, x:x + w] = colour
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def test_leader_detector_thresholds_pick_the_largest_leader_coloured_blob() -> None:
    """Hue 0-14 with saturation >= 170 and value >= 90: a saturated but darker orange
    (S 200, V 120) is the leader; a larger pale one (S 120, V 255) and a larger yellow one
    (hue 30) are not; of two leader-coloured blobs the larger wins."""
    from vision.leader import LeaderAppearance, LeaderDetector

    det = LeaderDetector(LeaderAppearance(hue_ranges=((0, 14),), min_saturation=170,
                                          min_value=90, min_area_px=12))
    frame = _hsv_frame([(10, 10, 20, 20, (5, 200, 120)), (60, 20, 40, 40, (5, 120, 255)),
                        (110, 60, 40, 40, (30, 255, 255))])
    blob = det.detect(frame)
    assert blob is not None and blob.bbox == (10, 10, 20, 20) and blob.area == 400
    two = det.detect(_hsv_frame([(10, 10, 10, 10, (8, 255, 200)),
                                 (60, 40, 20, 30, (8, 255, 200))]))
    assert two.bbox == (60, 40, 20, 30) and two.centroid == pytest.approx((69.5, 54.5))
    assert det.detect(_hsv_frame([(60, 20, 40, 40, (5, 120, 255))])) is None


def test_leader_height_is_a_high_percentile_of_the_column_heights_not_the_tallest() -> None:
    """A face 20 columns wide and 10 px tall with one 30 px column (an antenna, a reflection)
    beside it: the 80th percentile of the 21 column heights is 10 px; the tallest would be 30."""
    from vision.leader import LeaderAppearance, LeaderConfig, LeaderDetector

    det = LeaderDetector(LeaderAppearance(), LeaderConfig(height_percentile=80.0))
    blob = det.detect(_hsv_frame([(40, 50, 20, 10, (5, 255, 255)),
                                  (60, 30, 1, 30, (5, 255, 255))]))
    assert blob.bbox == (40, 30, 21, 30) and blob.height_px == 10.0


@pytest.mark.parametrize(("x", "y", "border"), [(0, 50, True), (140, 50, True), (70, 0, True),
                                                (70, 100, True), (1, 1, False),
                                                (139, 99, False)])
def test_leader_blob_touching_any_image_border_is_flagged(x, y, border) -> None:
    """A 20 x 20 blob in a 160 x 120 frame touches the border at x = 0, x + w = 160, y = 0 or
    y + h = 120; one pixel in from each it does not."""
    from vision.leader import LeaderAppearance, LeaderDetector

    blob = LeaderDetector(LeaderAppearance()).detect(_hsv_frame([(x, y, 20, 20,
                                                                  (5, 255, 255))]))
    assert blob.bbox == (x, y, 20, 20) and blob.touches_border is border


def _leader_track(view, app, config, leader_at, n: int = 15, v_f: float = 1.0,
                  omega: float = 0.2, rate_hz: float = 30.0):
    """Feed a LeaderTracker the blob a pinhole camera (worked here: u = cx - fx c / z,
    h = fy H / z with z the depth along the level forward axis) sees of the leader's face,
    for a follower on an exact arc (v_f, omega) from the origin; ``leader_at(t)`` gives the
    leader's body origin and heading. Returns the last percept and the truth there."""
    from vision.geometry import truth_leader_percept
    from vision.leader import LeaderBlob, LeaderTracker

    tracker = LeaderTracker(view, app, config)
    d_x, d_y, _ = view.offset_m
    for k in range(n):
        t = k / rate_hz
        th = omega * t
        r_f = np.array([v_f / omega * math.sin(th), v_f / omega * (1.0 - math.cos(th))])
        x_f = np.array([math.cos(th), math.sin(th)])
        y_f = np.array([-x_f[1], x_f[0]])
        r_l, th_l, v_l = leader_at(t)
        x_l = np.array([math.cos(th_l), math.sin(th_l)])
        face = r_l - app.face_to_origin_m * x_l
        a, c = float((face - r_f) @ x_f), float((face - r_f) @ y_f)
        z = a - d_x
        blob = LeaderBlob((100, 100, 10, 10), (view.cx - view.fx * (c - d_y) / z, view.cy),
                          view.fy * app.height_m / z, 100, False)
        p = tracker.update(blob, t, v_f, omega, (float(r_f[0]), float(r_f[1]), th))
    return p, truth_leader_percept(r_f, x_f, v_f, r_l, x_l, v_l, yaw_rate_f=omega)


def _leader_view():
    from vision.leader import LeaderAppearance, LeaderConfig
    from vision.view import CameraView

    # fx != fy: the range comes from the face's height, so from fy (and the bearing from fx)
    view = CameraView(300.0, 250.0, 160.0, 120.0, 320, 240, "forward", (0.2, 0.05, 0.15))
    return view, LeaderAppearance(height_m=0.24, face_to_origin_m=0.12), LeaderConfig(
        window_s=0.4, min_frames=5, min_leader_speed=0.05)


def test_leader_percept_from_exact_blobs_is_the_true_geometry() -> None:
    """Exact blobs of a leader driving straight at 1.2 m/s, heading 0.15 rad, while the
    follower turns at 0.2 rad/s: α, r_x, r_y (the body origin, face_to_origin_m ahead of the
    face along x_l), bearing, body-frame bearing rate and virtual loom are the truth's."""
    view, app, cfg = _leader_view()
    th_l, v_l = 0.15, 1.2

    def leader_at(t):
        return np.array([2.5, 0.3]) + v_l * t * np.array([math.cos(th_l), math.sin(th_l)]), \
            th_l, v_l

    p, truth = _leader_track(view, app, cfg, leader_at)
    assert p.valid and p.reason == ""
    for name in ("alpha", "r_x", "r_y", "bearing", "bearing_rate", "virtual_loom"):
        assert getattr(p, name) == pytest.approx(getattr(truth, name), abs=1e-6), name
    assert p.virtual_loom_valid == truth.virtual_loom_valid


def test_leader_heading_needs_min_leader_speed_and_forgets_beyond_the_window() -> None:
    """A leader creeping at 0.03 m/s (below min_leader_speed 0.05) has no heading; at
    0.08 m/s it has. One that turned from 0.15 to -0.2 rad at t = 0.3 s is seen with its new
    heading exactly once the window (0.4 s) holds only frames after the turn."""
    view, app, cfg = _leader_view()
    for v_l, valid in ((0.03, False), (0.08, True)):
        p, truth = _leader_track(view, app, cfg, lambda t, v=v_l: (
            np.array([2.5, 0.3]) + v * t * np.array([1.0, 0.0]), 0.0, v))
        assert p.valid is valid and (valid or "not moving" in p.reason)
    turn_t, v_l = 0.3, 1.0
    corner = np.array([2.5, 0.3]) + v_l * turn_t * np.array([math.cos(0.15), math.sin(0.15)])

    def turning(t):
        if t < turn_t:
            return np.array([2.5, 0.3]) + v_l * t * np.array([math.cos(0.15),
                                                              math.sin(0.15)]), 0.15, v_l
        return corner + v_l * (t - turn_t) * np.array([math.cos(-0.2), math.sin(-0.2)]), \
            -0.2, v_l

    n = 24  # the last frame at 23/30 s: the window from 0.367 s holds only frames after 0.3 s
    p, truth = _leader_track(view, app, cfg, turning, n=n)
    assert (n - 1) / 30 - cfg.window_s > turn_t
    assert p.valid and p.alpha == pytest.approx(truth.alpha, abs=1e-6)
    assert p.r_x == pytest.approx(truth.r_x, abs=1e-6)


# --- landmark association on tracks placed by hand ------------------------------------------

LM_FX, LM_CAM = 277.0, (0.2, 0.0, 0.3)


def _lm_view():
    from vision.view import CameraView

    return CameraView(LM_FX, LM_FX, 159.5, 119.5, 320, 240, "forward", LM_CAM)


def _bearing_tracks(bearing_deg, q=0.0, loom=1.0 / 3.0):
    """Voting tracks at camera bearings ``bearing_deg`` (positive left) and vertical offsets
    ``q`` (px, positive up), every one with loom ``loom``."""
    from vision.loom import VALID, TrackLoom

    eta = np.radians(np.asarray(bearing_deg, float))
    n = len(eta)
    z = np.zeros(n)
    u = 159.5 - LM_FX * np.tan(eta)
    return TrackLoom(np.arange(n), np.column_stack([u, np.full(n, 119.5)]).astype(np.float32),
                     eta, z, np.broadcast_to(np.asarray(q, float), (n,)).copy(), z, z,
                     np.full(n, 1.0 / loom), np.full(n, loom), z, np.zeros(n, bool),
                     np.full(n, VALID, np.int8), z, np.ones(n, bool), z, np.ones(n, bool))


def _associate(landmarks, tracks, bearing_std=None, **config):
    from vision.landmarks import LandmarkAssociator, LandmarkConfig, parse_landmarks
    from vision.voting import VotingConfig

    assoc = LandmarkAssociator(_lm_view(), parse_landmarks(landmarks),
                               VotingConfig(min_support=3), LandmarkConfig(**config))
    return assoc.percepts(tracks, (0.0, 0.0, 0.0), 1.0, bearing_std)


def test_a_trunk_collects_the_tracks_on_its_whole_silhouette() -> None:
    """A trunk of radius 0.3 m 3 m ahead of the camera spans asin(0.1) = 5.74 deg either
    side: tracks at +-4 and +-5 deg lie on it, though beyond the 1.5 deg window."""
    p, votes = _associate({"t": (3.2, 0.0, 0.3)}, _bearing_tracks([-5.0, -4.0, 4.0, 5.0]),
                          window_deg=1.5)
    assert p["t"].valid and p["t"].support == 4
    assert votes[0].half_width == pytest.approx(math.asin(0.1), abs=1e-12)


def test_a_nearer_trunk_claims_the_tracks_and_hides_the_one_behind() -> None:
    """Two trunks on one bearing, 3 m and 6 m ahead of the camera: the tracks at +-1, +-2 and
    +-4 deg lie on the near one's silhouette (5.74 deg), so it takes all six and the far one,
    hidden behind it, gets none."""
    p, _ = _associate({"far": (6.2, 0.0, 0.3), "near": (3.2, 0.0, 0.3)},
                      _bearing_tracks([-4.0, -2.0, -1.0, 1.0, 2.0, 4.0]))
    assert p["near"].valid and p["near"].support == 6
    assert not p["far"].valid and p["far"].reason == "no tracks on the landmark"


def test_tracks_on_the_ground_in_front_of_a_landmark_are_left_out() -> None:
    """The camera 0.3 m above the ground sees the ground 3 m ahead at q = -f 0.3 / 3 =
    -27.7 px (pinhole): tracks there (the foot of a pole 3 m ahead) count; tracks 5 px lower
    are ground nearer than the pole and do not."""
    q_foot = -LM_FX * LM_CAM[2] / 3.0
    foot, _ = _associate({"pole": (3.2, 0.0)}, _bearing_tracks([-0.5, 0.0, 0.5], q=q_foot))
    assert foot["pole"].valid and foot["pole"].support == 3
    ground, _ = _associate({"pole": (3.2, 0.0)}, _bearing_tracks([-0.5, 0.0, 0.5],
                                                                q=q_foot - 5.0))
    assert not ground["pole"].valid and ground["pole"].reason == "no tracks on the landmark"
    off, _ = _associate({"pole": (3.2, 0.0)}, _bearing_tracks([-0.5, 0.0, 0.5],
                                                             q=q_foot - 5.0), ground_cut=False)
    assert off["pole"].valid


def test_an_uncertain_pose_widens_the_search_to_gate_sigma_deviations() -> None:
    """A pole predicted straight ahead with a bearing uncertainty of 2 deg: the search reaches
    gate_sigma (3) x 2 = 6 deg, where the image shows three tracks at 5 - 5.4 deg; the
    landmark is measured there (the middle of their extent, 5.2 deg). Certain, it is not."""
    tracks = _bearing_tracks([5.0, 5.2, 5.4])
    p, votes = _associate({"pole": (3.2, 0.0)}, tracks, bearing_std=[math.radians(2.0)],
                          gate_sigma=3.0, window_deg=1.5)
    assert p["pole"].valid and p["pole"].support == 3
    assert votes[0].measured_bearing == pytest.approx(math.radians(5.2), abs=1e-9)
    certain, _ = _associate({"pole": (3.2, 0.0)}, tracks, gate_sigma=3.0, window_deg=1.5)
    assert not certain["pole"].valid


def test_landmarks_near_the_image_edge_or_too_far_are_not_measured() -> None:
    """The 320 px camera with f = 277 px sees atan(160 / 277) = 30 deg either side: with an
    edge margin of 10 deg a landmark 25 deg right is out of view, one 15 deg right in view;
    beyond max_range_m (15 m) one 20 m ahead is out of range, one 10 m ahead is not."""
    def at(bearing_deg: float, rho: float = 3.0) -> tuple[float, float]:
        e = math.radians(bearing_deg)
        return (LM_CAM[0] + rho * math.cos(e), rho * math.sin(e))

    p, votes = _associate({"edge": at(-25.0), "inside": at(-15.0), "far": at(0.0, 20.0),
                           "near": at(0.0, 10.0)}, _bearing_tracks([]), edge_margin_deg=10.0,
                          max_range_m=15.0)
    assert (p["edge"].reason, votes[0].in_view) == ("out of view", False)
    assert votes[1].in_view and p["inside"].reason == "no tracks on the landmark"
    assert p["far"].reason == "out of range" and not p["far"].valid
    assert p["near"].reason == "no tracks on the landmark"


# --- the tracker's bookkeeping: ages, lost tracks, re-detection -----------------------------

def _occlusion_run(occluded, reveal: int, step_px: float = 0.3, lost_frames: int = 3,
                   extra_px: float = 0.0, **config):
    """Frames of one texture moving ``step_px`` per frame along +x (plus ``extra_px`` more at
    frame ``reveal``, the last), a dark pole over columns 100-220 in the frames ``occluded``.
    Returns the tracks seen just before the first occluded frame, the ids it lost, and the
    last frame's table."""
    from vision.tracks import Tracker, TrackerConfig

    base = _texture_image(6)
    tr = Tracker(TrackerConfig(lost_frames=lost_frames, **config))
    first = min(occluded)
    for k in range(reveal + 1):
        img = _shift(base, step_px * k + (extra_px if k == reveal else 0.0), 0)
        if k in occluded:
            img = img.copy()
            img[:, 100:220] = 0
        tab = tr.update(img, k / 30)
        if k == first - 1:
            before = {int(i): (p.copy(), int(a)) for i, p, a in zip(tab.ids, tab.points,
                                                                    tab.age, strict=True)}
        if k == first:
            lost = set(before) - set(tab.ids.tolist())
    return before, lost, tab


def _revived(lost, tab) -> list[int]:
    return [i for i in tab.ids[tab.reassociated].tolist() if i in lost]


def test_a_lost_track_waits_lost_frames_and_keeps_counting_its_age() -> None:
    """Tracks last seen in frame 2 and hidden in frames 3 and 4 come back in frame 5, 3
    frames later: within lost_frames = 3, so they are re-associated, their age the frames in
    which they were observed (frames 0-2, then 5); hidden one frame longer they are not."""
    before, lost, tab = _occlusion_run({3, 4}, 5, lost_frames=3)
    back = _revived(lost, tab)
    assert len(lost) >= 20 and len(back) >= 0.2 * len(lost)
    age = dict(zip(tab.ids.tolist(), tab.age.tolist(), strict=True))
    assert all(age[i] == before[i][1] + 1 for i in back)
    _, lost, tab = _occlusion_run({3, 4, 5}, 6, lost_frames=3)
    assert len(lost) >= 20 and not _revived(lost, tab)


def test_a_track_lost_right_after_its_detection_is_not_kept_for_reassociation() -> None:
    """reassoc_min_age = 2: tracks detected in frame 0 and lost in frame 1 (observed once)
    are not re-associated when they reappear; lost in frame 2 (observed twice) they are."""
    _, lost, tab = _occlusion_run({1}, 2, reassoc_min_age=2)
    assert len(lost) >= 20 and not _revived(lost, tab)
    _, lost, tab = _occlusion_run({2}, 3, reassoc_min_age=2)
    assert len(lost) >= 20 and _revived(lost, tab)


def test_a_lost_track_is_looked_for_where_its_motion_takes_it_meanwhile() -> None:
    """At 4 px per frame, tracks last seen in frame 2 are 12 px further in frame 5 (not the
    4 px of one frame's motion, beyond the search radius of 3 px + 1 px per frame lost); and
    when the scene also jumps 4.5 px more, the radius grown to 6 px still finds them."""
    for extra in (0.0, 4.5):
        before, lost, tab = _occlusion_run({3, 4}, 5, step_px=4.0, extra_px=extra)
        back = _revived(lost, tab)
        assert len(lost) >= 20 and len(back) >= 0.2 * len(lost), extra
        pos = dict(zip(tab.ids.tolist(), tab.points.tolist(), strict=True))
        err = [np.hypot(*(np.asarray(pos[i]) - before[i][0] - (12.0 + extra, 0.0)))
               for i in back]
        assert max(err) < 0.3, extra


def test_tracks_are_retired_after_max_age_frames() -> None:
    """max_age = 5: no track is ever older than 5 frames, so the first frame's tracks, which
    the smooth motion would keep, are all gone by the seventh frame."""
    from vision.tracks import Tracker, TrackerConfig

    base = _texture_image(3)
    tr = Tracker(TrackerConfig(max_age=5))
    first = set(tr.update(_shift(base, 0, 0), 0.0).ids.tolist())
    for k in range(1, 9):
        tab = tr.update(_shift(base, 0.3 * k, 0.0), k / 30)
        assert tab.age.max() <= 5
    assert not first & set(tab.ids.tolist())


def test_detection_tops_up_every_redetect_every_frames() -> None:
    """With more tracks than min_tracks and room left under max_tracks, new keypoints are
    looked for every redetect_every (3) frames: in frames 0, 3, 6 and 9."""
    from vision.tracks import Tracker, TrackerConfig

    base = _texture_image(3)
    tr = Tracker(TrackerConfig(max_tracks=1000, min_tracks=1, redetect_every=3))
    frames = []
    detect = tr._detect

    def recording(*args, **kwargs):
        frames.append(tr._frame)
        return detect(*args, **kwargs)

    tr._detect = recording
    for k in range(11):
        tr.update(_shift(base, 0.3 * k, 0.0), k / 30)
    assert frames == [0, 3, 6, 9]


def test_no_track_starts_on_the_leader_or_within_its_margin() -> None:
    """The leader's box (an orange 60 x 50 px rectangle on a texture) grown by
    leader_margin_px (10) on every side is kept free of new tracks: its edges' strong corners
    just outside it are left alone too."""
    import cv2

    from vision.estimator import EstimatorConfig, LoomEstimator
    from vision.leader import LeaderAppearance

    gray = _shift(_texture_image(3), 0, 0)
    rgb = cv2.cvtColor(gray, cv2.COLOR_GRAY2RGB)
    x, y, w, h, m = 120, 80, 60, 50, 10
    rgb[y:y + h, x:x + w] = (255, 80, 0)
    est = LoomEstimator(Intr(), "forward", leader=LeaderAppearance(),
                        config=EstimatorConfig(leader_margin_px=m))
    est.update(rgb, Odo(0.0, 1.0, 0.0))
    assert est.last.leader_blob is not None and est.last.leader_blob.bbox == (x, y, w, h)
    u, v = est.tracker.table.points.T
    assert len(u) >= 100
    inside = (u >= x - m) & (u < x + w + m) & (v >= y - m) & (v < y + h + m)
    assert not inside.any()
    # (without the margin, corners do start in that band: the check has something to catch)
    bare = LoomEstimator(Intr(), "forward", leader=LeaderAppearance(),
                         config=EstimatorConfig(leader_margin_px=0))
    bare.update(rgb, Odo(0.0, 1.0, 0.0))
    u, v = bare.tracker.table.points.T
    assert ((u >= x - m) & (u < x + w + m) & (v >= y - m) & (v < y + h + m)).any()
