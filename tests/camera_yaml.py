"""A small field camera's file (a ROS camera_info YAML with loomlab's mount fields), shared by
tests/test_camera_file.py and tests/test_trial_camera_knobs.py."""

from __future__ import annotations

FIELD_CAMERA_INTRINSICS = """\
image_width: 96
image_height: 64
camera_name: field_cam
camera_matrix: {rows: 3, cols: 3, data: [80.0, 0, 50.5, 0, 70.0, 30.0, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.1, 0, 0, 0, 0]}
"""


def field_camera_yaml(offset_m: tuple[float, float, float] = (0.25, 0.0, 0.2),
                      pitch_deg: float = 5.0, **mount: float | str) -> str:
    """The file's text: 96x64 px, fx 80, fy 70, principal point (50.5, 30), on a mount at
    ``offset_m`` pitched ``pitch_deg``, with any further mount fields (``yaw_offset_deg=3``)."""
    lines = [f"offset_m: [{', '.join(repr(float(v)) for v in offset_m)}]",
             f"pitch_deg: {pitch_deg!r}", *(f"{k}: {v}" for k, v in mount.items())]
    return FIELD_CAMERA_INTRINSICS + "\n".join(lines) + "\n"
