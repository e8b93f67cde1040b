"""Real footage replayed at a lower resolution: each N x N block of pixels averaged into one.

The estimator's settings (the Lucas-Kanade window, the detector's grid and thresholds) are
those of the 320x240 cameras it is tested with; a VGA or HD camera's frames replayed through it
as they are meet windows a fraction of the size they were tuned for, and detection costs more
with more pixels (the measured figures are in docs/recording.md: in HD a replay downscaled by 2
or 4 runs 1.4-1.5 times faster and measures more landmarks; at VGA it changes little).
``replay --video/--bag --downscale N`` averages the
undistorted frames over ``N x N`` blocks (``cv2.resize`` with ``INTER_AREA``, exact block means
for a whole factor; a remainder of fewer than ``N`` columns or rows at the right or bottom is
cut), and the estimator is given the camera of the smaller image: ``fx / N``, ``fy / N`` and,
as the block ``[N i, N i + N - 1]`` has its centre at ``N i + (N - 1) / 2``, the principal
point ``c' = (c + 0.5) / N - 0.5`` (docs/recording.md; OpenCV's pixel-centre convention).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from trials.recording.footage import CameraFile

#: the largest factor, and the smallest side of a downscaled image (px)
MAX_DOWNSCALE = 8
MIN_SIDE_PX = 16


def check_downscale(n: object, width: int, height: int, where: str) -> int:
    """``n`` as a factor for ``width`` x ``height`` frames; ValueError naming ``where``."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_DOWNSCALE:
        raise ValueError(f"{where}: downscale must be a whole number from 1 to "
                         f"{MAX_DOWNSCALE}, got {n!r}")
    if width // n < MIN_SIDE_PX or height // n < MIN_SIDE_PX:
        raise ValueError(f"{where}: downscale {n} makes the {width}x{height} frames "
                         f"{width // n}x{height // n}, smaller than {MIN_SIDE_PX} px a side")
    return n


def downscaled_camera(cam: CameraFile, n: int) -> CameraFile:
    """The pinhole camera of ``cam``'s undistorted frames averaged over ``n x n`` blocks (the
    mount, rate and name unchanged; no distortion left)."""
    i = cam.info
    info = replace(i, width=i.width // n, height=i.height // n, fx=i.fx / n, fy=i.fy / n,
                   cx=(i.cx + 0.5) / n - 0.5, cy=(i.cy + 0.5) / n - 0.5)
    return CameraFile(info, cam.name, "", ())


def average_blocks(image: np.ndarray, n: int) -> np.ndarray:
    """``image`` (H, W[, C], uint8) averaged over ``n x n`` blocks: (H // n, W // n[, C])."""
    h, w = image.shape[0] // n, image.shape[1] // n
    return cv2.resize(image[:h * n, :w * n], (w, h), interpolation=cv2.INTER_AREA)
