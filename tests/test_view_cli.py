"""``loomlab view``: the HTML file read back (the recorded poses, modes and percepts in its
animation, playing or paused), its options and their one-line errors, the atomic write, the
live viewer's control flow, and the live-viewer options of ``loomlab run``.

The recording is a 2 s synthetic follower (30 Hz samples under a 30 fps animation, so frame k
shows sample k) whose odometry lies 0.5 m beside its true pose and whose percepts all carry the
loom 1.5 1/s, so the truth, the odometry and the recorded percepts can each be told apart in
what is drawn. The live viewer is tested with stand-ins for the MeshCat server, its ZeroMQ
channel and the wait loop's sleep (Ctrl-C is a ``KeyboardInterrupt`` raised by that sleep): no
server or browser is started.
"""

from __future__ import annotations

import argparse
import base64
import logging
import re
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import umsgpack

import trials.cli.view as view
from contract.percept import LandmarkPercept, Percept
from tests.cli_helpers import fail, file_size_limit
from trials.cli.main import main
from trials.recording.recorder import McapRecorder
from trials.sim.stream import FrameSample, VehicleSample
from trials.viewer import AnimationBuilder, loom_colour, replay, synthetic_stream

LOOM = 1.5  # 1/s, every recorded landmark percept's
ODOMETRY_OFFSET = 0.5  # m, the odometry's y beside the true y
SAMPLES = 61  # 2 s at 30 Hz, t = 0 .. 2 s
#: the corridor's plan switches every 15 samples in a 2 s synthetic stream: one label each
LABELS = 4


def _stream(world: str = "bamberger-corridor") -> list[Any]:
    out = []
    for r in synthetic_stream(world, duration_s=2.0, leader=False):
        if isinstance(r, VehicleSample):
            r = replace(r, odom_y=r.y + ODOMETRY_OFFSET)
        elif isinstance(r, FrameSample):
            lms = {k: LandmarkPercept(k, p.bearing, p.time_to_transit, LOOM)
                   for k, p in r.percept.landmarks.items()}
            r = replace(r, percept=Percept(t=r.t, speed=r.percept.speed, landmarks=lms))
        out.append(r)
    return out


@pytest.fixture(scope="module")
def stream() -> list[Any]:
    return _stream()


@pytest.fixture(scope="module")
def recording(stream, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("view") / "trial.mcap"
    replay(stream, McapRecorder(path, chunk_size=4096))
    return path


def _truth(stream: list[Any]) -> list[VehicleSample]:
    return [r for r in stream if isinstance(r, VehicleSample)]


def html_commands(path: Path) -> list[dict]:
    """The MeshCat commands an HTML file of ``loomlab view --html`` replays, decoded."""
    text = path.read_text(encoding="utf-8")
    block = text.split("var loomlabCommands = [\n", 1)[1].split("\n];", 1)[0]
    return [umsgpack.unpackb(base64.b64decode(s.strip().strip(",").strip('"')))
            for s in block.split("\n")]


def animation(commands: list[dict]) -> tuple[dict, dict]:
    """The options and the tracks (``{path: {track name: keys}}``) of the set_animation."""
    [anim] = [c for c in commands if c["type"] == "set_animation"]
    return anim["options"], {a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]}
                             for a in anim["animations"]}


def _at(keys: list[dict], frame: int) -> Any:
    """The value of a step track at ``frame``: its last key at or before the frame."""
    return [k for k in keys if k["time"] <= frame + 1e-9][-1]["value"]


