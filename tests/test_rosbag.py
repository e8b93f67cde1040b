"""ROS interop: bags written with rosbags from a simulated run replay to the trial's percepts;
bags that loomlab writes read back with rosbags' own reader; bad bags fail in one line.

The trial runs its camera (and control) at 40 Hz: the period, 25 ms, is a whole number of
nanoseconds, so the bag's header stamps carry the trial's times without rounding and a raw
replay can be compared to the bit (at 30 Hz the stamps are rounded to 1 ns, which changes
time-to-transit in the 7th digit; see docs/recording.md).
"""

from __future__ import annotations

import base64
import csv
import dataclasses
import json
import math
import shutil
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbag_helpers import (
    CAMERA_HZ,
    JPEG_ERROR_MARGIN,
    KINDS,
    SECONDS,
    WORLD,
    BagOut,
    Run,
    assert_exact,
    assert_replayed,
    bag_path,
    distort,
    errors_in_window,
    measured,
    mosaic,
    ns_of,
    tau_differences,
    write_run,
    yuv422,
)
from rosbags.highlevel import AnyReader

from contract.percept import REGION_NAMES, percept_to_dict
from trials.cli.main import main
from trials.recording.messages import to_jsonable
from trials.recording.ros2_messages import topics_of
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.recording.rosbag_info import describe_bag
from trials.recording.rosbag_read import BagError, is_ros_bag
from trials.recording.rosbag_replay import replay_bag


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("images", ["rgb8", "png", "jpeg"])
def test_bag_replays_to_the_trial_percepts(sim, tmp_path: Path, kind: str, images: str) -> None:
    run, _ = sim
    bag = write_run(kind, bag_path(kind, tmp_path, "run"), run, images)
    res = replay_bag(bag, tmp_path / "percepts.csv", world=WORLD)
    assert_replayed(run, res, images)
    rows = (tmp_path / "percepts.csv").read_text().splitlines()
    assert rows[0].startswith("t,frame,speed,yaw_rate,kind,id")
    assert not (tmp_path / "percepts.csv.partial").exists()
    # the region bands' columns: each frame's five bands, as the replay measured them (and
    # so, for raw and PNG frames, as the trial did: assert_replayed)
    with open(tmp_path / "percepts.csv", newline="") as fh:
        first_row = {float(r["t"]): r for r in reversed(list(csv.DictReader(fh)))}
    assert len(first_row) == len(res.percepts) == len(run.frames)
    for p in res.percepts:
        row = first_row[p.t]
        assert set(p.regions) == set(REGION_NAMES)
        for name, band in p.regions.items():
            assert float(row[f"region.{name}.tau_s"]) == band.time_to_transit
            assert row[f"region.{name}.valid"] == str(int(band.valid))
    assert any(band.valid for p in res.percepts for band in p.regions.values())


@pytest.mark.parametrize("images", ["bgr8", "8UC3", "mono8"])
def test_other_encodings_replay_exactly(sim, tmp_path: Path, images: str) -> None:
    """bgr8 and 8UC3 carry the same pixels; mono8 the grey image the estimator makes itself."""
    run, _ = sim
    bag = write_run("mcap", tmp_path / "run", run, images)
    assert_exact(run, replay_bag(bag, tmp_path / "p.csv", world=WORLD).percepts)


@pytest.mark.parametrize("images", ["bayer_rggb8", "yuv422", "yuv422_yuy2"])
def test_sensor_encodings_replay_as_accurately(sim, tmp_path: Path, images: str) -> None:
    """A colour sensor's Bayer mosaic (demosaiced) and YUV 4:2:2 (chroma halved) lose pixel
    detail as JPEG does: most landmarks measured by both, and where the controller acts the
    replay's error against the exact tau at most JPEG_ERROR_MARGIN above the trial's (the
    2 s run: 0.058 for the mosaic, 0.044 for YUV, 0.069 for the trial)."""
    run, _ = sim
    bag = write_run("mcap", tmp_path / "run", run, images)
    percepts = replay_bag(bag, tmp_path / "p.csv", world=WORLD).percepts
    rel, n_trial, n_replay = tau_differences(run, percepts)
    assert len(rel) >= 0.8 * n_trial and n_replay >= 0.8 * n_trial
    err_trial, err_replay = errors_in_window(run, percepts)
    assert len(err_trial) > 40
    assert float(np.median(err_replay)) <= float(np.median(err_trial)) + JPEG_ERROR_MARGIN


@pytest.mark.parametrize(("model", "d"), [("plumb_bob", (-0.25, 0.08, 0.001, -0.001, 0.0)),
                                          ("equidistant", (0.02, 0.005, 0.0, 0.0))])
def test_distorted_frames_replay_through_their_calibration(sim, tmp_path: Path, model: str,
                                                           d: tuple[float, ...]) -> None:
    """The trial's frames as a lens would record them (rosbag_helpers.distort: a webcam's
    barrel and a fisheye), with that lens in the CameraInfo: undistorted, they replay as
    accurately as the trial where the controller acts (error against the exact tau 0.047 and
    0.072 over the 2 s run, the trial's 0.069). The ablation: the same frames with the
    distortion left out of the CameraInfo give 0.165 and 0.254."""
    run, _ = sim
    cam = run.meta.cameras["follower"]
    errors = {}
    for label, calib in (("with", (model, d)), ("without", ("plumb_bob", (0.0,) * 5))):
        bag = write_run("mcap", tmp_path / label, run, "png", distortion=calib,
                        frames_through=lambda rgb: distort(rgb, cam, model, d))
        percepts = replay_bag(bag, tmp_path / f"{label}.csv", world=WORLD).percepts
        err_trial, err_replay = errors_in_window(run, percepts)
        assert len(err_trial) > 40
        errors[label] = float(np.median(err_replay)) - float(np.median(err_trial))
    assert errors["with"] <= JPEG_ERROR_MARGIN
    assert errors["without"] > 0.05


def test_rectified_topics_take_the_projection_matrix(sim, tmp_path: Path) -> None:
    """Frames on an image_rect topic are already undistorted: their camera is CameraInfo's P,
    without the distortion, which describe the raw images (here K 8 % longer and a barrel
    lens, P the trial's pinhole). The same frames on image_raw are undistorted with K and D,
    which changes them."""
    run, _ = sim
    cam = run.meta.cameras["follower"]
    raw = dataclasses.replace(cam, fx=cam.fx * 1.08, fy=cam.fy * 1.08)
    lens = ("plumb_bob", (-0.25, 0.08, 0.001, -0.001, 0.0))
    for topic in ("/camera/image_rect", "/camera/image_rect_color"):
        bag = write_run("mcap", tmp_path / topic.rsplit("/", 1)[1], run, "png",
                        image_topics=(topic,), distortion=lens, raw_camera=raw)
        res = replay_bag(bag, tmp_path / "rect.csv", world=WORLD)
        assert res.camera_source == "/camera/camera_info (P: rectified images)"
        assert_exact(run, res.percepts)
    bag = write_run("mcap", tmp_path / "raw", run, "png", distortion=lens, raw_camera=raw)
    res = replay_bag(bag, tmp_path / "raw.csv", world=WORLD)
    rel, _, _ = tau_differences(run, res.percepts)
    assert float(np.median(rel)) > 0.05


def test_repeated_odometry_stamps_are_left_out(sim, tmp_path: Path,
                                               caplog: pytest.LogCaptureFixture) -> None:
    """Every tenth odometry reading published twice with the same stamp (the second received
    1 us later): the repeats are left out with a warning and the replay is exact; a stamp
    that goes back stays an error (test_bad_bag_one_line_exit_1_nothing_written)."""
    run, _ = sim
    out = BagOut("mcap", tmp_path / "twice")
    cam = run.meta.cameras["follower"]
    frames = {ns_of(f.t): f for f in run.frames}
    for k, smp in enumerate(run.samples):
        ns = ns_of(smp.t)
        for extra in (0, 1000) if k % 10 == 0 else (0,):
            out.odometry("/odom", ns + extra, smp.odom_x, smp.odom_y, smp.odom_theta,
                         smp.odom_v, smp.odom_omega, stamp_ns=ns)
        out.image("/camera/image_raw", ns, frames[ns].rgb)
        out.camera_info("/camera/camera_info", ns, cam)
    out.close()
    with caplog.at_level("WARNING"):
        res = replay_bag(out.path, tmp_path / "p.csv", world=WORLD)
    assert_exact(run, res.percepts)
    # 8 of the 9: the first pair is stamped 0, which falls back to the receive times
    assert "8 odometry readings repeat the stamp before them; left out" in caplog.text


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_bag_on_a_unix_clock(sim, tmp_path: Path, kind: str) -> None:
    """A real bag's stamps are Unix times (here 2025-12-23): the replay keeps them, and a
    float64 second holds them to about 2e-7 s, so the percepts match the trial's to within
    1e-4 relative (measured: median 4e-6, largest 1.3e-5), the same landmarks measured."""
    run, _ = sim
    epoch = 1_766_500_000 * 10**9 + 123_456_789
    bag = write_run(kind, bag_path(kind, tmp_path, "unix"), run, "rgb8", epoch_ns=epoch)
    res = replay_bag(bag, tmp_path / "p.mcap", world=WORLD)
    assert res.frames == len(run.frames)
    for f, p in zip(run.frames, res.percepts, strict=True):
        assert abs(p.t - (f.t + epoch / 1e9)) < 1e-6
        a, b = measured(f.percept), measured(p)
        assert a.keys() == b.keys()
        assert all(abs(b[k][0] - a[k][0]) <= 1e-4 * abs(a[k][0]) for k in a)


