"""Replay of recordings (percepts and commands compared field by field), export, footage."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
import recording_stream as rs

from contract.percept import Percept
from trials.cli.main import main
from trials.recording.diff import ReplayReport
from trials.recording.export import export_csv, export_video
from trials.recording.footage import FootageError, read_camera_yaml, read_odometry_csv
from trials.recording.footage_replay import replay_video
from trials.recording.overrides import apply_overrides, parse_overrides
from trials.recording.reader import RecordingError, open_recording
from trials.recording.replay import replay_recording

SECONDS = 2.5


def yaw_rate_controller(vehicle: str):
    """The synthetic stream commands u = yaw rate; this controller reproduces that."""
    return lambda p: p.yaw_rate


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("replay")
    out = {"png": d / "png.mcap", "jpeg": d / "jpeg.mcap"}
    rs.record(out["png"], SECONDS)
    rs.record(out["jpeg"], SECONDS, frame_format="jpeg", jpeg_quality=70)
    return out


def test_replay_with_unchanged_settings_is_identical(recordings) -> None:
    res = replay_recording(recordings["png"], percept_fn=rs.pixel_percept,
                           controller_factory=yaw_rate_controller)
    r = res.reports["follower"]
    assert r.frames == int(SECONDS * 30)
    assert res.identical and r.identical
    assert r.max_abs_percept == 0.0
    assert r.fields["landmarks.loom"].compared == 3 * r.frames
    assert r.fields["command.cmd_u"].max_abs == 0.0
    assert r.fields["command.cmd_u"].compared == r.frames


def test_replay_with_a_changed_setting_shows_the_difference(recordings) -> None:
    gain = 2e-3

    def changed(rgb: np.ndarray, odo: object) -> Percept:
        p = rs.pixel_percept(rgb, odo)
        mean = float(rgb.astype(np.float64).mean())
        lms = {k: type(lm)(lm.id, lm.bearing, lm.time_to_transit,
                           lm.loom + (gain - 1e-3) * mean, lm.lateral, lm.valid, lm.support,
                           lm.reason) for k, lm in p.landmarks.items()}
        return Percept(p.t, p.speed, p.yaw_rate, lms)

    r = replay_recording(recordings["png"], percept_fn=changed,
                         controller_factory=yaw_rate_controller).reports["follower"]
    frames = [i.rgb for i in rs.stream(SECONDS) if type(i).__name__ == "FrameSample"]
    expected = (gain - 1e-3) * max(float(f.astype(np.float64).mean()) for f in frames)
    loom = r.fields["landmarks.loom"]
    assert not r.identical
    assert loom.max_abs == pytest.approx(expected, rel=1e-9)
    assert loom.differ == loom.compared == 3 * r.frames
    assert r.fields["landmarks.bearing"].differ == 0
    assert r.fields["landmarks.time_to_transit"].max_abs == 0.0
    assert "DIFFERENT" in r.table() and "landmarks.loom" in r.table()


def test_jpeg_frames_replay_close_but_not_exact(recordings) -> None:
    r = replay_recording(recordings["jpeg"], percept_fn=rs.pixel_percept,
                         controller_factory=yaw_rate_controller).reports["follower"]
    loom = r.fields["landmarks.loom"]
    # loom carries 1e-3 * mean pixel value: JPEG moves the mean by well under 10 grey levels
    assert 0.0 < loom.max_abs < 1e-2
    assert r.fields["landmarks.bearing"].max_abs == 0.0


def test_replay_out_writes_a_new_recording(tmp_path: Path, recordings) -> None:
    out = tmp_path / "replayed.mcap"
    res = replay_recording(recordings["png"], percept_fn=rs.pixel_percept,
                           controller_factory=yaw_rate_controller, out=out,
                           frame_format="jpeg")
    assert res.out == out
    rec = open_recording(out)
    meta = rec.require_meta()
    assert rec.complete and meta["perception"] == "replay"
    assert meta["settings"]["replay"]["source"] == str(recordings["png"])
    assert meta["recording"]["frame_format"] == "jpeg"
    assert rec.channels["/follower/percept"].count == int(SECONDS * 30)
    assert rec.summary is not None and rec.summary["metrics"]["replay"]["follower"]["identical"]
    # modes are recorded on change only: the replay's are the source's, none blank between
    modes = [m.data["mode"] for m in rec.messages(["/follower/mode"])]
    source = open_recording(recordings["png"]).messages(["/follower/mode"])
    assert modes == [m.data["mode"] for m in source] == ["u_c[pole]", "u_d[b,c]"]
    # replaying the replay against itself (same percept function) is identical too
    again = replay_recording(out, percept_fn=rs.pixel_percept,
                             controller_factory=yaw_rate_controller)
    assert again.reports["follower"].fields["landmarks.bearing"].max_abs == 0.0


def test_overrides_parse_and_validate() -> None:
    from vision.estimator import EstimatorConfig

    ov = parse_overrides(["vision.tracker.detector.threshold=30", "supervisor.horizon_s=2.5",
                          "vision.tracker.detector.grid=[4, 3]"])
    assert ov == {"vision.tracker.detector.threshold": 30, "supervisor.horizon_s": 2.5,
                  "vision.tracker.detector.grid": [4, 3]}
    cfg = apply_overrides(EstimatorConfig(), {"tracker.detector.threshold": 30,
                                              "tracker.detector.grid": [4, 3]}, "vision")
    assert cfg.tracker.detector.threshold == 30 and cfg.tracker.detector.grid == (4, 3)
    with pytest.raises(ValueError, match="unknown field 'thresh'"):
        apply_overrides(EstimatorConfig(), {"tracker.detector.thresh": 3}, "vision")
    with pytest.raises(ValueError, match="rejected"):
        apply_overrides(EstimatorConfig(), {"tracker.detector.threshold": 999}, "vision")
    with pytest.raises(ValueError, match="KEY.PATH=VALUE"):
        parse_overrides(["threshold"])


def test_report_counts_presence_and_none() -> None:
    from vision.geometry import truth_landmark_percept

    lm = truth_landmark_percept("b", (0, 0), (1, 0), 1.0, (5, 1))
    a = Percept(0.0, 1.0, 0.0, {"b": lm})
    b = Percept(0.0, 1.0, 0.0, {})
    r = ReplayReport("follower")
    r.compare_percepts(a, b)
    r.compare_percepts(a, a)
    assert r.fields["landmarks.presence"].differ == 1
    assert r.fields["landmarks.presence"].compared == 2
    assert r.fields["landmarks.bearing"].compared == 1 and not r.identical


def test_report_tolerance_counts_only_what_lies_beyond_it() -> None:
    """``differ`` counts values that differ by *more* than the tolerance: a difference of
    exactly the tolerance (0.25, exact in binary) is identical, one a step beyond it is not.
    A report of no frame compared nothing and is not called identical."""
    empty = ReplayReport("follower", tolerance=0.25)
    assert not empty.identical and "DIFFERENT" in empty.table()
    at = ReplayReport("follower", tolerance=0.25)
    at.compare_percepts(Percept(0.0, 1.0), Percept(0.0, 1.25))
    assert at.fields["speed"].max_abs == 0.25 and at.fields["speed"].differ == 0
    assert at.identical and at.table().splitlines()[-1] == "IDENTICAL: every field within 0.25"
    beyond = ReplayReport("follower", tolerance=0.25)
    beyond.compare_percepts(Percept(0.0, 1.0), Percept(0.0, math.nextafter(1.25, 2.0)))
    assert beyond.fields["speed"].differ == 1 and not beyond.identical
    assert "DIFFERENT: 1 field(s) differ" in beyond.table()


def test_report_both_valid_column_leaves_out_invalid_placeholders() -> None:
    """``max_abs_valid`` is the largest difference where both percepts are valid: frames where
    either side is invalid (its τ a placeholder) count in ``max_abs`` only."""
    from contract.percept import LandmarkPercept

    def frame(tau_a: float, tau_b: float, valid_a: bool, valid_b: bool) -> tuple[Percept, ...]:
        return tuple(Percept(0.0, 1.0, 0.0, {"b": LandmarkPercept("b", 0.1, tau, 1.0 / tau,
                                                                   valid=ok)})
                     for tau, ok in ((tau_a, valid_a), (tau_b, valid_b)))

    r = ReplayReport("follower")
    r.compare_percepts(*frame(2.0, 2.5, True, True))    # both valid: 0.5
    r.compare_percepts(*frame(3.0, 10.0, False, False))  # both invalid: 7
    r.compare_percepts(*frame(3.0, 6.0, True, False))    # one invalid: 3
    tau = r.fields["landmarks.time_to_transit"]
    assert (tau.max_abs, tau.max_abs_valid, tau.differ, tau.compared) == (7.0, 0.5, 3, 3)
    per = r.per_landmark["b"]["time_to_transit"]
    assert (per.max_abs, per.max_abs_valid) == (7.0, 0.5)
    row = next(line for line in r.table().splitlines()
               if line.startswith("landmarks.time_to_transit"))
    assert row.split()[1:3] == ["7", "0.5"]


def test_odometry_clock_is_the_simulated_wheel_odometrys_clock() -> None:
    """A recording without the odometry's own time gets it back at each 30 Hz tick: the clock
    of robots.odometry.WheelOdometry after the tick's 240 Hz physics steps (a float sum that
    differs from k / 30 in the last bits), also when the ticks start again from 0."""
    from robots.odometry import WheelOdometry
    from trials.recording.ticks import OdometryClock

    clock, odometry = OdometryClock(240.0), WheelOdometry(0.05, 0.3)
    got, want = [], []
    for k in range(1, 301):
        odometry.update_many(0.1, 0.12, 1 / 240, 8)
        got.append(clock(k / 30))
        want.append(odometry.reading.t)
    assert got == want and any(t != k / 30 for k, t in enumerate(want, 1))
    again = WheelOdometry(0.05, 0.3)
    again.update_many(0.1, 0.12, 1 / 240, 40)
    assert clock(5 / 30) == again.reading.t
    assert OdometryClock(0.0)(1.2345) == 1.2345  # real footage: the tick time itself


def test_replay_cli_and_errors(recordings, tmp_path: Path,
                               capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(recordings["png"]), "--set", "vision.nothing=1"])
    assert exc.value.code == 1
    assert "unknown field 'nothing'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["replay", str(recordings["png"]), "--set", "physics_hz=10"])
    assert "only vision.* and supervisor.*" in capsys.readouterr().err
    no_frames = tmp_path / "noframes.mcap"
    from trials.recording.recorder import McapRecorder

    rec = McapRecorder(no_frames)
    rec.start(rs.meta())
    rs.feed(rec, (i for i in rs.stream(0.5) if type(i).__name__ != "FrameSample"))
    rec.close(None)
    with pytest.raises(RecordingError, match="no camera frames"):
        replay_recording(no_frames)


def test_export_video_and_csv(recordings, tmp_path: Path) -> None:
    path = recordings["png"]
    mp4 = tmp_path / "camera.mp4"
    v = export_video(path, mp4)
    assert v.frames == int(SECONDS * 30) and v.fps == 30.0
    reader = imageio.get_reader(str(mp4), format="FFMPEG")
    meta = reader.get_meta_data()
    n = sum(1 for _ in reader)
    reader.close()
    assert n == v.frames and meta["size"] == (320, 240)
    assert meta["codec"] == "h264" and "yuv420p" in meta["pix_fmt"]
    c = export_csv(path, tmp_path / "tables")
    items = list(rs.stream(SECONDS))
    samples = [i for i in items if type(i).__name__ == "VehicleSample"]
    with open(c.trajectory) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(samples) == c.rows["trajectory"]
    assert [float(r["x"]) for r in rows] == [s.x for s in samples]
    assert [float(r["cmd_u"]) for r in rows] == [s.cmd_u for s in samples]
    assert [r["mode"] for r in rows] == [s.mode for s in samples]
    with open(c.percepts) as fh:
        prows = list(csv.DictReader(fh))
    assert len(prows) == 3 * len(samples)  # three landmarks per frame
    first = next(i for i in items if type(i).__name__ == "FrameSample").percept
    assert float(prows[0]["loom"]) == first.landmarks[prows[0]["id"]].loom
    with open(c.switches) as fh:
        assert len(list(csv.DictReader(fh))) == c.rows["switches"] == 1


def test_trajectory_csv_columns_are_the_recorded_samples(recordings, tmp_path: Path) -> None:
    """Every column of trajectory.csv is the field of the stream's vehicle sample it names:
    the true state, the odometry (``odom_*``, which the stream keeps 1 mm off the truth), the
    command and the saturation flag as 0/1."""
    c = export_csv(recordings["png"], tmp_path / "tables")
    samples = [i for i in rs.stream(SECONDS) if type(i).__name__ == "VehicleSample"]
    with open(c.trajectory, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(samples)
    fields = {"t": "t", "x": "x", "y": "y", "theta": "theta", "v": "v", "omega": "omega",
              "odom_x": "odom_x", "odom_y": "odom_y", "odom_theta": "odom_theta",
              "odom_v": "odom_v", "odom_omega": "odom_omega", "cmd_v": "cmd_v",
              "cmd_u": "cmd_u", "wheel_left": "wheel_left", "wheel_right": "wheel_right"}
    for row, s in zip(rows, samples, strict=True):
        assert {k: float(row[k]) for k in fields} == {k: getattr(s, a) for k, a in
                                                       fields.items()}
        assert (row["vehicle"], row["saturated"], row["mode"]) == (s.vehicle,
                                                                   str(int(s.saturated)),
                                                                   s.mode)
    assert any(s.saturated for s in samples) and not all(s.saturated for s in samples)
    assert all(float(r["odom_x"]) != float(r["x"]) for r in rows)


@pytest.mark.parametrize(("mount", "yaw_deg", "bearings"), [
    ("forward", 0.0, (0.3, -0.55)), ("left", 90.0, (math.pi / 2 + 0.2, math.pi / 2 - 0.45))])
def test_overlay_lines_stand_where_the_camera_sees_the_landmarks(mount: str, yaw_deg: float,
                                                                 bearings: tuple) -> None:
    """The exported video's line of a landmark stands in the image column where OpenCV's
    pinhole projection puts a point at that bearing (left positive) for the camera's heading;
    a landmark behind a side camera's view (straight ahead of the rover) gets no line."""
    import cv2

    from contract.percept import LandmarkPercept
    from trials.recording.export import draw_percept_overlay
    from trials.sim.stream import CameraInfo

    cam = CameraInfo(320, 240, 160.0, 150.0, 161.5, 119.5, mount, 30.0, (0.2, 0.0, 0.15),
                     yaw_deg)
    lms = {f"l{k}": LandmarkPercept(f"l{k}", b, 2.0 + k, 1 / (2.0 + k), support=3)
           for k, b in enumerate(bearings)}
    if mount != "forward":
        lms["ahead"] = LandmarkPercept("ahead", 0.0, 2.0, 0.5, support=3)
    img = draw_percept_overlay(np.zeros((240, 320, 3), np.uint8), Percept(1.0, 1.0, 0.0, lms),
                               cam)
    # a point 4 m away at each bearing, in the optical frame (x right, y down, z along the
    # axis) of a level camera looking along yaw_deg
    psi = math.radians(yaw_deg)
    ahead, left = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi),
                                                                       math.cos(psi)])
    points = np.array([[-(p @ left), 0.0, p @ ahead] for p in
                       (4.0 * np.array([math.cos(b), math.sin(b)]) for b in bearings)])
    k = np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])
    uv, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), k, None)
    bottom = img[-1, :, 1].astype(int)  # the green lines of measured landmarks
    peaks = [i for i in range(1, 319) if bottom[i] > 60 and bottom[i] >= bottom[i - 1]
             and bottom[i] >= bottom[i + 1]]
    assert peaks == sorted(int(round(u)) for u in uv[:, 0, 0])


