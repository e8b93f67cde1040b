"""Removing a real camera's lens distortion before the estimator, which assumes a pinhole.

:class:`Undistorter` maps each frame of a :class:`~trials.recording.footage.CameraFile` onto the
pinhole image with the same camera matrix ``K`` (so the estimator's intrinsics stay those of
the calibration). The maps are computed once per camera, and each frame is one
``cv2.remap`` (bilinear): for ``plumb_bob`` and ``rational_polynomial`` with
``cv2.initUndistortRectifyMap``, which gives the pixels ``cv2.undistort`` gives, for the
fisheye ``equidistant`` model (ROS's name for OpenCV's ``cv2.fisheye``, 4 coefficients) with
``cv2.fisheye.initUndistortRectifyMap``. Pixels that see nothing of the lens's image are black.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

#: the models undistorted here, with the coefficient counts each takes (OpenCV reads 4, 5, 8,
#: 12 or 14 for its standard model; ROS writes 5 for plumb_bob and 8 for rational_polynomial;
#: the fisheye model takes k1..k4)
DISTORTION_COUNTS = {"plumb_bob": (4, 5), "rational_polynomial": (8, 12, 14),
                     "equidistant": (4,)}


class Undistorter:
    """Frames of ``cam`` (a :class:`~trials.recording.footage.CameraFile`) to its pinhole
    image: ``undistort(rgb)``; the identity when the camera has no distortion."""

    def __init__(self, cam: Any) -> None:
        self.model = str(cam.distortion_model or "plumb_bob")
        self.active = bool(cam.distorted)
        self._maps: tuple[np.ndarray, np.ndarray] | None = None
        if not self.active:
            return
        if self.model not in DISTORTION_COUNTS:
            raise ValueError(f"distortion model {self.model!r} is not one of "
                             f"{', '.join(DISTORTION_COUNTS)}")
        k = np.asarray(cam.camera_matrix, float)
        d = np.asarray(cam.distortion, float)
        size = (int(cam.info.width), int(cam.info.height))
        if self.model == "equidistant":
            self._maps = cv2.fisheye.initUndistortRectifyMap(k, d[:4].reshape(4, 1), np.eye(3),
                                                             k, size, cv2.CV_16SC2)
        else:
            self._maps = cv2.initUndistortRectifyMap(k, d, None, k, size, cv2.CV_16SC2)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        if self._maps is None:
            return rgb
        return cv2.remap(rgb, self._maps[0], self._maps[1], cv2.INTER_LINEAR)
