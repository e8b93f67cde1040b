"""Browser tests of the MeshCat viewer: headless Chromium (Debian's ``chromium`` package, which
``.ci/run`` installs) opens the exported HTML file and the live viewer's URL, takes a
screenshot, and the pixels are checked against the scene: the pole and both rovers must be
where a pinhole model of the viewer's camera puts them, covering the area it predicts.

The test world is ``open-field-pole`` with its pole painted green and the start moved next to
the pole, so that pole, follower (slate blue) and leader (orange) are distinct colours in one
close view.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from trials.sim.stream import VehicleSample
from trials.viewer import AnimationBuilder, MeshcatViewer, ViewOptions, replay, synthetic_stream
from worlds.loader import world_path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (Debian package `chromium`; .ci/run installs it)")

W, H = 800, 600
EYE, TARGET = (6.5, -3.0, 2.0), (8.2, 1.0, 0.6)
FOV_DEG = 50.0
POLE_XY, POLE_R, POLE_H = (10.0, 0.0), 0.15, 6.0
GUI_ROWS = 22  # MeshCat's "Open Controls" bar at the top


def _test_world_text() -> str:
    text = world_path("open-field-pole").read_text(encoding="utf-8")
    for old, new in (("visual = { seed = 201 }",
                      "visual = { seed = 201, colour = [0.15, 0.70, 0.20] }"),
                     ("entry = [[0.0, -1.0], [0.0, 4.0]]", "entry = [[6.0, -1.0], [6.0, 4.0]]"),
                     ("mean = [0.0, 1.5]", "mean = [6.0, 1.5]")):
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def records():
    return synthetic_stream("open-field-pole", duration_s=1.0, leader=True,
                            world_text=_test_world_text())


def _poses(records, last: bool) -> dict[str, VehicleSample]:
    out: dict[str, VehicleSample] = {}
    for r in records:
        if isinstance(r, VehicleSample) and (last or r.vehicle not in out):
            out[r.vehicle] = r
    return out


def screenshot(url: str, out: Path, *, offline: bool) -> np.ndarray:
    """Chromium's screenshot of ``url`` after 5 s of virtual time, as (H, W, 3) uint8."""
    from PIL import Image

    with tempfile.TemporaryDirectory() as profile:
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               f"--user-data-dir={profile}", f"--screenshot={out}", f"--window-size={W},{H}",
               "--virtual-time-budget=5000"]
        if offline:  # no name resolves and every proxied request fails: nothing can load
            cmd += ["--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9"]
        else:
            cmd += ["--no-proxy-server"]
        proc = subprocess.run(cmd + [url], capture_output=True, timeout=120)
    assert out.is_file(), proc.stderr.decode(errors="replace")[-2000:]
    return np.asarray(Image.open(out).convert("RGB"))


# -- the expected picture ---------------------------------------------------------------------

def project(points: np.ndarray) -> np.ndarray:
    """Pixel coordinates of world points in the viewer's camera (three.js PerspectiveCamera:
    vertical FOV_DEG, looking from EYE at TARGET, z up)."""
    c, t = np.asarray(EYE, float), np.asarray(TARGET, float)
    d = (t - c) / np.linalg.norm(t - c)
    r = np.cross(d, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, d)
    f = (H / 2) / math.tan(math.radians(FOV_DEG / 2))
    p = np.atleast_2d(points) - c
    return np.column_stack([W / 2 + f * (p @ r) / (p @ d), H / 2 - f * (p @ u) / (p @ d)])


def hull_mask(points: np.ndarray) -> np.ndarray:
    """Pixels inside the convex hull of the projected points."""
    from matplotlib.path import Path as MplPath
    from scipy.spatial import ConvexHull

    px = project(points)
    hull = MplPath(px[ConvexHull(px).vertices])
    yy, xx = np.mgrid[0:H, 0:W]
    inside = hull.contains_points(np.column_stack([xx.ravel() + 0.5, yy.ravel() + 0.5]))
    mask = inside.reshape(H, W)
    mask[:GUI_ROWS] = False
    return mask


