"""A command's bad input is one line on stderr in a fresh process too, where PyBullet is not
loaded yet: its C module writes "pybullet build time: ..." when imported, which came before
every such error (and from a batch's forkserver) until the command line imported it with
stderr pointed away (``trials.pybullet_banner``). In-process tests cannot see this: the test
session has PyBullet loaded already."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _loomlab(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "trials.cli.main", *argv], cwd=REPO,
                          capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize("argv, words", [
    (["run", "--speed", "-1"], ["loomlab run: error:", "speed", "-1"]),
    (["population", "--rate", "0"], ["loomlab population: error:", "rate"]),
    (["population", "--perception", "vision", "--vehicles", "0"],
     ["loomlab population: error:", "--vehicles", "got 0"]),
    (["gap", "--seed", "-1"], ["loomlab gap: error:", "seed", "got -1"]),
], ids=["run", "population", "population-vision", "gap"])
def test_bad_input_is_one_line_in_a_fresh_process(tmp_path: Path, argv: list[str],
                                                  words: list[str]) -> None:
    out = tmp_path / "o"
    done = _loomlab(*argv, "--out", str(out))
    assert done.returncode == 1, done.stderr
    assert done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert all(w in line for w in words), line
    assert not out.exists()  # the folder it would have made is taken back


def test_a_batch_adds_no_lines_of_its_own(tmp_path: Path) -> None:
    """Two quick trials on the local backend (forked from its forkserver): stderr holds only
    the progress bar's lines, no PyBullet banner from the driver, the forkserver or a
    worker."""
    done = _loomlab("batch", "--seeds", "0:2", "--set", "timeout_s=0.3", "--set",
                    "perception=truth", "--no-plots", "--out", str(tmp_path / "b"))
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert lines and all(ln.startswith("loomlab batch [") for ln in lines), done.stderr
    assert "2 trials (2 run, 0 already done, 0 failed)" in done.stdout