def check_the_recorded_trial(tracks: dict, stream: list[Any], frames: int = SAMPLES) -> None:
    """Frame k shows the true pose of sample k (not the odometry), the label of its
    primitive, and rays in the colour of the recorded loom."""
    truth = _truth(stream)
    pos = tracks["/meshcat/rovers/follower"][".position"]
    assert [k["time"] for k in pos] == list(range(frames))
    for k, key in enumerate(pos):
        assert key["value"][:2] == pytest.approx([truth[k].x, truth[k].y], abs=1e-9)
    for k in range(frames):
        shown = [_at(tracks[f"/meshcat/rovers/follower/labels/{j}"][".visible"], k)
                 for j in range(LABELS)]
        assert shown == [j == min(k // 15, LABELS - 1) for j in range(LABELS)], k
    colours = [key["value"] for path, t in tracks.items() if path.startswith("/meshcat/rays/")
               for key in t[".material.color"]]
    assert len(colours) > 10
    assert all(c[:3] == pytest.approx(list(loom_colour(LOOM)), abs=1e-6) for c in colours)


# -- --html ---------------------------------------------------------------------------------


def test_the_html_file_holds_the_recorded_trial_playing_and_its_size_is_printed(
        recording, stream, tmp_path, capsys):
    """Pins: one line "wrote PATH (S MB, opens offline)" with S the size of the file read
    back; the file's animation plays and shows the recording (see check_the_recorded_trial)."""
    out = tmp_path / "pages" / "trial.html"
    assert main(["view", str(recording), "--html", str(out)]) == 0
    [line] = capsys.readouterr().out.splitlines()
    m = re.fullmatch(r"wrote (.+) \((\d+\.\d) MB, opens offline\)", line)
    assert m and m.group(1) == str(out), line
    assert float(m.group(2)) == pytest.approx(out.stat().st_size / 1e6, abs=0.05)
    assert [p.name for p in out.parent.iterdir()] == ["trial.html"]
    options, tracks = animation(html_commands(out))
    assert options["play"] is True
    check_the_recorded_trial(tracks, stream)


def test_paused_html_with_the_htm_suffix(recording, tmp_path, capsys):
    """Pins: .htm is an HTML file too; --paused gives an animation that waits for "play"."""
    out = tmp_path / "trial.HTM"
    assert main(["view", str(recording), "--html", str(out), "--paused"]) == 0
    options, _ = animation(html_commands(out))
    assert options["play"] is False


@pytest.mark.parametrize("name", ["trial.txt", "trial"])
def test_an_html_name_without_an_html_suffix_is_refused_before_the_recording_is_read(
        tmp_path, capsys, name):
    out = tmp_path / name
    fail(capsys, ["view", str(tmp_path / "missing.mcap"), "--html", str(out)],
         f"--html {out}: must end in .html or .htm")
    assert list(tmp_path.iterdir()) == []


def test_an_html_file_that_fails_half_way_keeps_the_earlier_one(recording, tmp_path, capsys):
    """Pins: the page is written under a temporary name and renamed: a write that fails part of
    the way (the file system refuses to grow the file) leaves the earlier page as it was and no
    temporary file."""
    out = tmp_path / "trial.html"
    out.write_text("<!DOCTYPE html><title>an earlier page</title>\n", encoding="utf-8")
    earlier = out.read_bytes()
    with file_size_limit(100_000):
        fail(capsys, ["view", str(recording), "--html", str(out)], "File too large")
    assert out.read_bytes() == earlier
    assert [p.name for p in tmp_path.iterdir()] == ["trial.html"]


# -- what is read from a recording -----------------------------------------------------------


def test_load_recording_fills_the_builder_it_is_given(recording, stream):
    builder = AnimationBuilder()
    assert view.load_recording(recording, builder) is builder
    assert [s.y for s in builder.samples["follower"]] == [s.y for s in _truth(stream)]


def test_a_recording_of_odometry_alone_shows_the_odometry(stream, tmp_path):
    """Real footage replayed through vision records odometry without a true pose (``truth``
    null): the view shows the odometry."""
    rec = tmp_path / "footage.mcap"
    samples = _truth(stream)
    with McapRecorder(rec) as recorder:
        recorder.start(stream[0])
        for s in samples:
            recorder.odometry(s.t, s.vehicle, s.odom_x, s.odom_y, s.odom_theta, s.odom_v,
                              s.odom_omega)
    shown = view.load_recording(rec).samples["follower"]
    assert [(s.t, s.x, s.y) for s in shown] == [(s.t, s.odom_x, s.odom_y) for s in samples]


def test_a_truncated_recording_is_shown_up_to_its_last_complete_chunk(recording, stream,
                                                                       tmp_path, caplog):
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with caplog.at_level(logging.WARNING, logger="trials.cli.view"):
        builder = view.load_recording(cut)
    [warning] = [r.getMessage() for r in caplog.records if r.name == "trials.cli.view"]
    assert warning.startswith(f"{cut} is truncated (")
    assert warning.endswith("); showing it up to its last complete chunk")
    shown = builder.samples["follower"]
    truth = _truth(stream)
    assert 0 < len(shown) < SAMPLES
    assert [(s.t, s.y) for s in shown] == [(s.t, s.y) for s in truth[: len(shown)]]


def test_a_recording_that_names_its_world_without_its_text_draws_the_bundled_world(
        tmp_path, capsys):
    """A trial of a world built in code (no file, so no text recorded) names a bundled world:
    the view draws that one (here the open field's pole)."""
    records = _stream("open-field-pole")
    records[0] = replace(records[0], world_text="")
    rec = tmp_path / "named.mcap"
    replay(records, McapRecorder(rec))
    out = tmp_path / "named.html"
    assert main(["view", str(rec), "--html", str(out)]) == 0
    paths = {c["path"] for c in html_commands(out) if c["type"] == "set_object"}
    assert "/meshcat/world/landmarks/pole/solid" in paths


def test_a_recording_without_odometry_names_the_file_and_the_reason(tmp_path, capsys):
    records = [r for r in _stream() if not isinstance(r, VehicleSample)]
    rec = tmp_path / "blank.mcap"
    replay(records, McapRecorder(rec))
    fail(capsys, ["view", str(rec), "--html", str(tmp_path / "b.html")],
         f"{rec}: the recording holds no vehicle odometry, nothing to show")
    assert not (tmp_path / "b.html").exists()


# -- the live viewer -------------------------------------------------------------------------


class _Terminal:
    """``sys.stdout`` as the user sees it: only what was flushed."""

    def __init__(self) -> None:
        self.pending, self.shown = "", ""

    def write(self, text: str) -> int:
        self.pending += text
        return len(text)

    def flush(self) -> None:
        self.shown, self.pending = self.shown + self.pending, ""


class _Server:
    zmq_url = "tcp://127.0.0.1:6123"
    web_url = "http://127.0.0.1:7123/static/"

    def __init__(self, host: str, alive_for: int) -> None:
        self.host, self.alive_for = host, alive_for
        self.checks = self.stops = 0

    def alive(self) -> bool:
        self.checks += 1
        return self.checks <= self.alive_for

    def stop(self) -> None:
        self.stops += 1


class _Channel:
    def __init__(self, url: str) -> None:
        self.url, self.batches, self.closes = url, [], 0

    def send_batch(self, commands: list, timeout_s: float) -> None:
        self.batches.append(commands)

    def close(self) -> None:
        self.closes += 1


class Live:
    """Stand-ins for what ``loomlab view`` serves with: ``start_server`` (a server alive for
    ``alive_for`` checks), ``ZmqChannel``, the loop's ``time.sleep`` (Ctrl-C at the
    ``ctrl_c_at``-th sleep) and ``sys.stdout``."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, alive_for: int = 1000,
                 ctrl_c_at: int | None = None) -> None:
        self.alive_for, self.ctrl_c_at = alive_for, ctrl_c_at
        self.servers: list[_Server] = []
        self.channels: list[_Channel] = []
        self.shown_at_sleep: list[str] = []
        self.terminal = _Terminal()
        monkeypatch.setattr(view, "start_server", self.start_server)
        monkeypatch.setattr(view, "ZmqChannel", self.channel)
        monkeypatch.setattr(view, "time", SimpleNamespace(sleep=self.sleep))
        monkeypatch.setattr(view, "sys", SimpleNamespace(stdout=self.terminal))

    def start_server(self, host: str) -> _Server:
        self.servers.append(_Server(host, self.alive_for))
        return self.servers[-1]

    def channel(self, url: str) -> _Channel:
        self.channels.append(_Channel(url))
        return self.channels[-1]

    def sleep(self, seconds: float) -> None:
        self.shown_at_sleep.append(self.terminal.shown)
        if len(self.shown_at_sleep) == self.ctrl_c_at:
            raise KeyboardInterrupt

    def played(self) -> bool:
        [channel] = self.channels
        [batch] = channel.batches
        options, _ = animation([umsgpack.unpackb(c.body) for c in batch
                                if c.kind == "set_animation"])
        return options["play"]


def test_the_live_view_serves_until_ctrl_c_then_stops_the_server(recording, stream,
                                                                  monkeypatch):
    """Pins: the server on the --host given; the channel to its ZeroMQ URL; the animation
    sent once (paused with --paused, the recording's poses); the URL line shown (flushed)
    before the wait; the wait goes on while the server lives, until Ctrl-C, which ends with
    exit 0, the channel closed and the server stopped."""
    live = Live(monkeypatch, ctrl_c_at=3)
    assert main(["view", str(recording), "--host", "0.0.0.0", "--paused"]) == 0
    [server], [channel] = live.servers, live.channels
    assert server.host == "0.0.0.0" and channel.url == "tcp://127.0.0.1:6123"
    assert live.played() is False
    [batch] = channel.batches
    _, tracks = animation([umsgpack.unpackb(c.body) for c in batch if c.kind == "set_animation"])
    check_the_recorded_trial(tracks, stream)
    url_line = "MeshCat viewer: http://127.0.0.1:7123/static/  (Ctrl-C to stop)\n"
    assert live.shown_at_sleep == [url_line] * 3
    assert (channel.closes, server.stops) == (1, 1)
    assert live.terminal.pending == ""


def test_the_live_view_listens_on_127_0_0_1_and_plays_by_default(recording, monkeypatch):
    live = Live(monkeypatch, ctrl_c_at=1)
    assert main(["view", str(recording)]) == 0
    assert [s.host for s in live.servers] == ["127.0.0.1"]
    assert live.played() is True


def test_a_server_that_ends_by_itself_ends_the_view_with_exit_1_and_a_warning(recording,
                                                                               monkeypatch,
                                                                               caplog):
    live = Live(monkeypatch, alive_for=2)
    with caplog.at_level(logging.WARNING, logger="trials.cli.view"):
        assert main(["view", str(recording)]) == 1
    assert [r.getMessage() for r in caplog.records if r.name == "trials.cli.view"] == [
        "the MeshCat server ended"]
    assert len(live.shown_at_sleep) == 2  # checked every sleep, while it lived
    [server], [channel] = live.servers, live.channels
    assert (channel.closes, server.stops) == (1, 1)


@pytest.mark.parametrize("host", ["http://0.0.0.0", "127.0.0.1:7000", "two words"])
def test_a_bad_host_is_refused_before_a_server_starts(recording, monkeypatch, capsys, host):
    live = Live(monkeypatch, ctrl_c_at=1)
    fail(capsys, ["view", str(recording), "--host", host],
         f"view host must be an address or host name like 127.0.0.1, got {host!r}")
    assert live.servers == []


def test_a_recording_that_cannot_be_read_starts_no_server(tmp_path, monkeypatch, capsys):
    live = Live(monkeypatch, ctrl_c_at=1)
    fail(capsys, ["view", str(tmp_path / "missing.mcap")], "no such recording")
    assert live.servers == []


# -- the live viewer's options of `loomlab run` ----------------------------------------------


def _sinks(*argv: str) -> list:
    parser = argparse.ArgumentParser()
    view.add_view_arguments(parser)
    return view.view_sinks(parser.parse_args(list(argv)))


def test_run_without_a_view_option_has_no_viewer():
    assert _sinks() == []


@pytest.mark.parametrize(("argv", "url", "host"), [
    (["--view"], None, "127.0.0.1"),
    (["--view-host", "0.0.0.0"], None, "0.0.0.0"),  # implies --view
    (["--view-url", "tcp://127.0.0.1:6000"], "tcp://127.0.0.1:6000", "127.0.0.1"),
])
def test_run_view_options_give_one_viewer(argv, url, host):
    [viewer] = _sinks(*argv)
    assert (viewer.zmq_url, viewer.host) == (url, host)


def test_run_view_announces_the_url_at_once(monkeypatch):
    """Pins: the URL line is flushed when the viewer reports it (the trial may run for
    minutes: the line must not wait in a buffer)."""
    terminal = _Terminal()
    monkeypatch.setattr(view, "sys", SimpleNamespace(stdout=terminal))
    [viewer] = _sinks("--view")
    viewer.on_url("http://127.0.0.1:7123/static/")
    assert (terminal.shown, terminal.pending) == ("MeshCat viewer: http://127.0.0.1:7123/static/\n",
                                                  "")