def _box(centre, size) -> np.ndarray:
    return np.array([[centre[0] + sx * size[0] / 2, centre[1] + sy * size[1] / 2,
                      centre[2] + sz * size[2] / 2]
                     for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


def rover_points(sample: VehicleSample) -> np.ndarray:
    """Corners of the chassis (and the leader's marker panel) at the sample's pose."""
    from robots.urdf import RoverSpec

    spec = RoverSpec.leader() if sample.vehicle == "leader" else RoverSpec()
    length, _, height = spec.chassis_size
    parts = [_box((spec.chassis_offset_x, 0.0, spec.chassis_z), spec.chassis_size)]
    if spec.marker_panel:
        mx, _, mz = spec.marker_size
        x = spec.chassis_offset_x - 0.5 * length + 0.5 * mx + 0.01
        parts.append(_box((x, 0.0, spec.chassis_clearance + height + 0.5 * mz),
                          spec.marker_size))
    p = np.vstack(parts)
    c, s = math.cos(sample.theta), math.sin(sample.theta)
    return np.column_stack([sample.x + c * p[:, 0] - s * p[:, 1],
                            sample.y + s * p[:, 0] + c * p[:, 1], p[:, 2]])


def pole_points() -> np.ndarray:
    th = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    return np.array([[POLE_XY[0] + POLE_R * math.cos(a), POLE_XY[1] + POLE_R * math.sin(a), z]
                     for a in th for z in (0.0, POLE_H)])


def classes(img: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels of the pole's green, the follower's slate blue and the leader's orange (by
    chromaticity, so lighting does not matter)."""
    rgb = img.astype(float)
    rgb[:GUI_ROWS] = 0.0
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return {
        "pole": (g > 1.6 * r) & (g > 1.6 * b) & (g > 60),
        "follower": (b > 1.6 * r) & (b > 1.4 * g) & (b > 60),
        "leader": (r > 2.0 * g) & (r > 3.0 * b + 1) & (r > 100),
    }


def check_picture(img: np.ndarray, poses: dict[str, VehicleSample]) -> dict[str, float]:
    """Assert that the screenshot shows the world and both rovers where expected."""
    from scipy.ndimage import binary_dilation

    assert img.shape == (H, W, 3)
    flat = img[GUI_ROWS:].reshape(-1, 3)
    _, counts = np.unique(flat, axis=0, return_counts=True)
    assert counts.max() / flat.shape[0] < 0.8, "the canvas is (nearly) one colour: blank"
    found = classes(img)
    expected = {"pole": hull_mask(pole_points()),
                "follower": hull_mask(rover_points(poses["follower"])),
                "leader": hull_mask(rover_points(poses["leader"]))}
    # Rovers: their wheels hide part of the chassis hull, so the band is wider than the pole's.
    bands = {"pole": (0.85, 1.15), "follower": (0.6, 1.25), "leader": (0.6, 1.25)}
    ratios = {}
    for name, mask in expected.items():
        assert mask.sum() > 300, f"{name} is too small in this view to be checked"
        got = found[name]
        ratio = got.sum() / mask.sum()
        inside = (got & binary_dilation(mask, iterations=3)).sum() / max(got.sum(), 1)
        lo, hi = bands[name]
        assert lo <= ratio <= hi, f"{name}: {got.sum()} px of its colour, {mask.sum()} expected"
        assert inside >= 0.9, f"{name}: only {inside:.0%} of its colour is where it should be"
        ratios[name] = ratio
    return ratios


# -- the tests --------------------------------------------------------------------------------

def test_exported_html_shows_the_world_offline(records, tmp_path):
    """The paused animation shows frame 0; Chromium may not resolve any host name."""
    html = replay(records, AnimationBuilder(ViewOptions(eye=EYE, target=TARGET)))
    page = tmp_path / "trial.html"
    page.write_text(html.static_html(play=False), encoding="utf-8")
    img = screenshot(page.as_uri(), tmp_path / "html.png", offline=True)
    check_picture(img, _poses(records, last=False))


def test_exported_html_animation_plays_to_the_end(records, tmp_path):
    """Playing, the 1 s animation has ended (clamped at its last frame) after 5 s."""
    html = replay(records, AnimationBuilder(ViewOptions(eye=EYE, target=TARGET)))
    page = tmp_path / "trial.html"
    page.write_text(html.static_html(play=True), encoding="utf-8")
    img = screenshot(page.as_uri(), tmp_path / "played.png", offline=True)
    first, last = _poses(records, last=False), _poses(records, last=True)
    moved = math.dist((first["follower"].x, first["follower"].y),
                      (last["follower"].x, last["follower"].y))
    assert moved > 0.9  # 1 m: the rover's own length three times over
    check_picture(img, last)


def test_live_url_shows_the_trial(records, tmp_path):
    """A live viewer with its own server; the browser shows the latest state."""
    viewer = MeshcatViewer(options=ViewOptions(eye=EYE, target=TARGET))
    try:
        _feed(viewer, records)
        viewer.flush()
        assert viewer.failed is None and viewer.web_url is not None
        assert viewer.web_url.startswith("http://127.0.0.1:")
        img = screenshot(viewer.web_url, tmp_path / "live.png", offline=False)
        check_picture(img, _poses(records, last=True))
    finally:
        viewer.close(None)


def _feed(viewer, records) -> None:
    from trials.sim.stream import TrialSummary, dispatch

    for r in records:  # everything but the summary (closing would stop the server)
        if not isinstance(r, TrialSummary):
            dispatch(viewer, r)
