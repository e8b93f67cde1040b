"""A camera that streams JPEG (MJPEG, as USB cameras do): each frame is what its own bytes
decode to, checked with an independent decoder (Pillow); the JPEG stage draws no random number;
the bytes travel with their frame through the latency buffer; recorders keep them unchanged;
the setting is checked at every boundary (camera, trial, command line, batch key, gym)."""

from __future__ import annotations

import base64
import io
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_helpers import fail
from PIL import Image
from rosbag_helpers import Collector
from rosbags.highlevel import AnyReader

from robots.camera import Camera, CameraConfig
from robots.camera_noise import CameraNoise, CameraNoiseError
from tests.test_camera import POSE, client  # noqa: F401 - the textured-wall scene fixture
from trials.batch.keys import SweepKeyError, apply, parse_set
from trials.recording.reader import open_recording
from trials.recording.recorder import McapRecorder
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.sim.trial import Trial, TrialConfig, TrialConfigError


def pillow_rgb(data: bytes) -> np.ndarray:
    """JPEG bytes decoded by Pillow, not by OpenCV, which the camera uses."""
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _camera(jpeg_quality: int, **noise: float) -> Camera:
    return Camera(CameraConfig(noise=CameraNoise(jpeg_quality=jpeg_quality, seed=3, **noise)))


def test_frames_are_what_the_cameras_bytes_decode_to(client: int) -> None:  # noqa: F811
    raw_cam, jpeg_cam = _camera(0, pixel_std=2.0), _camera(90, pixel_std=2.0)
    raw, jpeg = raw_cam.render(client, POSE), jpeg_cam.render(client, POSE)
    assert raw.jpeg is None
    assert jpeg.jpeg is not None and jpeg.jpeg[:2] == b"\xff\xd8"  # a JPEG stream
    assert Image.open(io.BytesIO(jpeg.jpeg)).size == (320, 240)
    other = pillow_rgb(jpeg.jpeg).astype(int)
    assert np.abs(jpeg.rgb.astype(int) - other).max() <= 1  # two decoders' rounding
    assert np.mean(jpeg.rgb != other) < 0.01
    # the compression of the same noisy image: it loses what Pillow's JPEG at quality 90
    # loses of the raw frame, and its stream is about as long
    buf = io.BytesIO()
    Image.fromarray(raw.rgb).save(buf, "JPEG", quality=90)
    err = np.abs(jpeg.rgb.astype(float) - raw.rgb).mean()
    assert err > 1.0
    assert err == pytest.approx(np.abs(pillow_rgb(buf.getvalue()) - raw.rgb.astype(float))
                                .mean(), rel=0.05)
    assert len(jpeg.jpeg) == pytest.approx(len(buf.getvalue()), rel=0.05)
    # JPEG draws nothing: both generators are where the same pixel noise left them
    assert raw_cam.rng.random() == jpeg_cam.rng.random()


def test_quality_orders_size_and_error(client: int) -> None:  # noqa: F811
    raw = _camera(0).render(client, POSE).rgb.astype(float)
    sizes, errors = [], []
    for q in (30, 70, 95):
        f = _camera(q).render(client, POSE)
        sizes.append(len(f.jpeg))
        errors.append(np.abs(f.rgb - raw).mean())
    assert sizes == sorted(sizes) and sizes[0] < sizes[-1] / 2
    assert errors == sorted(errors, reverse=True)


def test_the_bytes_travel_with_their_frame_through_latency(client: int) -> None:  # noqa: F811
    cam = Camera(CameraConfig(noise=CameraNoise(jpeg_quality=80, latency_frames=2,
                                                pixel_std=3.0)))
    frames = [cam.render(client, POSE, t=0.1 * k) for k in range(5)]
    assert [f.index for f in frames] == [0, 0, 0, 1, 2]
    for f in frames:
        assert np.abs(f.rgb.astype(int) - pillow_rgb(f.jpeg)).max() <= 1
    assert frames[3].jpeg != frames[4].jpeg


@pytest.mark.parametrize("bad", [-1, 101, 2.5, True, "90"])
def test_bad_quality_is_refused_naming_it(bad: object) -> None:
    with pytest.raises(CameraNoiseError, match="jpeg_quality must be an integer >= 0 and <= 100"):
        CameraNoise(jpeg_quality=bad)  # type: ignore[arg-type]
    with pytest.raises(TrialConfigError, match="camera noise: jpeg_quality"):
        TrialConfig(jpeg_quality=bad)  # type: ignore[arg-type]


def test_enabled_counts_the_jpeg_stage() -> None:
    assert not CameraNoise().enabled
    assert CameraNoise(jpeg_quality=1).enabled


