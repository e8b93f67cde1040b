"""Lens distortion removed before the estimator (trials.recording.undistort), against the
textbook forward models written out in tests/rosbag_helpers.py (``distort``): a smooth pattern
through a lens and back is the pattern again, to a fifth of a grey level on average, and a
model or principal point that is off by little shows."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from rosbag_helpers import distort

from trials.recording.footage import CameraFile
from trials.recording.undistort import Undistorter
from trials.sim.stream import CameraInfo

CAM = CameraInfo(320, 240, 160.0, 160.0, 159.5, 119.5)
LENSES = {"plumb_bob": (-0.25, 0.08, 0.001, -0.001, 0.0),  # barrel, a webcam's
          "equidistant": (0.02, 0.005, 0.0, 0.0)}  # a fisheye (k1..k4)
INNER = (slice(8, -8), slice(8, -8))


def pattern() -> np.ndarray:
    v, u = np.mgrid[0:CAM.height, 0:CAM.width]
    grey = 127 + 60 * np.sin(u / 7.0) * np.cos(v / 9.0) + 40 * np.sin((u + v) / 13.0)
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[:, :, None], 3, 2)


def error(cam: CameraInfo, model: str, d: tuple[float, ...], recorded: np.ndarray
          ) -> np.ndarray:
    out = Undistorter(CameraFile(cam, "c", model, d))(recorded)
    return np.abs(out.astype(int) - pattern())[INNER]


@pytest.mark.parametrize("model", list(LENSES))
def test_a_lens_and_back_is_the_pinhole_image(model: str) -> None:
    d = LENSES[model]
    recorded = distort(pattern(), CAM, model, d)
    assert (recorded.sum(2) == 0).mean() > 0.2  # the lens sees well beyond the pinhole frame
    err = error(CAM, model, d, recorded)
    assert err.mean() < 0.3 and err.max() <= 3  # measured 0.17 / 0.20, 2
    assert error(CAM, model, tuple(0.9 * c for c in d), recorded).mean() > 0.4  # 6.1 / 0.52
    shifted = CameraInfo(320, 240, 160.0, 160.0, 160.0, 120.0)  # half a pixel off
    assert error(shifted, model, d, recorded).mean() > 0.5  # 0.66 / 0.86
    assert np.abs(recorded.astype(int) - pattern())[INNER].mean() > 10  # without undistorting


def test_standard_model_gives_cv2_undistort_pixels_and_no_distortion_is_identity() -> None:
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (CAM.height, CAM.width, 3), dtype=np.uint8)
    d = LENSES["plumb_bob"]
    cam = CameraFile(CAM, "c", "plumb_bob", d)
    assert np.array_equal(Undistorter(cam)(frame),
                          cv2.undistort(frame, cam.camera_matrix, np.array(d)))
    assert Undistorter(CameraFile(CAM, "c", "plumb_bob", (0.0,) * 5))(frame) is frame


def test_calibrations_name_the_fisheye_model(tmp_path) -> None:
    from types import SimpleNamespace as NS

    from hostile import CAMERA_YAML

    from trials.recording.footage import FootageError, read_camera_yaml
    from trials.recording.rosbag_read import BagError, camera_from_info

    zeros = "data: [0.0, 0.0, 0.0, 0.0, 0.0]"
    fisheye = CAMERA_YAML.replace("distortion_model: plumb_bob", "distortion_model: equidistant")
    good = tmp_path / "fisheye.yaml"
    good.write_text(fisheye.replace(f"cols: 5, {zeros}", "cols: 4, data: [0.02, 0.005, 0, 0]"))
    cam = read_camera_yaml(good)
    assert cam.distortion_model == "equidistant" and cam.distortion == (0.02, 0.005, 0.0, 0.0)
    bad = tmp_path / "five.yaml"
    bad.write_text(fisheye.replace(zeros, "data: [0.02, 0.005, 0, 0, 0.1]"))
    with pytest.raises(FootageError, match="equidistant takes 4 coefficients, got 5"):
        read_camera_yaml(bad)
    info = NS(k=[160.0, 0, 159.5, 0, 160.0, 119.5, 0, 0, 1], width=320, height=240,
              distortion_model="equidistant", d=[0.02, 0.005, 0.0, 0.0],
              header=NS(frame_id="cam"))
    assert camera_from_info(info, "x", 30.0).distortion_model == "equidistant"
    info.d = [0.02, 0.005, 0.0, 0.0, 0.1]
    with pytest.raises(BagError, match="x: equidistant takes 4 distortion coefficients, got 5"):
        camera_from_info(info, "x", 30.0)
    info.distortion_model, info.d = "kannala_brandt8", [0.1] * 8
    with pytest.raises(BagError, match="'kannala_brandt8' is not supported"):
        camera_from_info(info, "x", 30.0)
