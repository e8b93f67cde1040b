"""Frame sources (simulated camera, video file, image folder + odometry CSV) and the overlay."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_vision_synthetic import Intr, Scene, drive  # noqa: E402

from vision.errors import VisionInputError  # noqa: E402


def _frames(n: int = 24):
    intr = Intr()
    scene = Scene(np.array([[3.0, 0.6, 0.12, 3.0], [4.0, -0.5, 0.12, 3.0]]), seed=4)
    odo = drive(n, 1.0, 0.1)
    return [scene.render(o.x, o.y, o.theta, intr, cam_offset=(0.2, 0.0, 0.3)) for o in odo], odo


def test_import_vision_does_no_opencv_work() -> None:
    code = "import sys, vision; assert 'cv2' not in sys.modules; print(vision.LoomEstimator)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert "LoomEstimator" in out.stdout


def test_odometry_csv_round_trip_and_pose_integration(tmp_path: Path) -> None:
    from vision.sources import read_odometry_csv, write_odometry_csv

    _, odo = _frames(5)
    write_odometry_csv(tmp_path / "o.csv", odo, images=[f"{k}.png" for k in range(5)])
    back, images = read_odometry_csv(tmp_path / "o.csv")
    assert images == [f"{k}.png" for k in range(5)]
    for a, b in zip(odo, back, strict=True):
        assert (a.t, a.v, a.omega, a.x, a.y, a.theta) == (b.t, b.v, b.omega, b.x, b.y, b.theta)
    # Without a pose: integrated from v and omega along arcs (a quarter circle of radius 1).
    rows = ["t,v,omega"] + [f"{k * 0.01},1.0,1.0" for k in range(158)]
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    back, images = read_odometry_csv(tmp_path / "p.csv")
    assert images is None
    end = back[-1]
    assert abs(end.theta - 1.57) < 1e-9
    assert abs(end.x - math.sin(1.57)) < 1e-9 and abs(end.y - (1 - math.cos(1.57))) < 1e-9


@pytest.mark.parametrize(("text", "message"), [
    ("t,v\n0,1\n", "missing column.*omega"),
    ("t,v,omega\n0,1,0\n0.1,fast,0\n", "line 3, column 'v'.*not a number"),
    ("t,v,omega\n0,1,0\n0,1,0\n", "line 3, column 't'.*increase"),
    ("t,v,omega,x,y\n0,1,0,0,0\n", "all of x, y, theta"),
    ("t,v,omega\n", "no rows"),
    ("t,v,omega\n0,inf,0\n", "not finite"),
])
def test_odometry_csv_errors_name_file_line_and_column(tmp_path: Path, text, message) -> None:
    from vision.sources import read_odometry_csv

    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(VisionInputError, match=message) as err:
        read_odometry_csv(path)
    assert "bad.csv" in str(err.value)
    with pytest.raises(VisionInputError, match="does not exist"):
        read_odometry_csv(tmp_path / "none.csv")


def _percepts(source, intr=None):
    from vision.estimator import LoomEstimator
    from vision.view import CameraView

    i = intr or Intr()
    view = CameraView(i.fx, i.fy, i.cx, i.cy, 320, 240, "forward", (0.2, 0.0, 0.3))
    est = LoomEstimator(None, view, {"a": (3.0, 0.6, 0.12), "b": (4.0, -0.5, 0.12)})
    return [est.update(f.image, f.odometry) for f in source]


def test_image_folder_and_video_give_the_same_api(tmp_path: Path) -> None:
    import cv2

    from vision.sources import ImageFolderSource, SourceFrame, VideoFileSource, write_odometry_csv

    images, odo = _frames()
    for k, img in enumerate(images):
        cv2.imwrite(str(tmp_path / f"f{k:03d}.png"), img[:, :, ::-1])
    write_odometry_csv(tmp_path / "odometry.csv", odo)
    folder = ImageFolderSource(tmp_path)
    assert len(folder) == len(images)
    frames = list(folder)
    assert all(isinstance(f, SourceFrame) for f in frames)
    assert np.array_equal(frames[5].image, images[5])  # RGB, lossless
    direct = _percepts(SourceFrame(img, o, k)
                       for k, (img, o) in enumerate(zip(images, odo, strict=True)))
    via_folder = _percepts(folder)
    assert via_folder == direct
    assert sum(lm.valid for p in via_folder for lm in p.landmarks.values()) >= 10
    # Video (lossy): same frame count, close pixels, valid percepts.
    video = tmp_path / "run.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240))
    for img in images:
        w.write(np.ascontiguousarray(img[:, :, ::-1]))
    w.release()
    vid = list(VideoFileSource(video, tmp_path / "odometry.csv"))
    assert len(vid) == len(images)
    assert np.abs(vid[5].image.astype(int) - images[5].astype(int)).mean() < 6.0
    via_video = _percepts(VideoFileSource(video, odo))
    assert sum(lm.valid for p in via_video for lm in p.landmarks.values()) >= 10


def test_folder_source_errors(tmp_path: Path) -> None:
    from vision.sources import ImageFolderSource, VideoFileSource, write_odometry_csv

    _, odo = _frames(3)
    write_odometry_csv(tmp_path / "odometry.csv", odo)
    with pytest.raises(VisionInputError, match="has 0 images but the odometry has 3 rows"):
        ImageFolderSource(tmp_path)
    write_odometry_csv(tmp_path / "named.csv", odo, images=["a.png", "b.png", "c.png"])
    with pytest.raises(VisionInputError, match="a.png"):
        ImageFolderSource(tmp_path, tmp_path / "named.csv")
    with pytest.raises(VisionInputError, match="does not exist"):
        ImageFolderSource(tmp_path / "nope")
    with pytest.raises(VisionInputError, match="does not exist"):
        VideoFileSource(tmp_path / "nope.mp4", odo)


def test_simulated_camera_source_on_a_kinematic_rover() -> None:
    import pybullet as pb

    from robots.camera import Camera, CameraConfig
    from robots.kinematic_rover import KinematicRover
    from robots.odometry import Pose2D
    from robots.rover import add_flat_ground
    from vision.sources import SimulatedCameraSource

    client = pb.connect(pb.DIRECT)
    try:
        add_flat_ground(client)
        rover = KinematicRover(Pose2D(0.0, 0.0, 0.0))
        cam = Camera(CameraConfig())
        src = SimulatedCameraSource(cam, client, rover, n_frames=6, command=(1.0, 0.0))
        assert src.steps_per_frame == 8  # 240 Hz physics, 30 Hz camera
        frames = list(src)
    finally:
        pb.disconnect(physicsClientId=client)
    assert [f.index for f in frames] == list(range(6))
    assert all(f.image.shape == (240, 320, 3) and f.image.dtype == np.uint8 for f in frames)
    ts = [f.odometry.t for f in frames]
    assert all(b - a == pytest.approx(1 / 30) for a, b in zip(ts, ts[1:], strict=False))
    assert frames[-1].truth is not None and frames[-1].truth.x > 0.0


def test_overlay_draws_tracks_charts_and_labels() -> None:
    from vision.estimator import LoomEstimator
    from vision.overlay import draw_overlay
    from vision.view import CameraView

    images, odo = _frames(20)
    i = Intr()
    view = CameraView(i.fx, i.fy, i.cx, i.cy, 320, 240, "forward", (0.2, 0.0, 0.3))
    est = LoomEstimator(None, view, {"a": (3.0, 0.6, 0.12), "b": (4.0, -0.5, 0.12)})
    for img, o in zip(images, odo, strict=True):
        est.update(img, o)
    out = draw_overlay(images[-1], est.last, est.view)
    chart = 90
    assert out.shape == (2 * 240 + 2 * chart, 640, 3) and out.dtype == np.uint8
    big = np.repeat(np.repeat(images[-1], 2, axis=0), 2, axis=1)
    changed = np.any(out[:480] != big, axis=2)
    assert changed.sum() > 500  # keypoints, flow vectors and labels drawn on the image
    assert out[480:].any()  # the binned-loom charts are not empty
    empty = draw_overlay(images[0], None, view)
    assert empty.shape == out.shape
    with pytest.raises(VisionInputError):
        draw_overlay(images[0], est.last, view, scale=0)
