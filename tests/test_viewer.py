"""MeshCat viewer (trials.viewer, trials.cli.view): scene contents, rate limit, safe defaults,
failure handling, playback animation and the HTML export. No browser here (see
test_viewer_browser.py)."""

from __future__ import annotations

import logging
import math
import re
import signal
import time

import numpy as np
import psutil
import pytest
import umsgpack

from contract.percept import LandmarkPercept, Percept
from tests.viewer_tree import node
from trials.sim.stream import FrameSample, TrialMeta, TrialSummary, VehicleSample, dispatch
from trials.viewer import (
    ANIMATION_FPS,
    INVALID_RAY_RGB,
    LOOM_COLOUR_MAX,
    AnimationBuilder,
    MeshcatViewer,
    SceneRecorder,
    ViewerDisconnected,
    ViewerError,
    ViewOptions,
    cameras_of,
    frustum_points,
    loom_colour,
    replay,
    start_server,
    synthetic_stream,
    targets_of,
    world_commands,
)
from vision.geometry import truth_landmark_percept
from worlds.loader import load_world

WARN = "trials.viewer"


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def decode(body: bytes) -> dict:
    return umsgpack.unpackb(body)



def floats(ext) -> np.ndarray:
    return np.frombuffer(ext.data, np.float32)


def transform_of(rec: SceneRecorder, path: str) -> np.ndarray:
    return np.array(decode(node(rec, path).transform)["matrix"]).reshape(4, 4).T


def line_points(rec: SceneRecorder, path: str) -> tuple[np.ndarray, np.ndarray]:
    obj = decode(node(rec, path).object)["object"]
    attrs = obj["geometries"][0]["data"]["attributes"]
    return floats(attrs["position"]["array"]).reshape(-1, 3), \
        floats(attrs["color"]["array"]).reshape(-1, 3)


def ray_of(rec: SceneRecorder, name: str, target: str):
    """(start, end, rgb, visible) of a live ray: a unit segment laid by its transform."""
    path = f"/meshcat/rays/{name}/{target}"
    m = transform_of(rec, path)
    props = [decode(p) for p in node(rec, path).properties]
    colour = [p["value"] for p in props if p["property"] == "color"][-1][:3]
    visible = ([p["value"] for p in props if p["property"] == "visible"] or [True])[-1]
    return m[:3, 3], m[:3, 3] + m[:3, 0], colour, visible


def feed(viewer, records, clock: FakeClock | None = None, dt: float = 1 / 30) -> None:
    """Feed records like a trial, advancing the fake wall clock by ``dt`` per frame."""
    for r in records:
        if isinstance(r, TrialSummary):
            continue  # closing would stop the viewer
        dispatch(viewer, r)
        if clock is not None and isinstance(r, FrameSample):
            clock.t += dt


@pytest.fixture(scope="module")
def stream():
    return synthetic_stream("bamberger-corridor", duration_s=6.0, leader=True)


# -- pieces ------------------------------------------------------------------------------------

def test_loom_colour_scale():
    """What a viewer needs of the scale, not its constants: grey at zero loom, approach and
    recession in two distinct hues (approach warm: red above blue), colour moving steadily away
    from grey with |loom| until it saturates, and invalid rays unlike any valid one."""
    grey = np.array(loom_colour(0.0))
    assert np.ptp(grey) < 1e-9  # r = g = b
    pos, neg = np.array(loom_colour(LOOM_COLOUR_MAX)), np.array(loom_colour(-LOOM_COLOUR_MAX))
    assert pos[0] > pos[2] + 0.2 and neg[2] > neg[0] + 0.2
    for sign, end in ((1.0, pos), (-1.0, neg)):
        loom = sign * np.linspace(0.0, 1.5 * LOOM_COLOUR_MAX, 31)
        dist = [np.linalg.norm(np.array(loom_colour(x)) - grey) for x in loom]
        ramp, flat = np.array(dist[:21]), np.array(dist[20:])
        assert np.all(np.diff(ramp) > 0)  # steadily away from grey up to LOOM_COLOUR_MAX ...
        assert np.allclose(flat, flat[0])  # ... then saturated
        assert np.allclose(loom_colour(sign * 10 * LOOM_COLOUR_MAX), end)
    invalid = np.array(INVALID_RAY_RGB)
    assert loom_colour(1.0, valid=False) == loom_colour(float("inf")) == INVALID_RAY_RGB
    valid = np.array([loom_colour(x) for x in np.linspace(-2, 2, 41) * LOOM_COLOUR_MAX])
    assert np.min(np.linalg.norm(valid - invalid, axis=1)) > 0.1


