"""Frame -> percept: keypoints (FREAK), Lucas-Kanade tracks, derotation, per-track time-to-transit
and loom, voting, landmark and leader percepts, the pose filter that keeps the odometry
corrected by the images, frame sources and debug overlays.

``import vision`` is cheap: nothing here imports OpenCV or does image work until a class is used.
The main names are re-exported lazily::

    from vision import LoomEstimator, LeaderAppearance, ImageFolderSource, draw_overlay
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "LoomEstimator": "vision.estimator",
    "EstimatorConfig": "vision.estimator",
    "VisionFrame": "vision.estimator",
    "CameraView": "vision.view",
    "LeaderAppearance": "vision.leader",
    "TrackerConfig": "vision.tracks",
    "LoomConfig": "vision.loom",
    "TrackStatus": "vision.loom",
    "VotingConfig": "vision.voting",
    "LandmarkConfig": "vision.landmarks",
    "PoseFilter": "vision.localization",
    "PoseFilterConfig": "vision.localization",
    "PoseEstimate": "vision.localization",
    "draw_overlay": "vision.overlay",
    "FrameSource": "vision.sources",
    "SourceFrame": "vision.sources",
    "SimulatedCameraSource": "vision.sources",
    "VideoFileSource": "vision.sources",
    "ImageFolderSource": "vision.sources",
    "read_odometry_csv": "vision.sources",
    "write_odometry_csv": "vision.sources",
    "VisionError": "vision.errors",
    "VisionConfigError": "vision.errors",
    "VisionInputError": "vision.errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'vision' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
