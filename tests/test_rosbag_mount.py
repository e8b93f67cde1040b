"""The camera mount of a ROS bag from its ``/tf_static`` (trials.recording.rosbag_mount).

The chains are written as a robot description publishes them (REP 103 / 120): a ground frame
``base_footprint``, ``base_link`` above it, a ``camera_link`` with x along the optical axis and
the optical frame below it, turned by ROS's fixed optical rotation (the quaternion
``(-0.5, 0.5, -0.5, 0.5)``: ``static_transform_publisher 0 0 0 -1.5708 0 -1.5708``). The
expected mounts are worked out by hand from the numbers written, and a trial whose camera sits
off the default mount is the end-to-end reference: a bag of it replays to its percepts exactly
with the chain, and not without it.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbag_helpers import assert_exact, bag_path, simulate, tau_differences, write_run

from robots.camera_model import CameraMount
from trials.cli.main import main
from trials.recording.rosbag_info import describe_bag
from trials.recording.rosbag_mount import StaticTransforms
from trials.recording.rosbag_read import BagError
from trials.recording.rosbag_replay import replay_bag

OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)  # camera_link (x ahead) -> optical (z ahead, x right)
LEVEL = (0.0, 0.0, 0.0, 1.0)
#: the trial's camera, away from the default (forward, (0.20, 0, 0.15), level)
MOUNT = CameraMount("forward", (0.12, 0.03, 0.22), 6.0)


def q_about(axis: str, deg: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by ``deg`` about the x, y or z axis."""
    h = math.radians(deg) / 2.0
    v = [0.0, 0.0, 0.0]
    v["xyz".index(axis)] = math.sin(h)
    return (v[0], v[1], v[2], math.cos(h))


def tf_msg(*transforms: tuple[str, str, tuple[float, ...], tuple[float, ...]]) -> NS:
    return NS(transforms=[
        NS(header=NS(frame_id=parent), child_frame_id=child,
           transform=NS(translation=NS(x=xyz[0], y=xyz[1], z=xyz[2]),
                        rotation=NS(x=q[0], y=q[1], z=q[2], w=q[3])))
        for parent, child, xyz, q in transforms])


def robot(camera_q: tuple[float, ...], prefix: str = "") -> StaticTransforms:
    """base_footprint -> base_link (0.05 up) -> camera_link (0.15 ahead, 0.02 right, 0.10 up,
    turned by ``camera_q``) -> camera_optical_frame."""
    st = StaticTransforms()
    st.add(tf_msg((f"{prefix}base_footprint", f"{prefix}base_link", (0, 0, 0.05), LEVEL)))
    st.add(tf_msg((f"{prefix}base_link", f"{prefix}camera_link", (0.15, -0.02, 0.10), camera_q),
                  (f"{prefix}camera_link", f"{prefix}camera_optical_frame", (0, 0, 0),
                   OPTICAL_Q)))
    return st


def test_forward_camera_pitched_down() -> None:
    # a rotation of +10 deg about y turns camera_link's x axis 10 deg below the horizontal
    m = robot(q_about("y", 10.0)).mount("camera_optical_frame", "base_link")
    assert m is not None and m.kind == "forward" and m.yaw_deg == 0.0
    assert m.offset_m == pytest.approx((0.15, -0.02, 0.15), abs=1e-12)
    assert m.pitch_deg == pytest.approx(10.0, abs=1e-9)
    assert (m.body_frame, m.camera_frame) == ("base_footprint", "camera_optical_frame")


def test_ros1_slashes_namespaces_and_side_cameras() -> None:
    left = robot(q_about("z", 90.0), prefix="/rover/").mount("/rover/camera_optical_frame")
    assert left is not None and (left.kind, left.yaw_deg) == ("left", 90.0)
    assert left.body_frame == "rover/base_footprint" and left.pitch_deg == pytest.approx(0.0)
    right = robot(q_about("z", -90.0)).mount("camera_optical_frame")
    assert right is not None and right.kind == "right"
    # turned 4 deg left and rolled 20 deg (left side up): a forward camera, both kept; 30 deg
    # right of the left camera's axis is a left camera; 45 deg off every axis, or a 50 deg
    # roll, is refused
    turned = robot(q_about("z", 4.0)).mount("camera_optical_frame")
    assert (turned.kind, turned.roll_deg) == ("forward", 0.0)
    assert turned.yaw_deg == pytest.approx(4.0, abs=1e-9)
    assert "yaw offset 4.00 deg" in turned.describe()
    rolled = robot(q_about("x", 20.0)).mount("camera_optical_frame")
    assert (rolled.kind, rolled.yaw_deg) == ("forward", 0.0)
    assert rolled.roll_deg == pytest.approx(20.0, abs=1e-9)
    assert rolled.pitch_deg == pytest.approx(0.0, abs=1e-9)
    left60 = robot(q_about("z", 60.0)).mount("camera_optical_frame")
    assert left60.kind == "left" and left60.yaw_offset_deg == pytest.approx(-30.0, abs=1e-9)
    with pytest.raises(BagError, match=r"looks 45\.0 deg from ahead"):
        robot(q_about("z", 45.0)).mount("camera_optical_frame")
    with pytest.raises(BagError, match=r"rolled 50\.0 deg"):
        robot(q_about("x", 50.0)).mount("camera_optical_frame")
    # images stamped in camera_link (x ahead, not an optical frame) look straight up
    with pytest.raises(BagError, match="optical frame"):
        robot(LEVEL).mount("camera_link")


