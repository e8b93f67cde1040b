"""The camera noise model and a camera file as trial settings: each reaches the frames the
trial renders, measured against a run without it (truth perception, so the path does not
depend on the images)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from tests.camera_yaml import field_camera_yaml
from trials.cli.main import main
from trials.sim.camera_file import camera_file_settings
from trials.sim.trial import Trial, TrialConfig, TrialConfigError

BASE = TrialConfig(perception="truth", timeout_s=0.5, render_frames=True, width=64, height=48,
                   pixel_std=0.0, entry_noise=False)


class Frames:
    def __init__(self) -> None:
        self.meta, self.rgb = None, []

    def start(self, meta) -> None:
        self.meta = meta

    def vehicle(self, sample) -> None:
        pass

    def frame(self, sample) -> None:
        self.rgb.append(sample.rgb.astype(float))

    def switch(self, event) -> None:
        pass

    def close(self, summary) -> None:
        pass


def _frames(config: TrialConfig) -> Frames:
    sink = Frames()
    Trial(config, sinks=[sink]).run()
    return sink


@pytest.fixture(scope="module")
def clean() -> Frames:
    return _frames(BASE)


def test_latency_frames_delay_the_images_by_that_many_ticks(clean) -> None:
    late = _frames(replace(BASE, latency_frames=2)).rgb
    assert len(late) == len(clean.rgb) > 10
    assert all(np.array_equal(late[k], clean.rgb[k - 2]) for k in range(2, len(late)))
    assert not np.array_equal(clean.rgb[-1], clean.rgb[-3])  # the rover moved


def test_pixel_noise_and_brightness_jitter_have_their_configured_spread(clean) -> None:
    noisy = _frames(replace(BASE, pixel_std=6.0)).rgb
    diff = np.concatenate([(n - c)[(c > 20) & (c < 235)]
                           for n, c in zip(noisy, clean.rgb, strict=True)])
    assert np.std(diff) == pytest.approx(6.0, rel=0.05)  # rounding adds 1/12 grey level²
    jitter = _frames(replace(BASE, brightness_jitter=0.1)).rgb
    gains = [j[(c > 20) & (c < 180)].mean() / c[(c > 20) & (c < 180)].mean()
             for j, c in zip(jitter, clean.rgb, strict=True)]  # pixels that do not clip
    assert 0.05 < np.std(gains) < 0.15  # one gain per frame, std 0.1
    assert abs(np.mean(gains) - 1.0) < 3 * 0.1 / np.sqrt(len(gains))


CAMERA_YAML = field_camera_yaml()


def test_a_camera_file_sets_the_simulated_camera(tmp_path) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(CAMERA_YAML)
    sink = _frames(replace(BASE, **camera_file_settings(path)))
    info = sink.meta.cameras["follower"]
    assert (info.width, info.height, info.fx, info.fy, info.cx, info.cy) == (
        96, 64, 80.0, 70.0, 50.5, 30.0)
    assert (tuple(info.offset_m), info.pitch_deg) == ((0.25, 0.0, 0.2), 5.0)
    assert sink.rgb[0].shape == (64, 96, 3)
    with pytest.raises(TrialConfigError, match="96x64 but width x height is 320x240"):
        replace(BASE, **{**camera_file_settings(path), "width": 320, "height": 240})
    path.write_text(CAMERA_YAML + "mount: left\n")
    with pytest.raises(ValueError, match="forward cameras only"):
        camera_file_settings(path)


def test_run_takes_the_camera_options(tmp_path) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(CAMERA_YAML)
    out = tmp_path / "run"
    assert main(["run", "--perception", "truth", "--duration", "0.2", "--no-video",
                 "--latency-frames", "3", "--brightness-jitter", "0.05", "--camera-file",
                 str(path), "--out", str(out)]) == 0
    config = json.loads((out / "results.json").read_text())["config"]
    assert (config["latency_frames"], config["brightness_jitter"]) == (3, 0.05)
    assert config["camera_intrinsics"]["fy"] == 70.0 and config["width"] == 96
