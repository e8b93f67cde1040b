"""Genuine ROS 1 bags: a simulated run written by ROS 1's own ``rosbag`` library (Debian's
python3-rosbag with genuine ``sensor_msgs`` and ``nav_msgs`` messages; chunks uncompressed, lz4
and bz2) replays to the trial's percepts as the bags that ``rosbags`` writes do
(tests/test_rosbag.py, the same checks), and ``loomlab info`` lists what that library reads in
them.

ROS 1's library runs under Debian's system interpreter, not the project's virtualenv:
tests/ros1_native_writer.py is run with ``$LOOMLAB_ROS1_PYTHON`` (default ``/usr/bin/python3``)
on the frames and odometry this module puts in a directory (raw RGB, and JPEG and PNG encoded
here with OpenCV as tests/rosbag_helpers.py encodes them). Without those packages the tests
skip, saying so; .ci/run installs them.

The uncompressed and the lz4 bag carry every kind of frame (raw rgb8, JPEG, PNG), each on its
own topic, and each kind is replayed. bz2 costs about 0.1 s per MB to read back (and a
replay reads the bag twice: stamps, odometry and calibration, then the frames), so the bz2 bag
of the fast tests carries the JPEG frames only (2.4 MB), and the replays of a bz2 bag with
every kind (33 MB) are ``slow``; what the compressed bags read to is also checked message by
message against the uncompressed one.
"""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbag_helpers import (
    WORLD,
    Run,
    assert_replayed,
    encode,
    ns_of,
)
from rosbags.highlevel import AnyReader

from trials.cli.main import main
from trials.recording.rosbag_read import is_ros_bag
from trials.recording.rosbag_replay import replay_bag

ROS1_PYTHON = os.environ.get("LOOMLAB_ROS1_PYTHON", "/usr/bin/python3")
WRITER = Path(__file__).with_name("ros1_native_writer.py")
PACKAGES = "python3-rosbag python3-sensor-msgs python3-nav-msgs"
#: the image topic the writer puts each kind of frame on
IMAGE_TOPICS = {"rgb8": "/camera/image_raw", "jpeg": "/camera/image_raw/compressed",
                "png": "/camera/image_png/compressed"}
TYPES = {"/odom": "nav_msgs/Odometry", "/camera/image_raw": "sensor_msgs/Image",
         "/camera/image_raw/compressed": "sensor_msgs/CompressedImage",
         "/camera/image_png/compressed": "sensor_msgs/CompressedImage",
         "/camera/camera_info": "sensor_msgs/CameraInfo", "/robot_description": "std_msgs/String"}
ALL = ("rgb8", "jpeg", "png")
#: the bags: name -> (chunk compression, the kinds of frames it carries)
BAGS = {"none": ("none", ALL), "lz4": ("lz4", ALL), "bz2-jpeg": ("bz2", ("jpeg",)),
        "bz2": ("bz2", ALL)}
FAST = ("none", "lz4", "bz2-jpeg")


