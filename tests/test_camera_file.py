"""A camera file as trial settings (trials.sim.camera_file.camera_file_settings), field by
field against the file: its size, focal lengths and principal point, the field of view they
give, and its mount's offset, pitch, yaw offset and roll. tests/test_trial_camera_knobs.py
renders a trial with one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.camera_yaml import field_camera_yaml
from trials.recording.footage import FootageError
from trials.sim.camera_file import camera_file_settings
from trials.sim.config import TrialConfig

CAMERA_YAML = field_camera_yaml((0.25, 0.01, 0.2), 5.0, yaw_offset_deg=3.0, roll_deg=-2.0)


@pytest.fixture
def camera_file(tmp_path: Path) -> Path:
    path = tmp_path / "cam.yaml"
    path.write_text(CAMERA_YAML)
    return path


def test_the_settings_are_the_files_camera(camera_file: Path) -> None:
    settings = camera_file_settings(camera_file)
    assert (settings["width"], settings["height"]) == (96, 64)
    k = settings["camera_intrinsics"]
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (96, 64, 80.0, 70.0, 50.5, 30.0)
    # the horizontal field of view of a 96 px wide image at fx = 80 px: 2 atan(48 / 80)
    assert settings["hfov_deg"] == pytest.approx(math.degrees(2 * math.atan(48 / 80)))
    mount = settings["camera_mount"]
    assert mount.kind == "forward"
    assert tuple(mount.offset_m) == (0.25, 0.01, 0.2)
    assert (mount.pitch_deg, mount.yaw_offset_deg, mount.roll_deg) == (5.0, 3.0, -2.0)


def test_a_trial_given_the_settings_has_the_files_camera(camera_file: Path) -> None:
    """The settings make a valid TrialConfig whose cameras are the file's, as perception is
    told them and as they are rendered (no calibration error)."""
    settings = camera_file_settings(camera_file)
    config = TrialConfig(**settings)
    assert config.intrinsics() == config.rendered_intrinsics() == settings["camera_intrinsics"]
    assert config.calibrated_mount() == config.mounted() == settings["camera_mount"]
    assert config.mounted().yaw_deg == pytest.approx(3.0)  # 3 deg left of straight ahead


def test_a_side_camera_is_refused_naming_the_file(camera_file: Path) -> None:
    camera_file.write_text(CAMERA_YAML + "mount: left\n")
    with pytest.raises(FootageError) as info:
        camera_file_settings(camera_file)
    text = str(info.value)
    assert text.startswith(f"{camera_file}: ") and "'left'" in text, text
    assert "forward cameras only" in text, text