@pytest.mark.parametrize("start_s, duration_s", [(0.0, None), (0.5, 0.5)])
def test_a_unix_clock_replay_recording_spans_its_frames(sim, tmp_path: Path, start_s: float,
                                                        duration_s: float | None) -> None:
    """The replay's recording of a bag on a Unix clock starts at its first frame, not at 1970:
    its metadata, calibration and transform are stamped there (MCAP's own summary, read with
    the mcap library, spans the frames), and that holds through a replay of the recording
    and its ROS 2 export."""
    from mcap.reader import make_reader

    from trials.recording.replay import replay_recording

    run, _ = sim
    epoch = 1_766_500_000 * 10**9 + 123_456_789
    bag = write_run("mcap", bag_path("mcap", tmp_path, "unix"), run, "rgb8", epoch_ns=epoch)
    res = replay_bag(bag, tmp_path / "p.mcap", world=WORLD, start_s=start_s,
                     duration_s=duration_s, frame_format="png")  # lossless: replays exactly
    first, last = ns_of(res.percepts[0].t), ns_of(res.percepts[-1].t)
    # (a float64 second holds a Unix time to about 2e-7 s)
    assert abs(first - (epoch + ns_of(run.frames[0].t + start_s))) <= 1000
    again = tmp_path / "again.mcap"
    assert replay_recording(tmp_path / "p.mcap", out=again).identical
    for path in (tmp_path / "p.mcap", again):
        with path.open("rb") as fh:
            reader = make_reader(fh)
            stats = reader.get_summary().statistics
            starts = {}
            for _, channel, message in reader.iter_messages():
                starts.setdefault(channel.topic, message.log_time)
        assert (stats.message_start_time, stats.message_end_time) == (first, last)
        assert starts["/trial/meta"] == starts["/rover/camera/calibration"] == first
    assert main(["export", str(again), "--ros2", str(tmp_path / "ros2")]) == 0
    with AnyReader([tmp_path / "ros2"]) as reader:
        assert min(ns for _, ns, _ in reader.messages()) == first


