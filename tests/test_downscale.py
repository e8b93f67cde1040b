"""Real footage replayed at a lower resolution (trials.recording.downscale, replay --downscale).

The block averages are checked against NumPy's, the smaller camera against the centroid of a
blob drawn at a known sub-pixel place in the full image, and the whole path against a VGA
trial's exact time-to-transit: its bag replayed at half the size measures the landmarks as
well as the trial measured them at full size.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from rosbag_helpers import Collector, ns_of, write_run

from trials.cli.main import main
from trials.recording.downscale import average_blocks, downscaled_camera
from trials.recording.footage import CameraFile
from trials.recording.rosbag_replay import replay_bag
from trials.sim.stream import CameraInfo
from trials.sim.trial import Trial, TrialConfig


@pytest.mark.parametrize(("n", "shape"), [(2, (480, 640, 3)), (3, (241, 322)), (4, (64, 96, 3))])
def test_blocks_are_averaged(n: int, shape: tuple[int, ...]) -> None:
    img = np.random.default_rng(n).integers(0, 256, shape).astype(np.uint8)
    got = average_blocks(img, n)
    h, w = shape[0] // n, shape[1] // n
    ref = img[:h * n, :w * n].reshape(h, n, w, n, *shape[2:]).astype(float).mean(axis=(1, 3))
    assert got.shape == ref.shape and got.dtype == np.uint8
    assert np.abs(got - ref).max() <= 0.5  # rounded to the nearest grey level


@pytest.mark.parametrize("n", [2, 3, 4])
def test_the_smaller_camera_sees_where_the_larger_one_did(n: int) -> None:
    """A Gaussian blob centred where the full camera projects a point: in the downscaled
    image its intensity centroid is where the downscaled camera projects the same point."""
    info = CameraInfo(640, 480, 520.0, 515.0, 318.3, 241.7)
    small = downscaled_camera(CameraFile(info, "cam", "plumb_bob", (0.1, 0.0, 0.0, 0.0, 0.0)),
                              n).info
    assert (small.width, small.height) == (640 // n, 480 // n)
    point = np.array([0.31, -0.12, 1.0])  # camera frame, z ahead
    u, v = info.fx * point[0] + info.cx, info.fy * point[1] + info.cy
    yy, xx = np.mgrid[0:480, 0:640].astype(float)
    blob = 250.0 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 6.0 ** 2))
    img = average_blocks(np.round(blob).astype(np.uint8), n).astype(float)
    ys, xs = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    centroid = ((img * xs).sum() / img.sum(), (img * ys).sum() / img.sum())
    expected = (small.fx * point[0] + small.cx, small.fy * point[1] + small.cy)
    assert centroid == pytest.approx(expected, abs=0.02)


def _exact(result, frames) -> list[dict[str, float]]:
    by_ns = {ns_of(q.t): q for q in result.truth_percepts}
    return [{k: lm.time_to_transit for k, lm in by_ns[ns_of(f.t)].landmarks.items()
             if 0.3 < lm.time_to_transit < 5.0} for f in frames]


def _tau_error(percepts, exact) -> tuple[float, int]:
    errs = [abs(lm.time_to_transit - q[k]) / q[k] for p, q in zip(percepts, exact, strict=True)
            for k, lm in p.landmarks.items() if lm.valid and lm.support > 0 and k in q]
    return float(np.median(errs)), len(errs)


def test_a_vga_bag_replayed_at_half_size_measures_as_the_trial(tmp_path: Path) -> None:
    collector = Collector()
    result = Trial(TrialConfig(timeout_s=3.0, width=640, height=480, render_frames=True),
                   sinks=[collector]).run()
    run = collector.run
    bag = write_run("mcap", tmp_path / "vga", run, "png")
    exact = _exact(result, run.frames)
    trial_err, trial_n = _tau_error([f.percept for f in run.frames], exact)
    res = replay_bag(bag, tmp_path / "half.mcap", world="bamberger-corridor", downscale=2,
                     frame_format="png")
    half_err, half_n = _tau_error(res.percepts, exact)
    # as accurate as the trial at full size, and about as many landmarks measured
    assert half_n > 0.7 * trial_n, (half_n, trial_n)
    assert half_err < max(1.5 * trial_err, 0.06), (half_err, trial_err)
    # the recording (PNG frames) holds the smaller frames and camera, and replays to itself
    assert main(["replay", str(tmp_path / "half.mcap"), "--check"]) == 0
    from trials.recording.reader import open_recording

    rec = open_recording(tmp_path / "half.mcap")
    cam = rec.require_meta()["cameras"]["rover"]
    assert (cam["width"], cam["height"]) == (320, 240)
    assert cam["cx"] == pytest.approx((run.meta.cameras["follower"].cx + 0.5) / 2 - 0.5)


def test_bad_factors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for n, why in (("0", "--downscale must be from 1 to 8, got 0"),
                   ("9", "--downscale must be from 1 to 8, got 9")):
        with pytest.raises(SystemExit) as exc:
            main(["replay", "--bag", str(tmp_path / "none"), "--out", str(tmp_path / "p.csv"),
                  "--downscale", n])
        assert exc.value.code == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, err
    with pytest.raises(SystemExit):
        main(["replay", str(tmp_path / "rec.mcap"), "--downscale", "2"])
    assert "--downscale applies to --video and --bag only" in capsys.readouterr().err
    from trials.recording.downscale import check_downscale

    with pytest.raises(ValueError, match="makes the 64x48 frames 8x6"):
        check_downscale(8, 64, 48, "cam")
    # the limits themselves are allowed: a factor of 8, and sides of 16 px after it
    assert check_downscale(8, 128, 131, "cam") == 8 and check_downscale(2, 33, 32, "cam") == 2
    with pytest.raises(ValueError, match="makes the 31x64 frames 15x32, smaller than 16 px"):
        check_downscale(2, 31, 64, "cam")
    assert dataclasses.is_dataclass(CameraInfo)