def test_export_cli(recordings, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["export", str(recordings["jpeg"]), "--csv", str(tmp_path / "t")]) == 0
    assert "trajectory.csv" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["export", str(recordings["jpeg"])])
    assert "nothing to do" in capsys.readouterr().err


# -- real footage ------------------------------------------------------------------------------

CAMERA_YAML = """\
image_width: 320
image_height: 240
camera_name: front
camera_matrix:
  rows: 3
  cols: 3
  data: [160.0, 0.0, 159.5, 0.0, 160.0, 119.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
mount: forward
offset_m: [0.2, 0.0, 0.15]
"""


@pytest.fixture(scope="module")
def footage(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("footage")
    video = d / "run.mp4"
    frames = [i.rgb for i in rs.stream(1.0) if type(i).__name__ == "FrameSample"]
    w = imageio.get_writer(str(video), fps=30, codec="libx264", pixelformat="yuv420p",
                           ffmpeg_log_level="error", macro_block_size=16)
    for f in frames:
        w.append_data(f)
    w.close()
    odo = d / "odom.csv"
    with open(odo, "w") as fh:
        fh.write("t,v,omega,x,y,theta\n")
        for k in range(61):  # 2 s at 30 Hz: covers the 1 s of video from t0 = 100 s
            t = 100.0 + k / 30
            fh.write(f"{t},1.0,0.1,{k / 30},0.0,{0.1 * k / 30}\n")
    cam = d / "camera.yaml"
    cam.write_text(CAMERA_YAML)
    return {"video": video, "odometry": odo, "camera": cam, "dir": d}


def test_camera_and_odometry_files_are_read_and_validated(footage, tmp_path: Path) -> None:
    cam = read_camera_yaml(footage["camera"])
    assert (cam.info.width, cam.info.fx, cam.info.cy) == (320, 160.0, 119.5)
    assert cam.distortion_model == "plumb_bob" and not cam.distorted
    table = read_odometry_csv(footage["odometry"])
    assert table.has_pose and len(table.t) == 61
    at = table.at(100.5)
    assert at is not None and at["theta"] == pytest.approx(0.05, abs=1e-12)
    assert table.at(99.0) is None
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_width: 320\nimage_height: 240\n")
    with pytest.raises(FootageError, match="bad.yaml: missing key 'camera_matrix'"):
        read_camera_yaml(bad)
    bad.write_text(CAMERA_YAML.replace("[160.0, 0.0, 159.5,", "[160.0, 0.0,"))
    with pytest.raises(FootageError, match="camera_matrix must have 9 numbers"):
        read_camera_yaml(bad)
    csv_bad = tmp_path / "bad.csv"
    csv_bad.write_text("t,v,omega\n0,1,0\n0.1,1,0\n0.1,1,0\n")
    with pytest.raises(FootageError, match="row 4: t must increase"):
        read_odometry_csv(csv_bad)
    csv_bad.write_text("t,v\n0,1\n1,1\n")
    with pytest.raises(FootageError, match="missing column 'omega'"):
        read_odometry_csv(csv_bad)
    csv_bad.write_text("t,v,omega\n0,1,0\n1,x,0\n")
    with pytest.raises(FootageError, match="row 3, column 'v': not a number"):
        read_odometry_csv(csv_bad)
    # without a pose column the pose is integrated along exact arcs
    csv_ok = tmp_path / "arc.csv"
    csv_ok.write_text("t,v,omega\n" + "".join(f"{k * 0.1},1.0,0.5\n" for k in range(11)))
    arc = read_odometry_csv(csv_ok)
    assert arc.x[-1] == pytest.approx(math.sin(0.5) / 0.5, abs=1e-12)
    assert arc.theta[-1] == pytest.approx(0.5, abs=1e-12)


def test_odometry_without_a_pose_holds_each_reading_until_the_next(tmp_path: Path) -> None:
    """Readings that change: each row's v and omega drive the exact arc to the next row's time
    (2 m straight, then a quarter circle of radius 2/pi m to the left); the last row's rates
    move nothing (closed forms)."""
    path = tmp_path / "steps.csv"
    path.write_text(f"t,v,omega\n10,2.0,0.0\n11,1.0,{math.pi / 2!r}\n12,3.0,-1.0\n")
    table = read_odometry_csv(path)
    r = 2 / math.pi
    np.testing.assert_allclose(table.x, [0.0, 2.0, 2.0 + r], atol=1e-12)
    np.testing.assert_allclose(table.y, [0.0, 0.0, r], atol=1e-12)
    np.testing.assert_allclose(table.theta, [0.0, 0.0, math.pi / 2], atol=1e-12)
    assert table.at(10.5)["x"] == pytest.approx(1.0, abs=1e-12)  # interpolated between rows


def test_real_footage_to_csv_and_mcap(footage, capsys: pytest.CaptureFixture) -> None:
    seen: list[tuple[float, float]] = []

    def fn(rgb: np.ndarray, odo: object) -> Percept:
        seen.append((odo.t, odo.theta))  # type: ignore[attr-defined]
        return rs.pixel_percept(rgb, odo)

    out_csv = footage["dir"] / "percepts.csv"
    res = replay_video(footage["video"], footage["odometry"], footage["camera"], out_csv,
                       percept_fn=fn)
    assert res.frames == 30 and res.skipped == 0 and res.fps == 30.0
    assert seen[0][0] == 100.0 and seen[-1][0] == pytest.approx(100.0 + 29 / 30)
    assert seen[15][1] == pytest.approx(0.1 * 15 / 30, abs=1e-12)
    with open(out_csv) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * 30 and {r["id"] for r in rows} == set(rs.LANDMARKS)
    # the default estimator on the same video, to MCAP
    out_mcap = footage["dir"] / "percepts.mcap"
    res = replay_video(footage["video"], footage["odometry"], footage["camera"], out_mcap)
    rec = open_recording(out_mcap)
    assert rec.complete and rec.channels["/rover/percept"].count == 30
    assert rec.channels["/rover/camera/image"].count == 30
    odo = [m.data for m in rec.messages(["/rover/odometry"])]
    assert odo[0]["truth"] is None and odo[0]["t"] == 100.0
    # each frame's odometry is the CSV's at its time (written as x = k / 30 m, y = 0,
    # theta = 0.1 k / 30 rad, v = 1 m/s, omega = 0.1 rad/s), in the recording, in its CSV
    # export and in its ROS 2 export (read with rosbags)
    want = [{"x": i / 30, "y": 0.0, "theta": 0.1 * i / 30, "v": 1.0, "omega": 0.1}
            for i in range(30)]
    assert [{k: pytest.approx(v, abs=1e-9) for k, v in o["odometry"].items()}
            for o in odo] == want
    tables = export_csv(out_mcap, footage["dir"] / "tables")
    with open(tables.trajectory, newline="") as fh:
        got = [{k: float(r[f"odom_{k}"]) for k in want[0]} for r in csv.DictReader(fh)]
    assert [{k: pytest.approx(v, abs=1e-9) for k, v in g.items()} for g in got] == want
    from rosbags.highlevel import AnyReader

    from trials.recording.ros2_export import export_ros2

    bag = export_ros2(open_recording(out_mcap), footage["dir"] / "bag")
    with AnyReader([bag]) as reader:
        cons = [c for c in reader.connections if c.topic == "/rover/odom"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(cons)]
    assert [(m.pose.pose.position.x, m.twist.twist.linear.x, m.twist.twist.angular.z)
            for m in msgs] == [(pytest.approx(w["x"], abs=1e-9), 1.0, pytest.approx(0.1))
                               for w in want]
    # info describes it as a replay of one rover
    assert main(["info", str(out_mcap), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["meta"]["perception"] == "replay" and d["meta"]["vehicles"] == ["rover"]


def test_real_footage_with_a_landmarks_file(footage, tmp_path: Path) -> None:
    """A video replayed with the corridor's landmarks as a landmarks file gives the percepts
    its world file gives."""
    from contract.percept import percept_to_dict
    from worlds.loader import load_world

    lms = tmp_path / "lm.csv"
    lms.write_text("id,x,y,radius\n" + "".join(
        f"{lm.id},{lm.position[0]!r},{lm.position[1]!r},{lm.radius!r}\n"
        for lm in load_world("bamberger-corridor").landmarks))
    args = (footage["video"], footage["odometry"], footage["camera"])
    a = replay_video(*args, tmp_path / "a.csv", world="bamberger-corridor")
    b = replay_video(*args, tmp_path / "b.csv", landmarks=lms)
    assert a.frames == b.frames == 30 and a.percepts[0].landmarks
    assert [percept_to_dict(p) for p in a.percepts] == [percept_to_dict(p) for p in b.percepts]


def test_real_footage_cli(footage, capsys: pytest.CaptureFixture) -> None:
    out = footage["dir"] / "cli.csv"
    assert main(["replay", "--video", str(footage["video"]), "--odometry",
                 str(footage["odometry"]), "--camera", str(footage["camera"]), "--out",
                 str(out), "--t0", "101.61"]) == 0
    assert "replayed 12 frames at 30 fps (18 outside" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["replay", "--video", str(footage["video"]), "--out", str(out)])
    assert "--video needs --odometry, --camera" in capsys.readouterr().err


@pytest.mark.parametrize("recorded, noted", [("truth", True), ("blind", True), ("vision", False),
                                             ("mymodule:factory", False)])
def test_a_difference_from_percepts_not_made_from_the_frames_is_called_expected(
        recorded: str, noted: bool) -> None:
    from trials.recording.diff import ReplayReport

    report = ReplayReport("follower", recorded_perception=recorded)
    report.compare_percepts(Percept(0.0, 1.0, 0.0, {}), Percept(0.0, 0.9, 0.0, {}))
    table = report.table()
    assert "DIFFERENT" in table
    assert ("(expected: this recording's percepts came from" in table) is noted
    same = ReplayReport("follower", recorded_perception=recorded)
    same.compare_percepts(Percept(0.0, 1.0, 0.0, {}), Percept(0.0, 1.0, 0.0, {}))
    assert "IDENTICAL" in same.table() and "expected" not in same.table()