def _system_python(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """``ROS1_PYTHON -I ARGS``: isolated (no PYTHONPATH, so nothing of the project or its
    virtualenv), with the system's dist-packages."""
    return subprocess.run([ROS1_PYTHON, "-I", *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def _missing(modules: str) -> str | None:
    """Why ``ROS1_PYTHON`` cannot import ``modules``, or None when it can."""
    try:
        p = _system_python("-c", f"import {modules}", timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{ROS1_PYTHON} does not run ({exc})"
    if p.returncode == 0:
        return None
    last = (p.stderr.strip().splitlines() or [f"exit status {p.returncode}"])[-1]
    return f"{ROS1_PYTHON} cannot import {modules} ({last})"


@pytest.fixture(scope="session", autouse=True)
def ros1() -> set[str]:
    """The chunk compressions ROS 1's library writes here; skips every test of the module
    (before the simulated run) when it is not installed."""
    why = _missing("rosbag, sensor_msgs.msg, nav_msgs.msg")
    if why is not None:
        pytest.skip(f"genuine ROS 1 bags need Debian's {PACKAGES} for {ROS1_PYTHON} "
                    f"(or set LOOMLAB_ROS1_PYTHON): {why}")
    return {"none", "bz2"} | ({"lz4"} if _missing("roslz4") is None else set())


def _inputs(run: Run, directory: Path) -> int:
    """The run as the writer's input: run.json and per frame K.rgb, K.jpg, K.png. Returns the
    number of frames."""
    directory.mkdir()
    cam = run.meta.cameras["follower"]
    frames = {ns_of(f.t): f for f in run.frames if f.vehicle == "follower"}
    ticks: list[dict[str, Any]] = []
    k = 0
    for s in run.samples:
        if s.vehicle != "follower":
            continue
        ns = ns_of(s.t)
        f = frames.get(ns)
        if f is not None:
            assert f.rgb.shape == (cam.height, cam.width, 3) and f.rgb.dtype == np.uint8
            (directory / f"{k}.rgb").write_bytes(np.ascontiguousarray(f.rgb).tobytes())
            (directory / f"{k}.jpg").write_bytes(encode(f.rgb, "jpeg").tobytes())
            (directory / f"{k}.png").write_bytes(encode(f.rgb, "png").tobytes())
        ticks.append({"ns": ns, "odom": [s.odom_x, s.odom_y, s.odom_theta, s.odom_v,
                                         s.odom_omega], "frame": None if f is None else k})
        k += f is not None
    camera = {"width": cam.width, "height": cam.height, "fx": cam.fx, "fy": cam.fy,
              "cx": cam.cx, "cy": cam.cy}
    (directory / "run.json").write_text(json.dumps(
        {"camera": camera, "ticks": ticks, "robot_description": '<robot name="rover"/>'}))
    return k


@pytest.fixture(scope="module")
def genuine(ros1: set[str], sim, tmp_path_factory: pytest.TempPathFactory
            ) -> Callable[[str], tuple[Path, dict[str, Any]]]:
    """``genuine(name)``: the bag ``name`` of BAGS as ROS 1's library wrote it, and what that
    library reads in it; the fast bags are written together on first use, the others alone."""
    run, _ = sim
    d = tmp_path_factory.mktemp("ros1")
    assert _inputs(run, d / "in") == len(run.frames)
    written: dict[str, tuple[Path, dict[str, Any]]] = {}

    def write(names: list[str]) -> None:
        args = [a for n in names
                for a in ("--bag", str(d / f"{n}.bag"), BAGS[n][0], ",".join(BAGS[n][1]))]
        p = _system_python(str(WRITER), str(d / "in"), *args)
        assert p.returncode == 0, p.stderr
        out = json.loads(p.stdout)
        written.update({n: (d / f"{n}.bag", out[str(d / f"{n}.bag")]) for n in names})

    def get(name: str) -> tuple[Path, dict[str, Any]]:
        compression = BAGS[name][0]
        if compression not in ros1:
            pytest.skip(f"{ROS1_PYTHON} has no roslz4 (Debian's python3-roslz4): no lz4 chunks")
        if name not in written:
            write([n for n in FAST if BAGS[n][0] in ros1] if name in FAST else [name])
        return written[name]

    return get


def _read(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> (receive time ns, serialized message) in bag order, read with rosbags."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([bag]) as reader:
        for con, ns, raw in reader.messages():
            out.setdefault(con.topic, []).append((ns, bytes(raw)))
    return out


@pytest.mark.parametrize("name", FAST)
def test_the_writer_wrote_what_it_was_given(sim, genuine, name: str) -> None:
    """The reference itself: ROS 1's library reads back every topic at its count, in chunks
    of the compression asked for."""
    run, _ = sim
    n = len(run.frames)
    bag, info = genuine(name)
    compression, images = BAGS[name]
    assert info["compression"] == compression and bag.stat().st_size > 0
    assert info["chunks"] > 2  # the frames do not fit in one chunk
    if compression != "none":
        assert info["compressed"] < info["uncompressed"]
    expected = {t: k for t, k in TYPES.items()
                if t not in IMAGE_TOPICS.values() or t in (IMAGE_TOPICS[i] for i in images)}
    topics = {t: (v["type"], v["messages"], v["connections"])
              for t, v in info["topics"].items()}
    assert topics == {t: (k, 1 if t == "/robot_description" else n, 1)
                      for t, k in expected.items()}
    assert info["messages"] == (2 + len(images)) * n + 1
    assert (info["start_s"], info["end_s"]) == pytest.approx((run.samples[0].t,
                                                              run.samples[-1].t), abs=1e-9)


@pytest.mark.parametrize("name", ["lz4", "bz2-jpeg"])
def test_compressed_chunks_read_as_the_uncompressed_bag(genuine, name: str) -> None:
    """rosbags reads the same messages, byte for byte and at the same receive times, out of
    the lz4 and bz2 chunks as out of the uncompressed bag ROS 1's library wrote of the run."""
    plain = _read(genuine("none")[0])
    packed = _read(genuine(name)[0])
    assert packed.keys() <= plain.keys() and "/odom" in packed
    for topic, msgs in packed.items():
        assert msgs == plain[topic], topic


def _replay(run: Run, bag: Path, images: str, out: Path) -> None:
    """As tests/test_rosbag.py's replays of the bags rosbags writes: raw rgb8 and PNG frames
    give the trial's percepts, JPEG frames stay within the same bounds."""
    assert_replayed(run, replay_bag(bag, out, world=WORLD, image_topic=IMAGE_TOPICS[images]),
                    images)
    assert out.read_text().startswith("t,frame,speed,yaw_rate,kind,id")


@pytest.mark.parametrize(("name", "images"), [
    *((n, i) for n in ("none", "lz4") for i in ALL), ("bz2-jpeg", "jpeg"),
    *(pytest.param("bz2", i, marks=pytest.mark.slow) for i in ALL)])
def test_genuine_ros1_bag_replays_to_the_trial_percepts(sim, genuine, tmp_path: Path,
                                                        name: str, images: str) -> None:
    _replay(sim[0], genuine(name)[0], images, tmp_path / "percepts.csv")


@pytest.mark.parametrize("name", FAST)
def test_info_lists_what_ros1s_library_reads(genuine, name: str,
                                             capsys: pytest.CaptureFixture) -> None:
    bag, info = genuine(name)
    assert is_ros_bag(bag)
    assert main(["info", str(bag), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["kind"], d["storage"]) == ("ROS 1 bag", "rosbag1")
    assert d["messages"] == info["messages"]
    assert d["start_s"] == pytest.approx(info["start_s"], abs=1e-9)
    assert d["duration_s"] == pytest.approx(info["end_s"] - info["start_s"], abs=1e-9)
    ours = {t["topic"]: (t["type"], t["messages"]) for t in d["topics"]}
    assert ours == {t: (v["type"], v["messages"]) for t, v in info["topics"].items()}
    for t in d["topics"]:
        # ROS 1's library: 1 / the median period; loomlab: (n - 1) / span (evenly spaced here)
        freq = info["topics"][t["topic"]]["frequency"]
        assert t["rate_hz"] == (0.0 if freq is None else pytest.approx(freq, abs=1e-3))
    assert main(["info", str(bag)]) == 0
    text = capsys.readouterr().out
    assert "ROS 1 bag (rosbag1 storage)" in text and "/robot_description" in text