def test_run_option_batch_key_and_gym_setting(tmp_path: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert main_run(["--camera-jpeg", "75", "--out", str(out)]) == 0
    assert json.loads((out / "results.json").read_text())["config"]["jpeg_quality"] == 75
    fail(capsys, ["run", "--camera-jpeg", "101", "--no-video", "--out", str(tmp_path / "b")],
         "jpeg_quality", "101")
    assert not (tmp_path / "b" / "results.json").exists()
    key, values = parse_set("camera.jpeg_quality=0,80")
    assert [apply(TrialConfig(), {key: v}).jpeg_quality for v in values] == [0, 80]
    with pytest.raises(SweepKeyError, match="jpeg_quality"):
        apply(TrialConfig(), {key: 200})

    from trials.gym.settings import env_settings

    _, config, _ = env_settings(camera_noise={"jpeg_quality": 60, "pixel_std": 1.0})
    assert config.jpeg_quality == 60 and config.pixel_std == 1.0


def main_run(extra: list[str]) -> int:
    from trials.cli.main import main

    return main(["run", "--perception", "truth", "--duration", "0.2", "--no-video", *extra])


# -- recorders keep the camera's bytes --------------------------------------------------------

BASE = TrialConfig(perception="truth", timeout_s=0.3, render_frames=True, width=64, height=48,
                   entry_noise=False, jpeg_quality=85)


def test_recorders_keep_the_cameras_jpeg_bytes(tmp_path: Path) -> None:
    sink = Collector()
    mcap_jpeg, mcap_png = tmp_path / "j.mcap", tmp_path / "p.mcap"
    Trial(BASE, sinks=[sink, McapRecorder(mcap_jpeg, frame_format="jpeg", jpeg_quality=20),
                       McapRecorder(mcap_png, frame_format="png"),
                       Ros2BagRecorder(tmp_path / "bag", frame_format="jpeg",
                                       jpeg_quality=20)]).run()
    samples = sink.run.frames
    assert len(samples) > 5 and all(s.jpeg is not None for s in samples)
    for s in samples:  # the frame is the camera's bytes decoded
        assert np.array_equal(s.rgb, cv2.cvtColor(cv2.imdecode(
            np.frombuffer(s.jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))
    stored = frames_of(mcap_jpeg)
    assert stored == [s.jpeg for s in samples]  # unchanged: not re-encoded at quality 20
    pngs = frames_of(mcap_png)
    assert [p[:4] for p in pngs] == [b"\x89PNG"] * len(samples)
    assert all(np.array_equal(s.rgb, pillow_rgb(p)) for s, p in zip(samples, pngs, strict=True))
    with AnyReader([tmp_path / "bag"]) as reader:
        cons = [c for c in reader.connections if c.msgtype.endswith("CompressedImage")]
        data = [bytes(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=cons)]
    assert data == [s.jpeg for s in samples]


def frames_of(path: Path) -> list[bytes]:
    """The follower's camera frames of a recording, as stored."""
    return [base64.b64decode(m.data["data"])
            for m in open_recording(path).messages(["/follower/camera/image"])]


def test_a_raw_camera_is_encoded_at_the_recorders_quality(tmp_path: Path) -> None:
    sink = Collector()
    path = tmp_path / "j.mcap"
    Trial(replace(BASE, jpeg_quality=0),
          sinks=[sink, McapRecorder(path, frame_format="jpeg", jpeg_quality=20)]).run()
    stored = frames_of(path)
    assert all(s.jpeg is None for s in sink.run.frames)
    for s, data in zip(sink.run.frames, stored, strict=True):
        ok, ours = cv2.imencode(".jpg", cv2.cvtColor(s.rgb, cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, 20])
        assert ok and data == ours.tobytes()


def test_a_jpeg_cameras_jpeg_recording_replays_identically(tmp_path: Path) -> None:
    """A vision trial with a JPEG camera recorded with JPEG frames: the replay decodes the
    camera's bytes and reproduces the percepts and commands; the same trial with a raw camera
    and JPEG frames (compressed by the recorder) does not (the ablation)."""
    from trials.recording.replay import replay_recording

    config = TrialConfig(timeout_s=1.5, jpeg_quality=90)
    reports = {}
    for name, c in (("camera", config), ("recorder", replace(config, jpeg_quality=0))):
        path = tmp_path / f"{name}.mcap"
        result = Trial(c, sinks=[McapRecorder(path, frame_format="jpeg")]).run()
        reports[name] = replay_recording(path).reports["follower"]
        assert reports[name].frames == len(result.percepts) > 40
    assert reports["camera"].identical, reports["camera"].table()
    assert reports["camera"].max_abs_percept <= 1e-9
    assert not reports["recorder"].identical
