"""Crash safety: a recorder killed with SIGKILL leaves every flushed chunk readable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trials.recording.reader import open_recording

HERE = Path(__file__).resolve().parent
LOOMLAB = Path(sys.executable).parent / "loomlab"


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_sigkill_mid_recording_keeps_every_flushed_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, str(HERE / "recording_stream.py"), str(path)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    reports: list[int] = []
    deadline = time.monotonic() + 60.0
    try:
        assert child.stdout is not None
        while time.monotonic() < deadline:
            line = child.stdout.readline()
            if not line:
                break
            reports.append(int(line))
            if len(reports) >= 8 and reports[-1] >= 400:
                break
        assert child.poll() is None, child.stderr.read() if child.stderr else ""
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    assert child.returncode == -signal.SIGKILL
    flushed = reports[-1]
    assert flushed >= 400, reports

    rec = open_recording(path)
    assert rec.truncated and not rec.complete and rec.summary is None
    assert rec.message_count >= flushed
    assert sum(1 for _ in rec.messages()) == rec.message_count
    frames = rec.channels["/follower/camera/image"].count
    assert frames >= 1 and rec.channels["/follower/percept"].count >= frames - 1

    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    info = subprocess.run([str(LOOMLAB), "info", str(path), "--json"], capture_output=True,
                          text=True, timeout=120, env=env)
    assert info.returncode == 0, info.stderr
    d = json.loads(info.stdout)
    assert d["status"] == "truncated" and d["messages"] == rec.message_count >= flushed
    assert "did not close the file" in d["problem"]

    replay = subprocess.run([str(LOOMLAB), "replay", str(path), "--json"],
                            capture_output=True, text=True, timeout=300, env=env)
    assert replay.returncode == 0, replay.stderr
    out = json.loads(replay.stdout)
    assert out["truncated"] is True
    assert out["reports"]["follower"]["frames"] >= frames - 1  # a frame needs its odometry

    # cut the killed file once more, inside a chunk: still readable, same rule
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    again = subprocess.run([str(LOOMLAB), "info", str(cut)], capture_output=True, text=True,
                           timeout=120, env=env)
    assert again.returncode == 0 and "truncated" in again.stdout
    assert "Traceback" not in again.stderr
