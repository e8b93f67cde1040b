"""Calibration errors of the camera: its mount (TrialConfig.mount_*_error_deg, run
--mount-error, batch camera.*_error_deg) and its intrinsics (focal_error_frac,
principal_*_error_px, run --focal-error / --principal-error). The images are rendered with the
camera as it is, and perception, the recordings and their /tf_static are told the calibration,
as on a robot whose camera was knocked off it or calibrated badly.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robots.camera_model import CameraIntrinsics, CameraMount
from trials.batch.keys import SweepKeyError, apply, parse_set
from trials.cli.main import main
from trials.recording.reader import open_recording
from trials.recording.recorder import McapRecorder
from trials.recording.replay import replay_recording
from trials.sim.config import TrialConfigError
from trials.sim.perception import VisionPerceiver
from trials.sim.stream import TrialSink
from trials.sim.trial import Trial, TrialConfig

SECONDS = 3.0


class _Frames(TrialSink):
    """The subject's camera frames and their percepts."""

    def __init__(self) -> None:
        self.rgb: list[np.ndarray] = []
        self.percepts: list = []
        self.meta = None

    def start(self, meta) -> None:
        self.meta = meta

    def frame(self, sample) -> None:
        self.rgb.append(np.array(sample.rgb))
        self.percepts.append(sample.percept)


def _run(config: TrialConfig) -> tuple[_Frames, object]:
    sink = _Frames()
    result = Trial(config, sinks=[sink]).run()
    return sink, result


def test_the_mount_as_mounted_and_as_told() -> None:
    c = TrialConfig(mount_yaw_error_deg=3.0, mount_pitch_error_deg=-1.5, mount_roll_error_deg=2.0)
    told, real = c.calibrated_mount(), c.mounted()
    assert (told.yaw_offset_deg, told.pitch_deg, told.roll_deg) == (0.0, 0.0, 0.0)
    assert (real.yaw_offset_deg, real.pitch_deg, real.roll_deg) == (3.0, -1.5, 2.0)
    assert TrialConfig().mounted() is TrialConfig().calibrated_mount()
    base = CameraMount("forward", (0.2, 0.0, 0.15), 4.0, yaw_offset_deg=40.0)
    with pytest.raises(TrialConfigError, match="yaw_offset_deg must be in"):
        TrialConfig(camera_mount=base, mount_yaw_error_deg=6.0)
    with pytest.raises(TrialConfigError, match="mount_roll_error_deg"):
        TrialConfig(mount_roll_error_deg=float("nan"))


def test_an_error_renders_turned_and_tells_perception_square() -> None:
    turned = CameraMount("forward", (0.20, 0.0, 0.15), 0.0, yaw_offset_deg=8.0)
    err, _ = _run(TrialConfig(seed=2, timeout_s=SECONDS, render_frames=True,
                              mount_yaw_error_deg=8.0))
    known, _ = _run(TrialConfig(seed=2, timeout_s=SECONDS, render_frames=True,
                                camera_mount=turned))

    def told_square(ctx):  # the turned camera, its perceiver told the default mount
        return VisionPerceiver.build(ctx.camera.intrinsics, CameraMount.forward(),
                                     dict(ctx.landmarks), ctx.leader_spec)

    square, _ = _run(TrialConfig(seed=2, timeout_s=SECONDS, render_frames=True,
                                 camera_mount=turned, perception=told_square))
    # the same images at the start (the paths part once the percepts differ) ...
    assert np.array_equal(err.rgb[0], known.rgb[0])
    # ... the percepts of a perceiver told the square mount, and the square mount recorded
    assert err.percepts == square.percepts and err.percepts != known.percepts
    assert err.meta.cameras["follower"].yaw_deg == 0.0
    assert known.meta.cameras["follower"].yaw_deg == 8.0


def test_a_recording_of_a_mount_error_replays_to_itself(tmp_path: Path) -> None:
    path = tmp_path / "err.mcap"
    Trial(TrialConfig(seed=1, timeout_s=1.5, mount_yaw_error_deg=5.0,
                      mount_roll_error_deg=-3.0), sinks=[McapRecorder(path)]).run()
    meta = open_recording(path).require_meta()
    assert meta["cameras"]["follower"]["yaw_deg"] == 0.0
    assert "roll_deg" not in meta["cameras"]["follower"]
    assert meta["settings"]["mount_yaw_error_deg"] == 5.0
    assert replay_recording(path).identical