def test_image_latency_and_a_window(sim, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A camera that stamps its frames 50 ms after the exposure: with --image-latency 0.05 the
    frames are back at their times and replay exactly; without it the odometry is taken 50 ms
    late. --start and --duration replay a part of the bag."""
    run, _ = sim
    bag = write_run("mcap", tmp_path / "late", run, "rgb8", image_delay_ns=50_000_000)
    assert_exact(run, replay_bag(bag, tmp_path / "a.csv", world=WORLD,
                                 image_latency_s=0.05).percepts)
    late = replay_bag(bag, tmp_path / "b.csv", world=WORLD).percepts
    assert late[0].t == pytest.approx(run.frames[0].t + 0.05, abs=1e-9)
    # (the last frames, 50 ms past the odometry's end, are skipped)
    assert len(late) < len(run.frames)
    assert sum(abs(p.speed - f.percept.speed) > 1e-6
               for p, f in zip(late, run.frames[:len(late)], strict=True)) > 10
    # a window: frames 0.5 s to 1.0 s after the first, 40 Hz
    assert main(["replay", "--bag", str(bag), "--world", WORLD, "--out",
                 str(tmp_path / "w.csv"), "--start", "0.5", "--duration", "0.5",
                 "--image-latency", "0.05"]) == 0
    assert "replayed 21 frames" in capsys.readouterr().out
    part = replay_bag(bag, tmp_path / "w2.csv", world=WORLD, start_s=0.5, duration_s=0.5,
                      image_latency_s=0.05).percepts
    assert [ns_of(p.t) for p in part] == [ns_of(f.t) for f in run.frames[20:41]]
    for argv, message in (
            (["--bag", str(bag), "--start", "5"], "no frame between 5 s and the end after the "
                                                   "first (81 frames over 2.000 s)"),
            (["--bag", str(bag), "--duration", "0"], "--duration must be > 0 s, got 0"),
            (["--bag", str(bag), "--image-latency", "nan"], "--image-latency must be finite"),
            (["--video", "v.mp4", "--start", "1"], "--start applies to --bag only")):
        with pytest.raises(SystemExit) as exc:
            main(["replay", *argv, "--world", WORLD, "--out", str(tmp_path / "x.csv")])
        assert exc.value.code == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize(("full", "binning", "roi"), [
    ((640, 480, 2.0, 0.0, 0.0), (2, 2), (0, 0, 0, 0)),  # calibrated at VGA, published binned
    ((400, 300, 1.0, 40.0, 30.0), (0, 0), (40, 30, 320, 240)),  # a 320x240 region of it
    ((800, 600, 2.0, 80.0, 60.0), (2, 2), (80, 60, 640, 480)),  # both
])
def test_binning_and_region_of_interest(sim, tmp_path: Path, full: tuple,
                                        binning: tuple[int, int],
                                        roi: tuple[int, int, int, int]) -> None:
    """A CameraInfo calibrated at full resolution, for images cut to a region of interest
    and binned (REP 104): the trial's 320x240 frames are what such a camera publishes when
    its full-resolution K is the trial's scaled by the binning and moved by the offset
    (ROS's image_geometry: cx = (cx_full - x_offset) / binning), so they replay exactly."""
    run, _ = sim
    cam = run.meta.cameras["follower"]
    w, h, b, x0, y0 = full
    calib = dataclasses.replace(cam, width=w, height=h, fx=cam.fx * b, fy=cam.fy * b,
                                cx=cam.cx * b + x0, cy=cam.cy * b + y0)
    out = BagOut("mcap", tmp_path / "binned")
    frames = {ns_of(f.t): f for f in run.frames}
    for smp in run.samples:
        ns = ns_of(smp.t)
        out.odometry("/odom", ns, smp.odom_x, smp.odom_y, smp.odom_theta, smp.odom_v,
                     smp.odom_omega)
        out.image("/camera/image_raw", ns, frames[ns].rgb)
        out.camera_info("/camera/camera_info", ns, cam, raw=calib, binning=binning, roi=roi)
    out.close()
    assert_exact(run, replay_bag(out.path, tmp_path / "p.csv", world=WORLD).percepts)
    bad = BagOut("mcap", tmp_path / "outside")
    bad.image("/camera/image_raw", 1, run.frames[0].rgb)
    bad.camera_info("/camera/camera_info", 1, cam, raw=calib, roi=(w - 10, 0, 320, 240))
    bad.odometry("/odom", 1, 0.0, 0.0, 0.0, 0.0, 0.0)
    bad.odometry("/odom", 2, 0.0, 0.0, 0.0, 0.0, 0.0)
    bad.close()
    with pytest.raises(BagError, match=f"region of interest 320x240 at \\({w - 10}, 0\\) is "
                                       f"not inside the {w}x{h} calibration"):
        replay_bag(bad.path, tmp_path / "q.csv", world=WORLD)


def test_replay_reads_a_bag_twice(sim, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """One pass for the image stamps, the odometry and the calibration, one for the frames: a
    compressed bag (chunks mix every topic) is decompressed twice, not once per topic."""
    import trials.recording.rosbag_replay as rr

    run, _ = sim
    bag = write_run("ros1", tmp_path / "run.bag", run, "jpeg")
    passes: list[set[str]] = []
    open_bag = rr.open_bag

    @contextmanager
    def counting(path):  # type: ignore[no-untyped-def]
        with open_bag(path) as reader:
            read = reader.messages

            def messages(connections=(), **kwargs):  # type: ignore[no-untyped-def]
                passes.append({c.topic for c in connections})
                return read(connections=connections, **kwargs)

            reader.messages = messages
            yield reader

    monkeypatch.setattr(rr, "open_bag", counting)
    res = replay_bag(bag, tmp_path / "p.csv", world=WORLD)
    assert res.frames == len(run.frames)
    image = "/camera/image_raw/compressed"
    assert passes == [{image, "/odom", "/camera/camera_info"}, {image}]


def test_a_topic_of_several_publishers_replays_as_one(sim, tmp_path: Path) -> None:
    """``rosbag record`` writes one connection per publisher of a topic (a camera driver that
    was restarted, two odometry nodes in turn): the replay reads every connection of the chosen
    topic, in bag order, as one stream."""
    run, _ = sim
    out = BagOut("ros1", tmp_path / "two_publishers.bag")
    cam = run.meta.cameras["follower"]
    cons = {(topic, k): out.w.add_connection(topic, msgtype, typestore=out.ts,
                                             callerid=f"/driver_{k}")
            for topic, msgtype in (("/camera/image_raw", "sensor_msgs/msg/Image"),
                                   ("/odom", "nav_msgs/msg/Odometry"))
            for k in (0, 1)}
    for i, (s, f) in enumerate(zip(run.samples, run.frames, strict=True)):
        ns, k = ns_of(s.t), int(i >= len(run.frames) // 2)  # the second half from a second node
        out.cons["/odom"] = cons["/odom", k]
        out.odometry("/odom", ns, s.odom_x, s.odom_y, s.odom_theta, s.odom_v, s.odom_omega)
        out.cons["/camera/image_raw"] = cons["/camera/image_raw", 1 - k]
        out.image("/camera/image_raw", ns, f.rgb, "rgb8")
        out.camera_info("/camera/camera_info", ns, cam)
    out.close()
    assert_exact(run, replay_bag(out.path, tmp_path / "p.csv", world=WORLD).percepts)
    topics = {t["topic"]: t for t in describe_bag(out.path)["topics"]}
    assert topics["/camera/image_raw"]["messages"] == topics["/odom"]["messages"] == len(
        run.frames)


def test_padded_rows_and_odometry_from_tf(sim, tmp_path: Path) -> None:
    """Rows padded past width * channels are cut; /tf of base_link gives the pose (and v,
    omega by differences) when the bag has no nav_msgs/Odometry."""
    run, _ = sim
    out = BagOut("ros1", tmp_path / "tf.bag")
    cam = run.meta.cameras["follower"]
    for s, f in zip(run.samples, run.frames, strict=True):
        ns = ns_of(s.t)
        out.transform("/tf", ns, "odom", "base_link", s.odom_x, s.odom_y, s.odom_theta)
        out.image("/cam/image_raw", ns, f.rgb, "rgb8", pad=64)
        out.camera_info("/cam/camera_info", ns, cam)
    out.close()
    res = replay_bag(tmp_path / "tf.bag", tmp_path / "p.csv", world=WORLD)
    assert res.odometry_topic == "/tf (base_link)" and res.frames == len(run.frames)
    # the speed the percepts carry is the differenced odometry: within 2 % of the trial's
    speeds = np.array([p.speed for p in res.percepts[1:-1]])
    trial = np.array([s.odom_v for s in run.samples[1:-1]])
    assert np.median(np.abs(speeds - trial) / trial) < 0.02
    named = replay_bag(tmp_path / "tf.bag", tmp_path / "q.csv", odom_topic="/tf", max_frames=3)
    assert named.odometry_topic == "/tf (base_link)" and named.frames == 3


def test_replay_bag_to_mcap_and_the_command_line(sim, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    run, _ = sim
    bag = write_run("ros1", tmp_path / "run.bag", run, "rgb8")
    out = tmp_path / "p.mcap"
    assert main(["replay", "--bag", str(bag), "--world", WORLD, "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert f"replayed {len(run.frames)} frames of /camera/image_raw" in line
    assert main(["info", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    counts = {c["topic"]: c["messages"] for c in d["channels"]}
    assert d["status"] == "complete" and counts["/rover/percept"] == len(run.frames)
    assert d["meta"]["settings"]["replay"]["image_topic"] == "/camera/image_raw"
    # the replay's percepts back out as a ROS 2 bag, beside the frames, at the bag's stamps
    assert main(["export", str(out), "--ros2", str(tmp_path / "back")]) == 0
    capsys.readouterr()
    back = _read(tmp_path / "back")
    stamps = [ns_of(f.t) for f in run.frames]
    for topic in ("/rover/percept", "/rover/camera/image_raw/compressed"):
        assert [ns for ns, _ in back[topic]] == stamps, topic
    first = json.loads(back["/rover/percept"][0][1].data)
    assert first["vehicle"] == "rover" and first["t"] == pytest.approx(run.frames[0].t)


def test_info_describes_a_ros_bag(sim, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run, _ = sim
    bag = write_run("sqlite3", tmp_path / "run", run, "jpeg")
    assert is_ros_bag(bag) and is_ros_bag(next(bag.glob("*.db3")))
    assert main(["info", str(bag), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    topics = {t["topic"]: t for t in d["topics"]}
    n = len(run.frames)
    assert d["kind"] == "ROS 2 bag" and d["storage"] == "sqlite3"
    assert d["messages"] == 3 * n
    assert abs(d["duration_s"] - SECONDS) < 1e-9
    assert topics["/camera/image_raw/compressed"]["type"] == "sensor_msgs/CompressedImage"
    assert topics["/odom"] == {"topic": "/odom", "type": "nav_msgs/Odometry", "messages": n,
                               "rate_hz": CAMERA_HZ}
    assert d["replay"] == {"image_topic": "/camera/image_raw/compressed",
                           "odometry_topic": "/odom", "camera_info_topic": "/camera/camera_info"}
    assert main(["info", str(bag)]) == 0
    text = capsys.readouterr().out
    assert "ROS 2 bag (sqlite3 storage)" in text and "sensor_msgs/CameraInfo" in text
    # two cameras and no odometry: what replay would need chosen, and what it lacks
    two = write_run("mcap", tmp_path / "two", run, "rgb8", odometry=False,
                    image_topics=("/left/image_raw", "/right/image_raw"))
    r = describe_bag(two)["replay"]
    assert r["image_topic"].startswith("2 image topics, choose one with --image-topic: "
                                       "/left/image_raw (sensor_msgs/Image, 81 messages)")
    assert r["odometry_topic"] == "none" and r["camera_info_topic"] == "/camera/camera_info"
    # a calibration a replay would refuse is shown as refused, with the reason
    bad = BagOut("mcap", tmp_path / "badcal")
    bad.camera_info("/camera/camera_info", 1, dataclasses.replace(
        run.meta.cameras["follower"], fx=0.0))
    bad.close()
    (cam,) = describe_bag(bad.path)["cameras"]
    assert cam["calibration"].startswith("refused: /camera/camera_info: K must be 9 finite")
    # NaN in the distortion, and a principal point off the image, are refused as well (NaN
    # was read as no distortion, or blanked every frame)
    follower = run.meta.cameras["follower"]
    for name, cam_info, dist, words in (
            ("nan0", follower, (float("nan"), 0.0, 0.0, 0.0, 0.0), "D must be finite numbers"),
            ("nan1", follower, (0.1, float("nan"), 0.0, 0.0, 0.0), "D must be finite numbers"),
            ("far", dataclasses.replace(follower, cx=1e6, cy=-5e5), (0.0,) * 5,
             "the principal point (1e+06, -500000) is outside the 320x240 image")):
        bad = BagOut("mcap", tmp_path / name)
        bad.camera_info("/camera/camera_info", 1, cam_info, distortion=("plumb_bob", dist))
        bad.close()
        (cam,) = describe_bag(bad.path)["cameras"]
        assert cam["calibration"] == f"refused: /camera/camera_info: {words}" or (
            cam["calibration"].startswith("refused: /camera/camera_info: " + words)), cam


# -- bad input: one line, exit 1, nothing left at --out ----------------------------------------

def _bad_bags(run: Run, d: Path) -> dict[str, tuple[Path, list[str], str]]:
    cases: dict[str, tuple[Path, list[str], str]] = {}
    p = write_run("mcap", d / "no_images", run, "rgb8", image_topics=())
    cases["no image topics"] = (p, [], "no image topic (sensor_msgs/Image or CompressedImage)")
    p = write_run("ros1", d / "two.bag", run, "rgb8", image_topics=("/left", "/right"))
    cases["two candidates"] = (p, [], "2 image topics, choose one with --image-topic: /left "
                                      "(sensor_msgs/Image, 81 messages), /right")
    cases["unknown topic"] = (p, ["--image-topic", "/middle"], "--image-topic /middle: no such "
                                                                 "topic")
    out = BagOut("sqlite3", d / "yuv")
    f, s = run.frames[0], run.samples[0]
    for k, (s, f) in enumerate(zip(run.samples[:10], run.frames[:10], strict=True)):
        out.odometry("/odom", ns_of(s.t), s.odom_x, s.odom_y, s.odom_theta, s.odom_v, 0.0)
        out.image("/cam", ns_of(f.t), f.rgb, "mono16" if k == 0 else "rgb8")
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["unknown encoding"] = (d / "yuv", [], "/cam: message 0: image encoding 'mono16' is "
                                                "not supported")
    out = BagOut("mcap", d / "late")  # a bad encoding after frames were already processed
    for k, (s, f) in enumerate(zip(run.samples, run.frames, strict=True)):
        out.odometry("/odom", ns_of(s.t), s.odom_x, s.odom_y, s.odom_theta, s.odom_v, 0.0)
        if k == 30:
            out.compressed("/cam", ns_of(f.t), f.rgb, "png", format_field="theora")
        else:
            out.compressed("/cam", ns_of(f.t), f.rgb, "png")
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["unknown encoding later"] = (d / "late", [], "/cam: message 30: compressed image "
                                                       "format 'theora' is not supported")
    good = write_run("ros1", d / "good.bag", run, "rgb8")
    data = good.read_bytes()
    (d / "truncated.bag").write_bytes(data[:len(data) // 2])
    cases["truncated ros1"] = (d / "truncated.bag", [], "not a readable ROS bag, damaged or "
                                                        "truncated")
    for storage in ("mcap", "sqlite3"):
        b = write_run(storage, d / f"good_{storage}", run, "jpeg")
        t = d / f"truncated_{storage}"
        shutil.copytree(b, t)
        f = next(x for x in t.iterdir() if x.suffix in (".mcap", ".db3"))
        f.write_bytes(f.read_bytes()[:f.stat().st_size // 2])
        cases[f"truncated {storage}"] = (t, [], "not a readable ROS bag, damaged or truncated")
    out = BagOut("ros1", d / "order.bag")  # received in order, stamps 5 and 6 swapped
    for k, (s, f) in enumerate(zip(run.samples, run.frames, strict=True)):
        t = run.samples[k + 1 if k == 5 else k - 1 if k == 6 else k].t
        out.odometry("/odom", ns_of(s.t), s.odom_x, s.odom_y, s.odom_theta, s.odom_v, 0.0,
                     stamp_ns=ns_of(t))
        out.image("/cam", ns_of(f.t), f.rgb)
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["odometry out of order"] = (d / "order.bag", [], "/odom: header stamps must "
                                                           "increase: message 6 is at")
    p = write_run("mcap", d / "no_info", run, "rgb8", camera_info=False)
    cases["no camera info"] = (p, [], "no sensor_msgs/CameraInfo topic; give --camera")
    p = write_run("mcap", d / "no_odom", run, "rgb8", odometry=False)
    cases["no odometry"] = (p, [], "no odometry (nav_msgs/Odometry, or transforms on /tf)")
    out = BagOut("ros1", d / "nan_odom.bag")  # one speed reading that is NaN
    for k, (s, f) in enumerate(zip(run.samples, run.frames, strict=True)):
        out.odometry("/odom", ns_of(s.t), s.odom_x, s.odom_y, s.odom_theta,
                     float("nan") if k == 7 else s.odom_v, 0.0)
        out.image("/cam", ns_of(f.t), f.rgb)
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["odometry not finite"] = (d / "nan_odom.bag", [], "/odom: message 7: twist linear.x "
                                                            "(v) is nan, not a finite number")
    out = BagOut("mcap", d / "far_odom")  # a pose beyond any corridor (it gave NaN percepts)
    for k, (s, f) in enumerate(zip(run.samples, run.frames, strict=True)):
        out.odometry("/odom", ns_of(s.t), 1e300 if k == 9 else s.odom_x, s.odom_y,
                     s.odom_theta, s.odom_v, 0.0)
        out.image("/cam", ns_of(f.t), f.rgb)
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["odometry far"] = (d / "far_odom", [], "/odom: message 9: position.x is 1e+300, "
                                                 "beyond ±1e+06")
    out = BagOut("mcap", d / "disjoint")  # the odometry's clock an hour after the camera's
    for s, f in zip(run.samples, run.frames, strict=True):
        out.odometry("/odom", ns_of(s.t + 3600.0), s.odom_x, s.odom_y, s.odom_theta, s.odom_v,
                     0.0)
        out.image("/cam", ns_of(f.t), f.rgb)
        out.camera_info("/camera_info", ns_of(f.t), run.meta.cameras["follower"])
    out.close()
    cases["frames outside the odometry"] = (d / "disjoint", [], "/cam: no frame lies within "
                                                                "the odometry's time span")
    return cases


@pytest.fixture(scope="module")
def bad_bags(sim, tmp_path_factory: pytest.TempPathFactory):
    return _bad_bags(sim[0], tmp_path_factory.mktemp("bad"))


@pytest.mark.parametrize("case", [
    "no image topics", "two candidates", "unknown topic", "unknown encoding",
    "unknown encoding later", "truncated ros1", "truncated mcap", "truncated sqlite3",
    "odometry out of order", "no camera info", "no odometry", "odometry not finite",
    "odometry far", "frames outside the odometry"])
@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_bad_bag_one_line_exit_1_nothing_written(bad_bags, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture, case: str,
                                                 suffix: str) -> None:
    bag, extra, message = bad_bags[case]
    out = tmp_path / f"percepts{suffix}"
    with pytest.raises(SystemExit) as exc:
        main(["replay", "--bag", str(bag), "--world", WORLD, "--out", str(out), *extra])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("loomlab replay: error: "), err
    assert message in err and str(bag) in err, err
    assert list(tmp_path.iterdir()) == []  # neither the output nor a partial one


def test_two_candidates_and_a_choice(bad_bags, tmp_path: Path) -> None:
    bag = bad_bags["two candidates"][0]
    res = replay_bag(bag, tmp_path / "p.csv", image_topic="/right", max_frames=5)
    assert res.image_topic == "/right" and res.frames == 5


def test_info_shows_the_trial_of_a_bag_loomlab_wrote(sim, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    """``loomlab info`` on loomlab's own ROS 2 bag shows the trial's metadata from
    ``/trial/meta`` (and the world file's text with ``--world``), as it does for an MCAP
    recording; a bag without that metadata refuses ``--world`` in one line."""
    run, bag = sim
    assert main(["info", str(bag), "--json"]) == 0
    trial = json.loads(capsys.readouterr().out)["trial"]
    assert trial["world_name"] == run.meta.world_name
    assert trial["seed"] == run.meta.seed and trial["perception"] == run.meta.perception
    assert trial["vehicles"] == list(run.meta.vehicles)
    assert trial["world_text_chars"] == len(run.meta.world_text) > 0
    assert "world_text" not in trial
    assert main(["info", str(bag), "--json", "--world"]) == 0
    assert json.loads(capsys.readouterr().out)["trial"]["world_text"] == run.meta.world_text
    assert main(["info", str(bag), "--world"]) == 0
    text = capsys.readouterr().out
    assert "trial:       (written by loomlab, /trial/meta)" in text
    assert f"world_name:  {run.meta.world_name}" in text
    assert text.rstrip("\n").endswith(run.meta.world_text.rstrip("\n"))
    other = write_run("mcap", tmp_path / "other", run, "rgb8")
    assert describe_bag(other)["trial"] is None
    assert main(["info", str(other)]) == 0
    assert "trial:" not in capsys.readouterr().out
    with pytest.raises(SystemExit) as stop:
        main(["info", str(other), "--world"])
    assert stop.value.code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith("--world: this bag holds no loomlab trial metadata (/trial/meta), "
                        "so no world file")


def test_truncated_bag_info_is_one_line(bad_bags, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["info", str(bad_bags["truncated ros1"][0])])
    assert exc.value.code == 1
    assert "damaged or truncated" in capsys.readouterr().err
    with pytest.raises(BagError, match="damaged or truncated"):
        describe_bag(bad_bags["truncated mcap"][0])


# -- loomlab's ROS 2 bags, read back with rosbags ----------------------------------------------

def _read(bag: Path) -> dict[str, list[tuple[int, object]]]:
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        out: dict[str, list[tuple[int, object]]] = {t: [] for t in types}
        for con, ns, raw in reader.messages():
            out[con.topic].append((ns, reader.deserialize(raw, con.msgtype)))
    out["__types__"] = [(0, types)]
    return out


def _stamp(msg: object) -> int:
    st = msg.header.stamp  # type: ignore[attr-defined]
    return st.sec * 10**9 + st.nanosec


def test_loomlab_ros2_bag_reads_back_with_rosbags(sim) -> None:
    run, bag = sim
    assert (bag / "metadata.yaml").exists() and (bag / f"{bag.name}.mcap").exists()
    assert not any(p.name.endswith(".partial") for p in bag.parent.iterdir())
    msgs = _read(bag)
    types = msgs.pop("__types__")[0][1]
    tp = topics_of("follower")
    expected = {topic: kind for topic, kind in tp.values() if not topic.endswith("switch")}
    expected.update({"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
                     "/trial/meta": "std_msgs/msg/String",
                     "/trial/summary": "std_msgs/msg/String"})
    assert {t: k for t, k in types.items() if not t.endswith("switch")} == expected
    ticks = [ns_of(s.t) for s in run.samples]
    frames = [ns_of(f.t) for f in run.frames]
    # every per-tick and per-frame topic at the trial's rate, header stamps = simulation time
    for key, stamps in (("odom", ticks), ("pose", ticks), ("image", frames),
                        ("camera_info", frames)):
        got = msgs[tp[key][0]]
        assert [ns for ns, _ in got] == stamps, key
        assert [_stamp(m) for _, m in got] == stamps, key
    assert [ns for ns, _ in msgs["/tf"]] == ticks
    assert [_stamp(m.transforms[0]) for _, m in msgs["/tf"]] == ticks
    assert [ns for ns, _ in msgs[tp["cmd_vel"][0]]] == ticks
    assert np.allclose(np.diff(ticks), 1e9 / CAMERA_HZ, atol=1)
    for (_, odom), (_, pose), (_, tf), (_, cmd), s in zip(
            msgs[tp["odom"][0]], msgs[tp["pose"][0]], msgs["/tf"], msgs[tp["cmd_vel"][0]],
            run.samples, strict=True):
        p = odom.pose.pose
        q = p.orientation
        assert (p.position.x, p.position.y) == (s.odom_x, s.odom_y)
        assert abs(2 * math.atan2(q.z, q.w) - s.odom_theta) < 1e-12
        assert (odom.twist.twist.linear.x, odom.twist.twist.angular.z) == (s.odom_v,
                                                                          s.odom_omega)
        assert (pose.pose.position.x, pose.pose.position.y) == (s.x, s.y)
        assert pose.header.frame_id == "world" and odom.child_frame_id == "follower/base_link"
        tr = tf.transforms[0]
        assert (tr.header.frame_id, tr.child_frame_id) == ("world", "follower/base_link")
        assert (tr.transform.translation.x, tr.transform.translation.y) == (s.x, s.y)
        assert cmd.linear.x == s.cmd_v and cmd.angular.z == pytest.approx(s.cmd_v * s.cmd_u)
    for (_, img), (_, info), (_, pct), f in zip(
            msgs[tp["image"][0]], msgs[tp["camera_info"][0]], msgs[tp["percept"][0]],
            run.frames, strict=True):
        assert "png" in img.format
        rgb = cv2.cvtColor(cv2.imdecode(img.data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        assert np.array_equal(rgb, f.rgb)  # PNG: the very pixels the estimator saw
        data = json.loads(pct.data)
        assert data["percept"] == to_jsonable(percept_to_dict(f.percept))
        cam = run.meta.cameras["follower"]
        assert list(info.k) == [cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1]
        assert (info.width, info.height) == (cam.width, cam.height)
    static = msgs["/tf_static"][0][1].transforms[0]
    assert (static.header.frame_id, static.child_frame_id) == ("follower/base_link",
                                                               "follower/camera")
    meta = json.loads(msgs["/trial/meta"][0][1].data)
    assert meta["world_name"] == WORLD and meta["recording"]["format"] == "ros2"
    modes = [json.loads(m.data)["mode"] for _, m in msgs[tp["mode"][0]]]
    assert modes == [m for i, m in enumerate(s.mode for s in run.samples)
                     if i == 0 or run.samples[i - 1].mode != m]
    summary = json.loads(msgs["/trial/summary"][0][1].data)
    assert summary["outcome"] == run.summary.outcome


#: the fields rosbag2's reader decodes from metadata.yaml, by the version that introduced them
#: (rosbag2_storage's yaml.hpp: compression 3, QoS 4, files 5, custom_data 6, type hash 7,
#: ros_distro 8)
METADATA_FIELDS = {"version": int, "storage_identifier": str, "duration": dict,
                   "starting_time": dict, "message_count": int,
                   "topics_with_message_count": list, "relative_file_paths": list,
                   "compression_format": str, "compression_mode": str, "files": list,
                   "custom_data": dict, "ros_distro": str}
#: rmw's QoS policy enums as rosbag2 up to version 8 (Humble's 0.15 too) parses them: numbers
QOS_NUMBERS = {"history": {1, 2}, "reliability": {1, 2}, "durability": {1, 2},
               "liveliness": {1, 3}}


def test_loomlab_ros2_bag_metadata_reads_in_humble_and_jazzy(sim) -> None:
    """metadata.yaml as ``ros2 bag play`` reads it, field by field (rosbag2 decodes it by its
    version, ignoring fields newer than it knows). Version 8 writes each topic's offered QoS as
    a YAML string with numeric policies, which Humble's rosbag2 (0.15) parses as Jazzy's does;
    version 9, which Jazzy itself writes, names them (``keep_last``), and Humble's reader
    cannot convert that. The counts and times are checked against what rosbags reads, the
    MCAP channels against the ROS 2 profile that rosbag2's MCAP plugin reads."""
    import yaml
    from mcap.reader import make_reader

    _, bag = sim
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for name, kind in METADATA_FIELDS.items():
        assert isinstance(info[name], kind), name
    assert info["version"] <= 8 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == [f"{bag.name}.mcap"]
    assert all(isinstance(v, str) for v in info["custom_data"].values())
    msgs = _read(bag)
    types = msgs.pop("__types__")[0][1]
    stamps = sorted(ns for got in msgs.values() for ns, _ in got)
    assert info["message_count"] == len(stamps)
    assert info["starting_time"]["nanoseconds_since_epoch"] == stamps[0]
    assert info["duration"]["nanoseconds"] == stamps[-1] - stamps[0]
    [file] = info["files"]
    assert (file["path"], file["message_count"]) == (f"{bag.name}.mcap", len(stamps))
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(types)
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert entry["message_count"] == len(msgs[name])
        assert (meta["type"], meta["serialization_format"]) == (types[name], "cdr")
        assert meta["type_description_hash"].startswith("RIHS01_")
        assert isinstance(meta["offered_qos_profiles"], str), name
        profiles = yaml.safe_load(meta["offered_qos_profiles"])
        assert isinstance(profiles, list) and profiles, name
        for qos in profiles:
            for policy, allowed in QOS_NUMBERS.items():
                assert type(qos[policy]) is int and qos[policy] in allowed, (name, policy)
            assert type(qos["depth"]) is int
            for duration in ("deadline", "lifespan", "liveliness_lease_duration"):
                assert set(qos[duration]) == {"sec", "nsec"}, (name, duration)
    with (bag / f"{bag.name}.mcap").open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert (channel.message_encoding, schema.encoding) == ("cdr", "ros2msg")
        assert schema.name == types[channel.topic]
        assert channel.metadata["offered_qos_profiles"] == (
            topics[channel.topic]["topic_metadata"]["offered_qos_profiles"])


def test_loomlab_ros2_bag_decodes_with_its_own_schemas(sim) -> None:
    """A second reader, independent of rosbags: mcap-ros2-support decodes every message from the
    ``ros2msg`` schema text stored in the file (as Foxglove and rosbag2's MCAP plugin take it),
    so the schemas loomlab writes must describe the CDR bytes it wrote; the values must equal
    those rosbags decodes with its own ROS 2 Jazzy definitions."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    _, bag = sim
    ours = _read(bag)
    types = ours.pop("__types__")[0][1]
    theirs: dict[str, list[tuple[int, object]]] = {}
    with open(bag / f"{bag.name}.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            assert schema.name == types[channel.topic]
            theirs.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert theirs.keys() == ours.keys()

    def same(a: object, b: object) -> bool:
        """Field by field, as both readers name the message fields."""
        if isinstance(b, np.ndarray) or isinstance(a, (bytes, bytearray)):
            return np.array_equal(np.frombuffer(bytes(a), np.uint8) if isinstance(
                a, (bytes, bytearray)) else np.asarray(a), np.asarray(b).ravel())
        if isinstance(a, (list, tuple)):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        if hasattr(b, "__dataclass_fields__"):
            return all(same(getattr(a, k), getattr(b, k)) for k in b.__dataclass_fields__
                       if k != "__msgtype__")
        return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))

    for topic, msgs in ours.items():
        assert [ns for ns, _ in theirs[topic]] == [ns for ns, _ in msgs], topic
        for (_, a), (_, b) in zip(theirs[topic], msgs, strict=True):
            assert same(a, b), topic


def test_loomlab_ros2_bag_replays_exactly(sim, tmp_path: Path) -> None:
    run, bag = sim
    res = replay_bag(bag, tmp_path / "p.csv", world=WORLD)
    assert res.image_topic == "/follower/camera/image_raw/compressed"
    assert res.odometry_topic == "/follower/odom"
    assert_exact(run, res.percepts)


@pytest.mark.parametrize("kind", KINDS)
def test_a_jpeg_cameras_bag_replays_exactly(jpeg_sim, tmp_path: Path, kind: str) -> None:
    """A camera that streams JPEG: its bytes in a CompressedImage bag (ROS 1, ROS 2 sqlite3
    and MCAP, written with rosbags) replay to the trial's percepts; the same frames
    compressed again, as a bag writer that re-encodes them would, do not (the ablation)."""
    run, _ = jpeg_sim
    assert all(f.jpeg is not None for f in run.frames)
    bag = write_run(kind, bag_path(kind, tmp_path, "camera"), run, "camera_jpeg")
    assert_replayed(run, replay_bag(bag, tmp_path / "p.csv", world=WORLD), "camera_jpeg")
    again = write_run(kind, bag_path(kind, tmp_path, "again"), run, "jpeg")
    rel, _, _ = tau_differences(run, replay_bag(again, tmp_path / "q.csv",
                                                world=WORLD).percepts)
    assert float(np.median(rel)) > 0.005


def test_loomlab_ros2_bag_of_a_jpeg_camera_holds_its_bytes(jpeg_sim, tmp_path: Path) -> None:
    run, bag = jpeg_sim
    with AnyReader([bag]) as reader:
        cons = [c for c in reader.connections if c.topic.endswith("/compressed")]
        data = [bytes(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=cons)]
    assert data == [f.jpeg for f in run.frames]
    res = replay_bag(bag, tmp_path / "p.csv", world=WORLD)
    assert res.image_topic == "/follower/camera/image_raw/compressed"
    assert_exact(run, res.percepts)


def test_a_jpeg_bag_replayed_to_mcap_keeps_its_bytes(jpeg_sim, sim, tmp_path: Path) -> None:
    """``replay --bag`` of JPEG frames into an ``.mcap`` (JPEG frames, the default) keeps the
    bag's bytes, so the recording replays to the bag replay's percepts; a raw bag's frames are
    JPEG-encoded by the recorder and its recording does not (the ablation)."""
    from trials.recording.reader import open_recording
    from trials.recording.replay import replay_recording

    reports = {}
    for name, (run, _), images in (("camera", jpeg_sim, "camera_jpeg"), ("raw", sim, "rgb8")):
        bag = write_run("mcap", bag_path("mcap", tmp_path, name), run, images)
        out = tmp_path / f"{name}.mcap"
        replay_bag(bag, out, world=WORLD)
        stored = [base64.b64decode(m.data["data"])
                  for m in open_recording(out).messages(["/rover/camera/image"])]
        assert len(stored) == len(run.frames)
        if name == "camera":
            assert stored == [f.jpeg for f in run.frames]
        reports[name] = replay_recording(out).reports["rover"]
    assert reports["camera"].identical, reports["camera"].table()
    assert not reports["raw"].identical


def test_export_ros2_of_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from recording_stream import record

    from trials.recording.reader import open_recording

    mcap = tmp_path / "rec.mcap"
    record(mcap, 4.5, frame_format="jpeg")  # with two switches
    rec = open_recording(mcap)
    assert not is_ros_bag(mcap)  # loomlab's JSON MCAP has no ros2 profile
    with pytest.raises(BagError, match="an MCAP file without the ros2 profile"):
        replay_bag(mcap, tmp_path / "p.csv")
    assert main(["export", str(mcap), "--ros2", str(tmp_path / "bag")]) == 0
    assert "wrote the ROS 2 bag" in capsys.readouterr().out
    msgs = _read(tmp_path / "bag")
    recorded = [m.data for m in rec.messages(["/follower/camera/image"])]
    images = msgs["/follower/camera/image_raw/compressed"]
    assert len(images) == len(recorded) == 135
    import base64

    for (ns, img), r in zip(images, recorded, strict=True):
        assert bytes(img.data) == base64.b64decode(r["data"])  # copied, not re-encoded
        assert "jpeg" in img.format
        assert _stamp(img) == ns == r["timestamp"]["sec"] * 10**9 + r["timestamp"]["nsec"]
    counts = {t: c.count for t, c in rec.channels.items()}
    assert len(msgs["/follower/odom"]) == counts["/follower/odometry"]
    assert len(msgs["/follower/switch"]) == counts["/follower/switch"] == 2
    # the mode on change only, as recorded (no blank mode on the ticks between changes)
    modes = [json.loads(m.data)["mode"] for _, m in msgs["/follower/mode"]]
    assert modes == [m.data["mode"] for m in rec.messages(["/follower/mode"])]
    assert modes == ["u_c[pole]", "u_d[b,c]", "u_d[c,d]"]
    # a second export replaces the first bag, and nothing partial is left beside it
    assert main(["export", str(mcap), "--ros2", str(tmp_path / "bag")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "rec.mcap"]
    # an output that cannot be a bag is named by its option before anything is read
    capsys.readouterr()
    for out, says in ((mcap / "x", f"--ros2 {mcap / 'x'}: {mcap} is a file, not a folder"),
                      (mcap, f"--ros2 {mcap}: exists and is not a ROS 2 bag; not overwriting it")):
        with pytest.raises(SystemExit) as ended:
            main(["export", str(mcap), "--ros2", str(out)])
        assert ended.value.code == 1
        assert capsys.readouterr().err.strip() == f"loomlab export: error: {says}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "rec.mcap"]


def test_sqlite3_storage_and_bad_options(tmp_path: Path) -> None:
    from recording_stream import feed, meta, stream

    from trials.recording.messages import RecorderError
    from trials.sim.stream import TrialSummary

    rec = Ros2BagRecorder(tmp_path / "b", storage="sqlite3", frame_format="jpeg")
    rec.start(meta())
    feed(rec, stream(1.0))
    rec.close(TrialSummary(1.0, "timeout", {}))
    assert describe_bag(tmp_path / "b")["storage"] == "sqlite3"
    assert len(_read(tmp_path / "b")["/follower/odom"]) == 30
    for bad in ({"storage": "bag"}, {"frame_format": "bmp"}, {"jpeg_quality": 0},
                {"tf_rate_hz": -1.0}):
        with pytest.raises(RecorderError):
            Ros2BagRecorder(tmp_path / "x", **bad)  # type: ignore[arg-type]
    (tmp_path / "file").write_text("not a bag")
    with pytest.raises(RecorderError, match="not a ROS 2 bag; not overwriting"):
        Ros2BagRecorder(tmp_path / "file").start(meta())


def test_loomlab_run_record_format_ros2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bag = tmp_path / "run_bag"
    assert main(["run", "--duration", "0.5", "--perception", "truth", "--no-video",
                 "--out", str(tmp_path / "out"), "--record", str(bag),
                 "--record-format", "ros2", "--record-frames", "jpeg"]) == 0
    assert str(bag) in capsys.readouterr().out
    d = describe_bag(bag)
    topics = {t["topic"]: t for t in d["topics"]}
    assert d["storage"] == "mcap"
    assert topics["/follower/camera/image_raw/compressed"]["messages"] == 16  # 0.5 s, 30 Hz
    assert topics["/follower/odom"]["rate_hz"] == pytest.approx(30.0)


def test_camera_yaml_instead_of_camera_info(bad_bags, sim, tmp_path: Path) -> None:
    run, _ = sim
    cam = run.meta.cameras["follower"]
    yaml_file = tmp_path / "camera.yaml"
    yaml_file.write_text(f"image_width: {cam.width}\nimage_height: {cam.height}\n"
                         f"camera_matrix: {{rows: 3, cols: 3, data: [{cam.fx!r}, 0, {cam.cx!r}, "
                         f"0, {cam.fy!r}, {cam.cy!r}, 0, 0, 1]}}\nmount: forward\n")
    bag = bad_bags["no camera info"][0]
    res = replay_bag(bag, tmp_path / "p.csv", camera_yaml=yaml_file, world=WORLD)
    assert res.camera_source == str(yaml_file)
    assert_exact(run, res.percepts)


def test_image_decoding_and_stamps() -> None:
    """Each encoding against the RGB it was made from (OpenCV as the reference codec)."""
    from types import SimpleNamespace as NS

    from trials.recording.rosbag_read import decode_image, stamp_s, yaw_of

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    alpha = np.full((20, 30, 1), 7, np.uint8)
    bgr = rgb[:, :, ::-1]
    # 8UC3 and 8UC4 are BGR(A), as cv_bridge reads them
    for enc, data in (("rgb8", rgb), ("bgr8", bgr), ("8UC3", bgr),
                      ("rgba8", np.concatenate([rgb, alpha], 2)),
                      ("bgra8", np.concatenate([bgr, alpha], 2)),
                      ("8UC4", np.concatenate([bgr, alpha], 2))):
        channels = data.shape[2]
        msg = NS(encoding=enc, height=20, width=30, step=30 * channels, data=data.ravel())
        assert np.array_equal(decode_image(msg, "x"), rgb), enc
    # the Bayer patterns and packed YUV, on colour patches (the interiors, away from the
    # demosaicing's and the chroma pairs' edges, keep their colour)
    patches = np.zeros((24, 32, 3), np.uint8)
    patches[:12, :16], patches[:12, 16:] = (200, 30, 40), (30, 190, 50)
    patches[12:, :16], patches[12:, 16:] = (40, 30, 210), (120, 120, 120)
    inner = (slice(3, 9), slice(3, 13))
    for pattern in ("rggb", "bggr", "gbrg", "grbg"):
        msg = NS(encoding=f"bayer_{pattern}8", height=24, width=32, step=32,
                 data=mosaic(patches, pattern).ravel())
        out = decode_image(msg, "x").astype(int)
        for rows in (slice(0, 12), slice(12, 24)):
            for cols in (slice(0, 16), slice(16, 32)):
                want, got = patches[rows, cols][inner], out[rows, cols][inner]
                assert np.abs(got - want).max() <= 1, pattern
    for enc, yuyv in (("yuv422", False), ("yuv422_yuy2", True)):
        msg = NS(encoding=enc, height=24, width=32, step=64,
                 data=yuv422(patches, yuyv).ravel())
        out = decode_image(msg, "x").astype(int)
        assert np.abs(out - patches.astype(int))[inner].max() <= 3, enc
    odd = NS(encoding="yuv422", height=2, width=3, step=6, data=np.zeros(12, np.uint8))
    with pytest.raises(BagError, match="odd width 3"):
        decode_image(odd, "x")
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    assert np.array_equal(decode_image(NS(encoding="8UC1", height=20, width=30, step=30,
                                          data=grey.ravel()), "x"), grey)
    png = NS(format="mono8; png compressed mono8", data=cv2.imencode(".png", grey)[1].ravel())
    assert np.array_equal(decode_image(png, "x"), grey)
    short = NS(encoding="rgb8", height=20, width=30, step=90, data=rgb.ravel()[:-1])
    with pytest.raises(BagError, match="x: rgb8 image of 30x20 px with step 90 needs 1800 bytes"):
        decode_image(short, "x")
    broken = NS(format="jpeg", data=np.arange(50, dtype=np.uint8))
    with pytest.raises(BagError, match="cannot be decoded as an 8-bit JPEG or PNG"):
        decode_image(broken, "x")
    header = NS(stamp=NS(sec=0, nanosec=0))
    assert stamp_s(NS(header=header), 1_500_000_000) == 1.5  # zero stamp: the receive time
    header = NS(stamp=NS(sec=3, nanosec=250_000_000))
    assert stamp_s(NS(header=header), 0) == 3.25
    header = NS(stamp=NS(sec=5, nanosec=0))  # a whole second is a stamp, not a zero one
    assert stamp_s(NS(header=header), 7_000_000_000) == 5.0
    for theta in (-3.0, -0.5, 0.0, 1.0, 3.1):
        q = NS(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))
        assert abs(yaw_of(q) - theta) < 1e-12


def test_yaw_of_a_tilted_orientation_is_its_heading() -> None:
    """A base on a slope (or an odometry fused with an IMU) has roll and pitch: the yaw is the
    first of scipy's intrinsic z-y'-x'' angles (REP 103's yaw, pitch, roll), for any
    orientation away from gimbal lock."""
    from types import SimpleNamespace as NS

    from scipy.spatial.transform import Rotation

    from trials.recording.rosbag_read import yaw_of

    rng = np.random.default_rng(7)
    angles = np.column_stack([rng.uniform(-math.pi, math.pi, 200),
                              rng.uniform(-1.2, 1.2, 200), rng.uniform(-math.pi, math.pi, 200)])
    for yaw, pitch, roll in angles:
        x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
        got = yaw_of(NS(x=x, y=y, z=z, w=w))
        assert abs(math.remainder(got - yaw, 2 * math.pi)) < 1e-9, (yaw, pitch, roll)


def _tf_message(store, t: float, x: float, y: float, theta: float):
    """A tf2_msgs/TFMessage of odom -> base_link, made with rosbags' own ROS 2 types."""
    T = store.types
    sec, ns = divmod(round(t * 1e9), 10**9)
    return T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=ns), frame_id="odom"),
        child_frame_id="base_link",
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta / 2),
                                                       w=math.cos(theta / 2))))])


@pytest.mark.parametrize(("v", "omega", "theta0"), [(0.8, 0.0, 2.0), (0.0, -1.5, 0.3),
                                                    (0.5, 0.0, -2.5)])
def test_odometry_from_tf_is_the_speed_along_the_heading_and_the_turn_rate(
        v: float, omega: float, theta0: float) -> None:
    """The transforms of a rover driving straight along a heading away from the x axis (both
    position differences matter) or turning on the spot to the right: ``v`` is the speed along
    the heading, ``omega`` the yaw rate with its sign, as driven (closed forms)."""
    from rosbags.typesys import Stores, get_typestore

    from trials.recording.rosbag_read import TfReadings

    store = get_typestore(Stores.ROS2_JAZZY)
    readings = TfReadings()
    times = np.arange(12) * 0.1 + 50.0
    for t in times:
        s = t - times[0]
        theta = theta0 + omega * s
        readings.add(_tf_message(store, t, 1.0 + v * s * math.cos(theta0),
                                 -2.0 + v * s * math.sin(theta0), theta), 0)
    table, frame = readings.table("/tf")
    assert frame == "base_link"
    np.testing.assert_allclose(table.t, times, atol=1e-9)
    np.testing.assert_allclose(table.v, v, atol=1e-9)
    np.testing.assert_allclose(table.omega, omega, atol=1e-6)


def test_loomlab_ros2_camera_info_and_cmd_vel_follow_ros_conventions(tmp_path: Path) -> None:
    """Read back with rosbags: the CameraInfo's projection matrix P projects camera-frame
    points where OpenCV's pinhole projection with the camera's intrinsics does (no
    rectification: R the identity, D zero, a monocular P without Tx, Ty), and cmd_vel's
    angular.z is the yaw rate v * u of the commanded speed and curvature (here a speed other
    than 1 m/s, so that the two differ)."""
    from recording_stream import meta

    from contract.percept import Percept
    from trials.sim.stream import CameraInfo, FrameSample, TrialSummary, VehicleSample

    cam = CameraInfo(320, 240, 171.0, 165.5, 150.25, 110.75, "forward", 10.0, (0.2, 0.0, 0.15))
    rec = Ros2BagRecorder(tmp_path / "b", encode_thread=False)
    rec.start(dataclasses.replace(meta(), cameras={"follower": cam}))
    rgb = np.zeros((240, 320, 3), np.uint8)
    for k in range(3):
        t = 0.1 * k
        rec.vehicle(VehicleSample(t, "follower", t, 0.0, 0.0, 0.5, 0.2, t, 0.0, 0.0, 0.5, 0.2,
                                  0.5, 0.4, 9.0, 11.0, False, "u_c[pole]"))
        rec.frame(FrameSample(t, "follower", rgb, Percept(t, 0.5)))
    rec.close(TrialSummary(0.2, "timeout", {}))
    msgs = _read(tmp_path / "b")
    assert [m.angular.z for _, m in msgs["/follower/cmd_vel"]] == [pytest.approx(0.2)] * 3
    assert [m.linear.x for _, m in msgs["/follower/cmd_vel"]] == [0.5] * 3
    points = np.array([[0.0, 0.0, 1.0], [0.4, -0.3, 2.0], [-1.1, 0.7, 3.5], [2.0, 1.5, 9.0]])
    k_cv = np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])
    want, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), k_cv, None)
    for _, info in msgs["/follower/camera/camera_info"]:
        p = np.asarray(info.p, float).reshape(3, 4)
        uvw = (p @ np.column_stack([points, np.ones(len(points))]).T).T
        np.testing.assert_allclose(uvw[:, :2] / uvw[:, 2:], want.reshape(-1, 2), atol=1e-9)
        np.testing.assert_allclose(np.asarray(info.k, float).reshape(3, 3), k_cv)
        np.testing.assert_array_equal(np.asarray(info.r, float).reshape(3, 3), np.eye(3))
        assert info.distortion_model == "plumb_bob" and not np.any(np.asarray(info.d))
        assert (info.width, info.height) == (320, 240)


# -- choosing topics, on stand-in readers (only their connections are read) -------------------

def _reader(*connections: tuple[str, str, int]) -> object:
    from types import SimpleNamespace

    return SimpleNamespace(connections=[SimpleNamespace(topic=t, msgtype=k, msgcount=n)
                                        for t, k, n in connections])


_IMG, _ZIP = "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"
_INFO, _ODOM, _TF = ("sensor_msgs/msg/CameraInfo", "nav_msgs/msg/Odometry",
                     "tf2_msgs/msg/TFMessage")


def test_choose_topic_by_type_preference_and_given_name() -> None:
    """The only candidate of the types; several: the preferred one when it is among them, else
    an error listing each with its messages summed over its connections; a given topic must
    exist and have one of the types."""
    from trials.recording.rosbag_read import IMAGE_TYPES, choose_topic

    reader = _reader(("/left/image_raw", _IMG, 3), ("/left/image_raw", _IMG, 4),
                     ("/right/image_raw/compressed", _ZIP, 5), ("/odom", _ODOM, 9),
                     ("/left/camera_info", _INFO, 1), ("/right/camera_info", _INFO, 1))
    assert choose_topic(reader, "b", (_ODOM,), None, "odometry", "--odom-topic") == "/odom"
    assert choose_topic(reader, "b", (_TF,), None, "tf", "--odom-topic", prefer="/tf") is None
    with pytest.raises(BagError) as err:
        choose_topic(reader, "b", IMAGE_TYPES, None, "image", "--image-topic")
    assert str(err.value) == (
        "b: 2 image topics, choose one with --image-topic: /left/image_raw (sensor_msgs/Image, "
        "7 messages), /right/image_raw/compressed (sensor_msgs/CompressedImage, 5 messages)")
    for prefer in ("/left/camera_info", "/right/camera_info"):
        assert choose_topic(reader, "b", (_INFO,), None, "camera info", "--camera-info-topic",
                            prefer=prefer) == prefer
    with pytest.raises(BagError, match="2 camera info topics"):  # a preference not among them
        choose_topic(reader, "b", (_INFO,), None, "camera info", "--camera-info-topic",
                     prefer="/odom")
    assert choose_topic(reader, "b", IMAGE_TYPES, "/right/image_raw/compressed", "image",
                        "--image-topic") == "/right/image_raw/compressed"
    with pytest.raises(BagError, match=r"^b: --image-topic /odom: is nav_msgs/Odometry, not "
                                       r"sensor_msgs/Image or sensor_msgs/CompressedImage$"):
        choose_topic(reader, "b", IMAGE_TYPES, "/odom", "image", "--image-topic")
    with pytest.raises(BagError, match="--image-topic /mid: no such topic"):
        choose_topic(reader, "b", IMAGE_TYPES, "/mid", "image", "--image-topic")


def test_the_camera_info_beside_an_image_topic() -> None:
    """``camera_info`` in the image topic's namespace; a transport suffix (compressed, theora,
    compressedDepth) belongs to the image topic, not the namespace."""
    from trials.recording.rosbag_read import sibling_info_topic

    for image, info in (("/cam/image_raw", "/cam/camera_info"),
                        ("/cam/image_raw/", "/cam/camera_info"),
                        ("/cam/image_raw/compressed", "/cam/camera_info"),
                        ("/a/b/image_rect/theora", "/a/b/camera_info"),
                        ("/d/depth/compressedDepth", "/d/camera_info"),
                        ("/image", "/camera_info")):
        assert sibling_info_topic(image) == info, image


def test_info_reports_the_topics_a_replay_would_choose() -> None:
    """``loomlab info``'s replay line: the image topic, odometry (else the ``/tf`` of several
    transform topics) and the calibration beside the image topic among several."""
    from trials.recording.rosbag_info import _replay_choice

    reader = _reader(("/front/image_raw/compressed", _ZIP, 10), ("/tf", _TF, 10),
                     ("/tf_static", _TF, 1), ("/back/camera_info", _INFO, 1),
                     ("/front/camera_info", _INFO, 1))
    assert _replay_choice(reader, "b") == {"image_topic": "/front/image_raw/compressed",
                                           "odometry_topic": "/tf",
                                           "camera_info_topic": "/front/camera_info"}
    two = _reader(("/l/image_raw", _IMG, 2), ("/r/image_raw", _IMG, 2), ("/odom", _ODOM, 2),
                  ("/l/camera_info", _INFO, 1), ("/r/camera_info", _INFO, 1))
    r = _replay_choice(two, "b")
    assert r["image_topic"].startswith("2 image topics, choose one with --image-topic")
    assert r["odometry_topic"] == "/odom"
    assert r["camera_info_topic"].startswith("2 camera info topics, choose one with "
                                             "--camera-info-topic")


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1"])
def test_info_names_the_storage_and_a_calibration_without_distortion(tmp_path: Path,
                                                                     kind: str) -> None:
    """A bag written with rosbags' own writer (no simulation): its storage is named by what is
    on disk (a ROS 2 bag folder of .mcap or .db3 files, or a ROS 1 file), the start and duration
    come from the earliest and latest receive times, and a plumb_bob calibration of all-zero
    coefficients is shown as ``none`` while a non-zero one keeps its model."""
    from recording_stream import CAMERA

    out = BagOut(kind, tmp_path / ("run.bag" if kind == "ros1" else "run"))
    out.camera_info("/a/camera_info", 2_000_000_000, CAMERA, frame_id="a")
    out.camera_info("/b/camera_info", 2_500_000_000, CAMERA, frame_id="b",
                    distortion=("plumb_bob", (0.1, -0.02, 0.0, 0.0, 0.0)))
    out.camera_info("/a/camera_info", 3_250_000_000, CAMERA, frame_id="a")
    out.camera_info("/b/camera_info", 3_500_000_000, CAMERA, frame_id="b",
                    distortion=("plumb_bob", (0.1, -0.02, 0.0, 0.0, 0.0)))
    out.close()
    d = describe_bag(out.path)
    assert (d["kind"], d["storage"]) == ({"ros1": "ROS 1 bag"}.get(kind, "ROS 2 bag"),
                                         {"ros1": "rosbag1"}.get(kind, kind))
    assert d["start_s"] == 2.0 and d["duration_s"] == 1.5 and d["messages"] == 4
    cams = {c["topic"]: c for c in d["cameras"]}
    assert cams["/a/camera_info"]["distortion_model"] == "none"
    assert cams["/b/camera_info"]["distortion_model"] == "plumb_bob"
    assert (cams["/a/camera_info"]["width"], cams["/a/camera_info"]["fx"]) == (320, 160.0)
    rates = {t["topic"]: t["rate_hz"] for t in d["topics"]}
    assert rates == {"/a/camera_info": 0.8, "/b/camera_info": 1.0}  # 1 interval in 1.25, 1 s


def test_info_trial_metadata_of_odd_meta_texts(caplog: pytest.LogCaptureFixture) -> None:
    """``/trial/meta`` text that is not a JSON object is left out with a warning; of an object
    only the shown fields are kept, and a world text that is not a string counts 0 characters."""
    from trials.recording.rosbag_info import _trial

    assert _trial("b", None, False) is None
    with caplog.at_level("WARNING", logger="trials.recording.rosbag_info"):
        assert _trial("b", "{not json", False) is None
        assert _trial("b", "[1, 2]", False) is None
    assert len(caplog.records) == 2 and "not a JSON object" in caplog.records[1].getMessage()
    text = json.dumps({"world_name": "w", "seed": 3, "world_text": 5, "extra": 1})
    assert _trial("b", text, True) == {"world_name": "w", "seed": 3, "world_text_chars": 0,
                                       "world_text": ""}
    text = json.dumps({"perception": "vision", "world_text": "ab\u00e9"})
    assert _trial("b", text, False) == {"perception": "vision", "world_text_chars": 3}
