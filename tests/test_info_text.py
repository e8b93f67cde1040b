"""``loomlab info PATH``'s text says what ``loomlab info PATH --json`` says.

A 1 s synthetic recording (:mod:`recording_stream`, 30 Hz, in 64 KiB chunks) and the same
file cut in half (a killed recorder: truncated, no summary). Each line of the text report is
checked against the JSON facts of the same file and, where they can be worked out by hand,
against the stream itself (30 ticks of 1/30 s, the trial metadata written).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import recording_stream as rs

from trials.cli.main import main
from trials.recording.rosbag_info import META_FIELDS


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("info")
    whole = folder / "whole.mcap"
    rs.record(whole, 1.0, chunk_size=64 * 1024)
    data = whole.read_bytes()
    cut = folder / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    return whole, cut


def _info(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    capsys.readouterr()
    assert main(["info", *argv]) == 0
    return capsys.readouterr().out


def test_the_text_header_and_channel_rows_are_the_json_facts(recordings, capsys) -> None:
    """Pins: file, status, duration (s, 3 decimals), messages, chunks with their compression,
    the writer, and one row per channel: topic, schema, count, rate (Hz) and first/last time
    (s) of the JSON facts; and the hand-worked ones of the stream (1 s, 30 odometry samples
    from 0 to 29/30 s)."""
    whole, _ = recordings
    d = json.loads(_info(capsys, str(whole), "--json"))
    lines = _info(capsys, str(whole)).splitlines()
    assert lines[0] == f"file:        {whole}"
    assert lines[1] == "status:      complete"
    assert lines[2] == f"duration:    {d['duration_s']:.3f} s" == "duration:    1.000 s"
    assert lines[3] == f"messages:    {d['messages']}"
    assert lines[4] == f"chunks:      {d['chunks']} ({', '.join(d['compression'])})"
    assert d["chunks"] > 1 and d["compression"] == ["zstd"]
    assert lines[5] == f"written by:  {d['library']}"
    rows = {ln.split()[0]: ln.split() for ln in lines if ln.startswith("/")}
    assert sorted(rows) == sorted(c["topic"] for c in d["channels"])
    for c in d["channels"]:
        rate = f"{c['rate_hz']:.2f}" if c["messages"] > 1 else "-"
        assert rows[c["topic"]][1:] == [c["schema"], str(c["messages"]), rate,
                                        f"{c['first_s']:.3f}", f"{c['last_s']:.3f}"]
    assert rows["/follower/odometry"][2:] == ["30", "30.00", "0.000", "0.967"]
    # written once, at the end: no rate (the JSON's rate_hz is 0)
    assert rows["/trial/summary"][2:] == ["1", "-", "1.000", "1.000"]
    assert next(c for c in d["channels"] if c["topic"] == "/trial/summary")["rate_hz"] == 0
    # /tf: 30 transforms at 30 Hz from 0 to 29/30 s and the static camera one at 0 s: 30
    # intervals in 29/30 s
    tf = next(c for c in d["channels"] if c["topic"] == "/tf")
    assert tf["messages"] == 31 and tf["rate_hz"] == pytest.approx(30 / (29 / 30), abs=1e-3)
    assert rows["/tf"][3] == f"{30 / (29 / 30):.2f}"
    assert sum(c["messages"] for c in d["channels"]) == d["messages"]


def test_the_trial_and_summary_sections(recordings, capsys) -> None:
    """Pins: the trial section lists each metadata field with its recorded value and the
    world file's length; the summary line gives the outcome and end time, then each
    metric."""
    whole, _ = recordings
    d = json.loads(_info(capsys, str(whole), "--json"))
    text = _info(capsys, str(whole))
    meta = rs.meta()
    for key in META_FIELDS:
        assert f"\n  {key + ':':12s} {d['meta'][key]}\n" in text
    assert d["meta"]["world_name"] == "bamberger-corridor" and d["meta"]["seed"] == meta.seed
    assert (f"\n  world file:  {len(meta.world_text)} characters recorded\n") in text
    assert d["summary"]["outcome"] == "timeout" and d["summary"]["t"] == 1.0
    assert "\nsummary:     timeout at t=1.000 s\n  time_s: 1.0\n" in text
    assert text.endswith("  time_s: 1.0\n")


def test_world_adds_the_world_file_text(recordings, capsys) -> None:
    """Pins: ``--world`` ends the text with the recorded world file, and the JSON holds it."""
    whole, _ = recordings
    world = rs.meta().world_text
    assert _info(capsys, str(whole), "--world").endswith(f"\nworld file:\n{world}\n")
    assert json.loads(_info(capsys, str(whole), "--json", "--world"))["world_text"] == world
    assert "world file:\n" not in _info(capsys, str(whole))


def test_a_truncated_recording_says_so_and_has_no_summary(recordings, capsys) -> None:
    """Pins: a file cut in half reads as truncated, with the reason, and the summary line says
    the trial did not end normally; its duration is that of the messages kept."""
    _, cut = recordings
    d = json.loads(_info(capsys, str(cut), "--json"))
    assert d["status"] == "truncated" and d["problem"] and d["summary"] is None
    lines = _info(capsys, str(cut)).splitlines()
    assert lines[1] == f"status:      truncated ({d['problem']})"
    last = max(c["last_s"] for c in d["channels"])
    assert d["duration_s"] == pytest.approx(last) and 0 < last < 1.0
    assert lines[-1] == "summary:     none (the trial did not end normally)"



def test_a_bags_topic_of_one_message_shows_no_rate() -> None:
    """Pins: in a bag's topic table, a topic with one message (a /tf_static) has no rate, shown
    as '-', not as 0.00 Hz; a topic of 81 messages over 2 s shows 40.00 Hz."""
    from trials.recording.rosbag_info import describe_text

    d = {"path": "x.bag", "kind": "ROS 1 bag", "storage": "rosbag1", "start_s": 0.0,
         "duration_s": 2.0, "messages": 82,
         "topics": [{"topic": "/odom", "type": "nav_msgs/Odometry", "messages": 81,
                     "rate_hz": 80 / 2.0},
                    {"topic": "/tf_static", "type": "tf2_msgs/TFMessage", "messages": 1,
                     "rate_hz": 0.0}]}
    rows = {ln.split()[0]: ln.split()[1:] for ln in describe_text(d).splitlines()
            if ln.startswith("/")}
    assert rows == {"/odom": ["nav_msgs/Odometry", "81", "40.00"],
                    "/tf_static": ["tf2_msgs/TFMessage", "1", "-"]}
