"""A simulated camera from a ROS ``camera_info``-style YAML, the format replay reads for real
footage (:func:`trials.recording.footage.read_camera_yaml`), so a trial renders what the
user's real camera sees: its size, focal lengths, principal point and forward mount (with its
pitch, yaw offset and roll).

The renderer draws an ideal pinhole image; distortion coefficients in the file are ignored,
which matches real footage after replay has undistorted it with the same camera matrix.
"""

from __future__ import annotations

import os
from typing import Any

from robots.camera_model import CameraIntrinsics, CameraMount
from trials.recording.footage import FootageError, read_camera_yaml


def camera_file_settings(path: str | os.PathLike) -> dict[str, Any]:
    """The :class:`~trials.sim.config.TrialConfig` fields a camera file sets: ``width``,
    ``height``, ``hfov_deg``, ``camera_intrinsics`` and ``camera_mount``.

    Raises:
        FootageError: the file's name and the bad key (also for a side-looking mount, which
            the corridor trial does not support).
        FileNotFoundError: no such file.
    """
    info = read_camera_yaml(path).info
    if info.mount != "forward":
        raise FootageError(f"{path}: mount {info.mount!r}: simulated trials support forward "
                           f"cameras only")
    intr = CameraIntrinsics(info.width, info.height, info.fx, info.fy, info.cx, info.cy)
    return {"width": info.width, "height": info.height, "hfov_deg": intr.hfov_deg,
            "camera_intrinsics": intr,
            "camera_mount": CameraMount("forward", tuple(info.offset_m), info.pitch_deg,
                                        info.yaw_deg, info.roll_deg)}