def test_body_frame_choice_and_missing_chains(caplog: pytest.LogCaptureFixture) -> None:
    st = StaticTransforms()
    st.add(tf_msg(("chassis", "cam", (0.3, 0.0, 0.2), OPTICAL_Q),
                  ("base_link", "chassis", (0.1, 0.0, 0.0), LEVEL)))
    with caplog.at_level(logging.INFO):
        # no base_footprint: the odometry's child frame, else base_link
        assert st.mount("cam", "chassis").offset_m == pytest.approx((0.3, 0.0, 0.2))
        assert st.mount("cam").offset_m == pytest.approx((0.4, 0.0, 0.2))
    assert "height is taken above base_link" in caplog.text
    assert st.mount("other_camera") is None and st.mount("") is None
    assert StaticTransforms().mount("cam", "base_link") is None


@pytest.fixture(scope="module")
def mounted(tmp_path_factory: pytest.TempPathFactory):
    return simulate(tmp_path_factory.mktemp("mounted") / "trial_bag", MOUNT)


def _chain() -> list[tuple[str, str, tuple[float, ...], tuple[float, ...]]]:
    """MOUNT as a robot description writes it: camera_link 0.12 ahead, 0.03 left, 0.17 above
    base_link (0.05 above the ground), pitched 6 deg down; the optical frame below it."""
    return [("base_footprint", "base_link", (0.0, 0.0, 0.05), LEVEL),
            ("base_link", "camera_link", (0.12, 0.03, 0.17), q_about("y", 6.0)),
            ("camera_link", "camera_optical_frame", (0.0, 0.0, 0.0), OPTICAL_Q)]


def test_loomlab_bag_of_a_mounted_camera_replays_exactly(mounted, tmp_path: Path) -> None:
    run, bag = mounted
    res = replay_bag(bag, tmp_path / "p.csv", world="bamberger-corridor")
    assert res.camera_mount.startswith("forward at (0.120, 0.030, 0.220) m, pitch 6.00 deg")
    assert_exact(run, res.percepts)


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_static_chain_gives_the_mount(mounted, tmp_path: Path, kind: str,
                                      capsys: pytest.CaptureFixture) -> None:
    run, _ = mounted
    with_chain = write_run(kind, bag_path(kind, tmp_path, "chain"), run, "png",
                           frame_id="camera_optical_frame", static=_chain())
    res_chain = replay_bag(with_chain, tmp_path / "a.csv", world="bamberger-corridor")
    assert "(/tf_static: base_footprint -> camera_optical_frame)" in res_chain.camera_mount
    assert_exact(run, res_chain.percepts)
    # the cause: the same frames without the chain replay at the default mount, and differ
    bare = write_run(kind, bag_path(kind, tmp_path, "bare"), run, "png",
                     frame_id="camera_optical_frame")
    res = replay_bag(bare, tmp_path / "b.csv", world="bamberger-corridor")
    assert res.camera_mount.startswith("default: forward at (0.200, 0.000, 0.150) m")
    rel, _, _ = tau_differences(run, res.percepts)
    assert float(np.median(rel)) > 0.05
    # the command line says which mount it used, and `info` which it would use
    assert main(["replay", "--bag", str(with_chain), "--out", str(tmp_path / "c.csv"),
                 "--world", "bamberger-corridor"]) == 0
    assert "mount forward at (0.120, 0.030, 0.220) m, pitch 6.00 deg" in capsys.readouterr().out
    (cam,) = describe_bag(with_chain)["cameras"]
    assert cam == {"topic": "/camera/camera_info", "frame_id": "camera_optical_frame",
                   "width": 320, "height": 240, "fx": pytest.approx(160.0),
                   "fy": pytest.approx(160.0), "distortion_model": "none",
                   "mount": res_chain.camera_mount}
    assert main(["info", str(bare)]) == 0
    assert "mount:     default: forward at (0.200, 0.000, 0.150) m" in capsys.readouterr().out