def test_run_and_batch_take_the_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert main(["run", "--perception", "truth", "--duration", "0.2", "--no-video",
                 "--mount-error", "2,-1,0.5", "--out", str(out)]) == 0
    config = json.loads((out / "results.json").read_text())["config"]
    assert (config["mount_yaw_error_deg"], config["mount_pitch_error_deg"],
            config["mount_roll_error_deg"]) == (2.0, -1.0, 0.5)
    with pytest.raises(SystemExit) as exc:
        main(["run", "--mount-error", "2,1", "--out", str(tmp_path / "bad")])
    assert exc.value.code == 2
    assert "three finite numbers YAW,PITCH,ROLL" in capsys.readouterr().err
    key, values = parse_set("camera.yaw_error_deg=0,4")
    assert apply(TrialConfig(), {key: values[1]}).mounted().yaw_offset_deg == 4.0
    with pytest.raises(SweepKeyError, match="yaw_offset_deg must be in"):
        apply(TrialConfig(), {"camera.yaw_error_deg": 60.0})


def test_the_intrinsics_as_they_are_and_as_told() -> None:
    c = TrialConfig(focal_error_frac=0.05, principal_x_error_px=6.0, principal_y_error_px=-3.0)
    told, real = c.intrinsics(), c.rendered_intrinsics()
    assert (real.fx, real.fy) == pytest.approx((1.05 * told.fx, 1.05 * told.fy))
    assert (real.cx - told.cx, real.cy - told.cy) == pytest.approx((6.0, -3.0))
    assert TrialConfig().rendered_intrinsics() == TrialConfig().intrinsics()
    with pytest.raises(TrialConfigError, match="focal_error_frac"):
        TrialConfig(focal_error_frac=-0.6)
    with pytest.raises(TrialConfigError, match="within a quarter of the image"):
        TrialConfig(principal_x_error_px=100.0)


def test_an_intrinsics_error_renders_the_true_camera_and_tells_the_calibration() -> None:
    c = TrialConfig(seed=3, timeout_s=SECONDS, render_frames=True, focal_error_frac=0.08,
                    principal_x_error_px=10.0)
    err, _ = _run(c)
    true_k = c.rendered_intrinsics()
    known, _ = _run(TrialConfig(seed=3, timeout_s=SECONDS, render_frames=True,
                                camera_intrinsics=true_k))

    def told_calibration(ctx):  # the true camera, its perceiver told the calibration
        return VisionPerceiver.build(c.intrinsics(), ctx.camera.mount, dict(ctx.landmarks),
                                     ctx.leader_spec)

    told, _ = _run(TrialConfig(seed=3, timeout_s=SECONDS, render_frames=True,
                               camera_intrinsics=true_k, perception=told_calibration))
    assert np.array_equal(err.rgb[0], known.rgb[0])
    assert err.percepts == told.percepts and err.percepts != known.percepts
    cam = err.meta.cameras["follower"]
    assert (cam.fx, cam.cx) == (c.intrinsics().fx, c.intrinsics().cx)
    assert isinstance(true_k, CameraIntrinsics)


def test_run_takes_the_intrinsics_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert main(["run", "--perception", "truth", "--duration", "0.2", "--no-video",
                 "--focal-error", "0.03", "--principal-error", "2,-1", "--out", str(out)]) == 0
    config = json.loads((out / "results.json").read_text())["config"]
    assert (config["focal_error_frac"], config["principal_x_error_px"],
            config["principal_y_error_px"]) == (0.03, 2.0, -1.0)
    with pytest.raises(SystemExit) as exc:
        main(["run", "--principal-error", "2", "--out", str(tmp_path / "bad")])
    assert exc.value.code == 2
    assert "two numbers DX,DY" in capsys.readouterr().err
    key, values = parse_set("camera.focal_error_frac=0,0.05")
    assert apply(TrialConfig(), {key: values[1]}).rendered_intrinsics().fx == pytest.approx(
        1.05 * TrialConfig().intrinsics().fx)