def test_targets_of_primitive_labels():
    assert targets_of("u_d[b,c]") == ("b", "c")
    assert targets_of("u_c[pole]") == ("pole",)
    assert targets_of("u_f[leader]") == ("leader",)
    assert targets_of("collision course: pole") == ()
    assert targets_of("") == ()


def test_world_meshes_are_the_pybullet_scene_meshes():
    from worlds.scene import landmark_meshes

    world = load_world("bamberger-corridor")
    rec = SceneRecorder()
    for cmd in world_commands(world):
        rec.send(cmd)
    for lm in world.landmarks:
        solid, _ = landmark_meshes(lm)
        obj = decode(node(rec, f"/meshcat/world/landmarks/{lm.id}/solid").object)["object"]
        pos = floats(obj["geometries"][0]["data"]["attributes"]["position"]["array"])
        np.testing.assert_allclose(pos.reshape(-1, 3), solid.vertices, atol=1e-5)
        m = transform_of(rec, f"/meshcat/world/landmarks/{lm.id}")
        np.testing.assert_allclose(m[:2, 3], lm.position, atol=1e-12)
    # scenery: every vertex of every scenery mesh, merged, at its place
    n_scenery = sum(len(v) // 3 for v in _scenery_vertices(rec))
    expected = sum(m.vertices.shape[0] for lm in world.scenery
                   for m in landmark_meshes(lm) if m is not None)
    assert n_scenery == expected > 0


def _scenery_vertices(rec: SceneRecorder):
    for child in node(rec, "/meshcat/world/scenery").values():
        obj = decode(child.object)["object"]
        yield floats(obj["geometries"][0]["data"]["attributes"]["position"]["array"])


def test_frustum_corners_project_to_the_image_corners():
    from robots.camera import CameraMount

    meta = synthetic_stream("open-field-pole", duration_s=0.1)[0]
    info = cameras_of(meta, "follower")[0]
    pts = frustum_points(info, 2.0)
    assert pts.shape == (16, 3)
    mount = CameraMount.forward()
    assert mount.offset_m == pytest.approx(info.offset_m)
    far = pts[1::4]  # the 4 far corners (each segment apex -> corner starts a group of 4)
    cam = (far - np.asarray(mount.offset_m)) @ mount.rotation  # body -> OpenCV camera frame
    uv = np.column_stack([info.cx + info.fx * cam[:, 0] / cam[:, 2],
                          info.cy + info.fy * cam[:, 1] / cam[:, 2]])
    np.testing.assert_allclose(uv, [[0, 0], [info.width, 0], [info.width, info.height],
                                    [0, info.height]], atol=1e-9)
    np.testing.assert_allclose(cam[:, 2], 2.0, atol=1e-12)  # depth along the optical axis


# -- the live viewer, recorded ------------------------------------------------------------------

def test_live_scene_shows_the_latest_state(stream):
    rec = SceneRecorder()
    viewer = MeshcatViewer(channel=rec, clock=FakeClock())
    feed(viewer, stream)
    viewer.flush()
    assert viewer.failed is None
    last = {s.vehicle: s for s in stream if isinstance(s, VehicleSample)}
    for name, s in last.items():
        m = transform_of(rec, f"/meshcat/rovers/{name}")
        assert m[:2, 3] == pytest.approx([s.x, s.y], abs=1e-9)
        assert math.atan2(m[1, 0], m[0, 0]) == pytest.approx(s.theta, abs=1e-9)
    # the label shows the active primitive
    label = decode(node(rec, "/meshcat/rovers/follower/label").object)["object"]
    assert label["textures"][0]["text"] == f"follower: {last['follower'].mode}"
    # rays to the landmarks of the active primitive, from the camera, coloured by loom
    world = load_world("bamberger-corridor")
    s = last["follower"]
    targets = targets_of(s.mode)
    assert targets
    rays = node(rec, "/meshcat/rays/follower")
    for lid in rays:  # features used earlier are hidden
        assert ray_of(rec, "follower", lid)[3] == (lid in targets)
    for lid in targets:
        lm = world.landmarks_by_id[lid]
        start, end, colour, _ = ray_of(rec, "follower", lid)
        assert end[:2] == pytest.approx(lm.position, abs=1e-9)
        assert start == pytest.approx([s.x, s.y, 0.15], abs=1e-9)  # from the camera
        loom = truth_landmark_percept(lid, (s.x, s.y), (math.cos(s.theta), math.sin(s.theta)),
                                      s.v, lm.position).loom
        assert colour == pytest.approx(loom_colour(loom), abs=1 / 64)
    # the trail holds the path so far (one point per trail_step_m), ending at the rover
    trail = np.vstack([line_points(rec, f"/meshcat/trails/follower/{k}")[0]
                       for k in sorted(node(rec, "/meshcat/trails/follower"), key=int)])
    first = next(r for r in stream if isinstance(r, VehicleSample))
    step, ds = ViewOptions().trail_step_m, 1.0 / 30  # 1 m/s at 30 Hz
    gaps = np.linalg.norm(np.diff(trail[:, :2], axis=0), axis=1)
    gaps = gaps[gaps > 0]  # chunks share their end points
    assert gaps.min() >= step - 1e-5 and gaps.max() <= step + ds + 1e-5
    assert trail[0, :2] == pytest.approx([first.x, first.y], abs=1e-5)
    assert np.linalg.norm(trail[-1, :2] - [s.x, s.y]) <= step + ds


def test_rays_use_the_perceived_loom_when_present(stream):
    rec = SceneRecorder()
    viewer = MeshcatViewer(channel=rec, clock=FakeClock())
    records = [r for r in stream if not isinstance(r, TrialSummary)]
    feed(viewer, records)
    s = [r for r in records if isinstance(r, VehicleSample) and r.vehicle == "follower"][-1]
    lid = targets_of(s.mode)[0]
    fake = {lid: LandmarkPercept(lid, 0.1, 0.5, 2.0), "zz": LandmarkPercept("zz", 0, 1, 1)}
    viewer.frame(FrameSample(s.t, "follower", np.zeros((2, 2, 3), np.uint8),
                             Percept(t=s.t, speed=1.0, landmarks=fake)))
    viewer.flush()
    assert ray_of(rec, "follower", lid)[2] == pytest.approx(loom_colour(2.0), abs=1e-9)
    bad = {lid: LandmarkPercept(lid, 0.1, 0.5, 2.0, valid=False, reason="test")}
    viewer.frame(FrameSample(s.t, "follower", np.zeros((2, 2, 3), np.uint8),
                             Percept(t=s.t, speed=1.0, landmarks=bad)))
    viewer.flush()
    assert ray_of(rec, "follower", lid)[2] == pytest.approx(INVALID_RAY_RGB, abs=1e-9)


@pytest.mark.parametrize("rate_hz", [30.0, 10.0])
def test_updates_are_rate_bounded(stream, rate_hz):
    """A trial 10x faster than real time: at most rate_hz updates per wall second."""
    clock = FakeClock()
    viewer = MeshcatViewer(channel=SceneRecorder(), clock=clock, rate_hz=rate_hz)
    feed(viewer, stream, clock, dt=1 / 300)  # 30 Hz frames at 10x real time
    wall = clock.t
    assert viewer.updates <= rate_hz * wall + 1
    assert viewer.updates >= 0.9 * rate_hz * wall  # ... and it does update at that rate


def test_bad_settings_raise_clear_errors():
    with pytest.raises(ViewerError, match="rate_hz"):
        MeshcatViewer(channel=SceneRecorder(), rate_hz=500)
    with pytest.raises(ViewerError, match="view URL"):
        MeshcatViewer("http://localhost:7000/static/")
    with pytest.raises(ViewerError, match="view host"):
        MeshcatViewer(host="127.0.0.1:7000")
    with pytest.raises(ViewerError, match="fov_deg"):
        ViewOptions(fov_deg=0)


def test_a_bad_world_is_one_warning_and_the_stream_goes_on(stream, caplog):
    meta = stream[0]
    broken = TrialMeta(meta.world_name, "name = 3", 0, "truth", 240, 30, meta.vehicles, {})
    viewer = MeshcatViewer(channel=SceneRecorder(), clock=FakeClock())
    with caplog.at_level(logging.WARNING, logger=WARN):
        feed(viewer, [broken, *stream[1:]])
        viewer.close(None)
    warnings = [r for r in caplog.records if r.name == WARN and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "name" in warnings[0].getMessage()
    assert viewer.failed is not None


# -- the real server ------------------------------------------------------------------------------

def _listening(pid: int) -> set[tuple[str, int]]:
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("inet")
            if c.status == psutil.CONN_LISTEN}


def test_server_listens_on_localhost_only_by_default():
    server = start_server()
    try:
        socks = _listening(server.pid)
        assert len(socks) >= 2  # web and ZeroMQ ports
        assert {ip for ip, _ in socks} == {"127.0.0.1"}
        assert server.web_url.startswith("http://127.0.0.1:")
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
    finally:
        server.stop()
    assert not server.alive()


def test_an_explicit_host_opens_the_web_port_but_never_the_zmq_port():
    server = start_server("0.0.0.0")
    try:
        socks = _listening(server.pid)
        web_port = int(server.web_url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert ("0.0.0.0", web_port) in socks
        assert ("127.0.0.1", zmq_port) in socks and ("0.0.0.0", zmq_port) not in socks
    finally:
        server.stop()


def test_a_viewer_that_cannot_connect_warns_once(stream, caplog):
    viewer = MeshcatViewer("tcp://127.0.0.1:9", timeout_s=0.2)
    with caplog.at_level(logging.WARNING, logger=WARN):
        feed(viewer, stream)
        viewer.close(stream[-1])
    warnings = [r for r in caplog.records if r.name == WARN and r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert isinstance(viewer.failed, ViewerDisconnected)
    assert viewer.updates == 0


def test_killing_the_server_mid_trial_logs_one_warning_and_the_trial_runs_on(caplog):
    """A real trial with a live viewer; the MeshCat server is killed (SIGKILL) at t = 1 s. The
    trial runs to its end exactly as it does without a viewer."""
    from trials.sim.trial import Trial, TrialConfig

    config = TrialConfig(perception="truth", leader=True, timeout_s=2.5, seed=3)
    plain = Trial(config).run()
    viewer = MeshcatViewer(timeout_s=0.5)
    killed: list[float] = []

    def progress(t: float, _total: float) -> None:
        if t >= 1.0 and not killed and viewer.server is not None:
            viewer.server.process.send_signal(signal.SIGKILL)
            viewer.server.process.wait()
            killed.append(t)
        if killed and t < killed[0] + 0.6:
            time.sleep(0.02)  # let the viewer's next requests meet the dead server

    with caplog.at_level(logging.WARNING, logger=WARN):
        viewed = Trial(config, sinks=[viewer], progress=progress).run()
    assert killed, "the trial never reached t = 1 s"
    warnings = [r for r in caplog.records if r.name == WARN and r.levelno == logging.WARNING]
    assert len(warnings) == 1, [w.getMessage() for w in warnings]
    assert isinstance(viewer.failed, ViewerDisconnected)
    assert viewer.updates > 0
    assert viewed.outcome == plain.outcome and viewed.t_end == plain.t_end
    np.testing.assert_array_equal(viewed.path("follower"), plain.path("follower"))


# -- playback -----------------------------------------------------------------------------------

def _animation(cmds) -> dict:
    body = decode(next(c for c in cmds if c.kind == "set_animation").body)
    return {a["path"]: {t["name"]: t for t in a["clip"]["tracks"]} for a in body["animations"]}


def test_animation_follows_the_stream(stream):
    builder = replay(stream, AnimationBuilder())
    cmds = builder.commands(play=False)
    assert cmds[-1].kind == "set_animation"  # after every object it binds to
    anim = _animation(cmds)
    samples = [r for r in stream if isinstance(r, VehicleSample) and r.vehicle == "follower"]
    pos = anim["/meshcat/rovers/follower"][".position"]["keys"]
    assert len(pos) == round((samples[-1].t - samples[0].t) * ANIMATION_FPS) + 1
    for key in pos[::37]:
        t = samples[0].t + key["time"] / ANIMATION_FPS
        s = min(samples, key=lambda s: abs(s.t - t))
        assert key["value"][:2] == pytest.approx([s.x, s.y], abs=1e-9)
    # one label per primitive used, each visible exactly while it is active
    modes = list(dict.fromkeys(s.mode for s in samples))
    assert len(modes) >= 2
    for j, mode in enumerate(modes):
        keys = anim[f"/meshcat/rovers/follower/labels/{j}"][".visible"]["keys"]
        on = [k["time"] for k in keys if k["value"]]
        first = next(i for i, s in enumerate(samples) if s.mode == mode)
        assert on[0] == pytest.approx(round((samples[first].t - samples[0].t) * ANIMATION_FPS),
                                      abs=1)
    # a ray spans camera -> landmark: its length is the distance, its colour the loom
    world = load_world("bamberger-corridor")
    target = targets_of(samples[0].mode)[0]
    ray = anim[f"/meshcat/rays/follower/{target}"]
    k0 = ray[".scale"]["keys"][0]
    s = samples[0]
    d = math.dist((s.x, s.y), world.landmarks_by_id[target].position)
    assert k0["value"][0] == pytest.approx(d, rel=1e-9)
    loom = truth_landmark_percept(target, (s.x, s.y), (math.cos(s.theta), math.sin(s.theta)),
                                  s.v, world.landmarks_by_id[target].position).loom
    assert ray[".material.color"]["keys"][0]["value"] == pytest.approx(list(loom_colour(loom)))


def test_html_export_is_self_contained(stream):
    html = replay(stream, AnimationBuilder()).static_html(play=True)
    assert html.startswith("<!DOCTYPE html>")
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert {u for u in urls if not u.startswith("http://www.w3.org/")} == set()
    assert "<script src" not in html and "<link" not in html and "import(" not in html
    assert "viewer.handle_command_bytearray" in html
    assert 0.5e6 < len(html) < 10e6


def test_view_cli_writes_html_from_a_recording(tmp_path, stream, capsys):
    from trials.cli.main import main
    from trials.cli.view import load_recording
    from trials.recording.recorder import McapRecorder

    path = tmp_path / "trial.mcap"
    replay(stream, McapRecorder(path, frame_format="png"))
    builder = load_recording(path)
    direct = replay(stream, AnimationBuilder())
    a, b = _animation(builder.commands()), _animation(direct.commands())
    assert a.keys() == b.keys()
    pa = np.array([k["value"] for k in a["/meshcat/rovers/follower"][".position"]["keys"]])
    pb = np.array([k["value"] for k in b["/meshcat/rovers/follower"][".position"]["keys"]])
    np.testing.assert_allclose(pa, pb, atol=1e-12)
    out = tmp_path / "trial.html"
    assert main(["view", str(path), "--html", str(out)]) == 0
    assert out.stat().st_size > 0.5e6
    assert "opens offline" in capsys.readouterr().out


def test_view_cli_bad_files_give_one_line_errors(tmp_path, capsys):
    from trials.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main(["view", str(tmp_path / "missing.mcap")])
    assert exc.value.code == 1
    assert "no such recording" in capsys.readouterr().err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(SystemExit) as exc:
        main(["view", str(junk), "--html", str(tmp_path / "x.html")])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "junk.mcap" in err and "Traceback" not in err
    # a folder, and a ROS 2 bag loomlab wrote (a folder, and its MCAP file), are named as such
    bag = tmp_path / "bag"
    assert main(["run", "--perception", "truth", "--no-video", "--duration", "0.3", "--out",
                 str(tmp_path / "out"), "--record", str(bag), "--record-format", "ros2"]) == 0
    for path, words in ((tmp_path / "out", "is a directory, not an MCAP file"),
                        (bag, "a ROS bag, not a loomlab recording"),
                        (bag / "bag.mcap", "a ROS 2 bag, not a loomlab recording")):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            main(["view", str(path), "--html", str(tmp_path / "x.html")])
        err = capsys.readouterr().err
        assert exc.value.code == 1 and words in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.html").exists()


def _running(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_the_server_ends_when_its_parent_is_killed(tmp_path):
    """A trial process killed with SIGKILL leaves no MeshCat server behind."""
    import subprocess
    import sys

    code = ("import sys, time\n"
            "from trials.viewer import start_server\n"
            "s = start_server()\n"
            "sys.stdout.write(f'{s.pid}\\n'); sys.stdout.flush()\n"
            "time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        server_pid = int(parent.stdout.readline())
        assert psutil.pid_exists(server_pid)
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and _running(server_pid):
            time.sleep(0.1)
        assert not _running(server_pid), "the MeshCat server outlived its parent"
    finally:
        parent.kill()
        parent.wait()


def test_view_cli_serves_the_animation_until_interrupted(tmp_path, stream):
    import subprocess
    import sys
    import urllib.request

    from trials.recording.recorder import McapRecorder

    path = tmp_path / "trial.mcap"
    replay(stream, McapRecorder(path, frame_format="jpeg"))
    # preexec_fn: SIGINT as in a terminal even when the tests run in a background job (which
    # starts with SIGINT ignored, and the child would keep that).
    proc = subprocess.Popen([sys.executable, "-m", "trials.cli.main", "view", str(path),
                             "--paused"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = proc.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+/static/)", line)
        assert m, line + proc.stderr.read()
        with urllib.request.urlopen(m.group(1), timeout=10) as page:
            assert page.status == 200 and b"MeshCat" in page.read()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_plain_meshcat_server_gets_the_same_scene(stream):
    """Without batches (a plain `meshcat-server`), one request per command: same scene."""
    from trials.viewer import ZmqChannel

    scenes = []
    for batches in (True, False):
        server = start_server()
        try:
            channel = ZmqChannel(server.zmq_url)
            channel.web_url()
            assert channel.batches  # loomlab's server takes batches
            channel.batches = batches
            viewer = MeshcatViewer(channel=channel, background=True, clock=FakeClock())
            feed(viewer, stream[: len(stream) // 2])
            viewer.flush()
            assert viewer.failed is None
            scenes.append(channel.get_scene_html())
            viewer.close(None)
        finally:
            server.stop()
    counts = [html.count('fetch("data:') for html in scenes]
    assert counts[0] == counts[1] > 40


def test_loomlab_run_view_prints_the_url_and_finishes(tmp_path, capsys):
    from trials.cli.main import main

    code = main(["run", "--view", "--perception", "truth", "--no-video", "--duration", "1",
                 "--out", str(tmp_path / "run")])
    out = capsys.readouterr().out
    assert code == 0
    assert re.search(r"MeshCat viewer: http://127\.0\.0\.1:\d+/static/", out), out
    assert (tmp_path / "run" / "results.json").is_file()


def test_loomlab_run_rejects_a_bad_view_url(tmp_path, capsys):
    from trials.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main(["run", "--view-url", "http://127.0.0.1:7000/static/", "--duration", "1",
              "--out", str(tmp_path / "run")])
    assert exc.value.code == 1
    assert "tcp://127.0.0.1:6000" in capsys.readouterr().err