def test_unsupported_mount_is_one_line(mounted, tmp_path: Path,
                                       capsys: pytest.CaptureFixture) -> None:
    run, _ = mounted
    chain = _chain()
    chain[1] = ("base_link", "camera_link", (0.12, 0.03, 0.17), q_about("z", 135.0))
    bag = write_run("mcap", tmp_path / "yawed", run, "png", frame_id="camera_optical_frame",
                    static=chain)
    out = tmp_path / "p.csv"
    with pytest.raises(SystemExit) as exc:
        main(["replay", "--bag", str(bag), "--out", str(out)])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("loomlab replay: error: "), err
    assert "looks 135.0 deg from ahead" in err and str(bag) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["yawed"]  # nothing written
    assert describe_bag(bag)["cameras"][0]["mount"].startswith("refused: /tf_static: ")


#: a camera as real robots carry one: off the default place, pitched, turned 8 deg left of
#: ahead and rolled 4 deg (left side up)
TURNED = CameraMount("forward", (0.12, 0.03, 0.22), 6.0, yaw_offset_deg=8.0, roll_deg=4.0)


@pytest.fixture(scope="module")
def turned(tmp_path_factory: pytest.TempPathFactory):
    return simulate(tmp_path_factory.mktemp("turned") / "trial_bag", TURNED)


def _turned_chain(rpy_deg: tuple[float, float, float]
                  ) -> list[tuple[str, str, tuple[float, ...], tuple[float, ...]]]:
    """TURNED as a robot description writes it, the camera link turned by the URDF roll,
    pitch and yaw ``rpy_deg`` (scipy's fixed-axis ``xyz`` Euler angles)."""
    from scipy.spatial.transform import Rotation

    q = tuple(Rotation.from_euler("xyz", rpy_deg, degrees=True).as_quat())
    return [("base_footprint", "base_link", (0.0, 0.0, 0.05), LEVEL),
            ("base_link", "camera_link", (0.12, 0.03, 0.17), q),
            ("camera_link", "camera_optical_frame", (0.0, 0.0, 0.0), OPTICAL_Q)]


def test_a_turned_and_rolled_camera_replays_exactly(turned, tmp_path: Path) -> None:
    run, own = turned
    # loomlab's own bag of the trial: its /tf_static carries the turn and the roll
    res = replay_bag(own, tmp_path / "own.csv", world="bamberger-corridor")
    assert "pitch 6.00 deg, yaw offset 8.00 deg, roll 4.00 deg" in res.camera_mount
    assert_exact(run, res.percepts)
    # a robot description's chain of the same camera, built with scipy's Euler angles
    bag = write_run("mcap", tmp_path / "chain", run, "png", frame_id="camera_optical_frame",
                    static=_turned_chain((4.0, 6.0, 8.0)))
    res = replay_bag(bag, tmp_path / "chain.csv", world="bamberger-corridor")
    assert res.camera_mount.startswith(
        "forward at (0.120, 0.030, 0.220) m, pitch 6.00 deg, yaw offset 8.00 deg, roll 4.00 deg")
    assert_exact(run, res.percepts)
    # the cause: the same frames replayed as a square camera (the turn and the roll left out,
    # as loomlab did before it modelled them) measure the landmarks differently
    square = write_run("mcap", tmp_path / "square", run, "png",
                       frame_id="camera_optical_frame", static=_turned_chain((0.0, 6.0, 0.0)))
    res = replay_bag(square, tmp_path / "square.csv", world="bamberger-corridor")
    assert res.camera_mount.startswith("forward at (0.120, 0.030, 0.220) m, pitch 6.00 deg (")
    rel, n_trial, n_replay = tau_differences(run, res.percepts)
    assert n_replay < 0.8 * n_trial or float(np.median(rel)) > 0.05, (n_trial, n_replay)


@settings(max_examples=80, deadline=None)
@given(kind_yaw=st.sampled_from([0.0, 90.0, -90.0]), yaw=st.floats(-44.0, 44.0),
       pitch=st.floats(-70.0, 70.0), roll=st.floats(-44.0, 44.0))
def test_any_chain_within_the_limits_gives_its_angles(kind_yaw: float, yaw: float, pitch: float,
                                                      roll: float) -> None:
    """A camera link turned by URDF roll, pitch and yaw (scipy's fixed-axis Euler angles) on
    a robot description's chain: the mount gives those angles back, and its rotation is the
    chain's."""
    from scipy.spatial.transform import Rotation

    from robots.camera_model import MOUNT_YAW_DEG, body_from_camera

    link = Rotation.from_euler("xyz", [roll, pitch, kind_yaw + yaw], degrees=True)
    m = robot(tuple(link.as_quat())).mount("camera_optical_frame")
    assert m is not None
    assert MOUNT_YAW_DEG[m.kind] == kind_yaw
    assert m.yaw_offset_deg == pytest.approx(yaw, abs=1e-7)
    assert m.pitch_deg == pytest.approx(pitch, abs=1e-7)
    assert m.roll_deg == pytest.approx(roll, abs=1e-7)
    optical = link * Rotation.from_quat(OPTICAL_Q)
    np.testing.assert_allclose(body_from_camera(m.yaw_deg, m.pitch_deg, m.roll_deg),
                               optical.as_matrix(), atol=1e-9)
