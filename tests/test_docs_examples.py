"""The README's Python quickstarts run as printed, from a fresh working directory, and print
what their comments say (the supervisor's switches, the gap report's arms, the policy's
outcome): the front door's examples cannot rot unnoticed."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"),
                      flags=re.S)


def test_the_readme_has_its_two_quickstarts() -> None:
    blocks = _blocks()
    assert len(blocks) == 2
    assert "Trial(TrialConfig(" in blocks[0] and "gymnasium.make(" in blocks[1]


@pytest.mark.slow
@pytest.mark.parametrize("index", [0, 1])
def test_a_readme_quickstart_runs_as_printed(tmp_path: Path, index: int) -> None:
    code = _blocks()[index]
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.splitlines()
    if index == 0:
        # the comment of the second print, and the gap report: vision reaches the goal, blind
        # does not
        assert lines[1] == "['u_d[b,c]', 'u_d[c,d]', 'u_d[d,e]']", lines
        assert lines[2].split()[:2] == ["goal", "collision"], lines
        assert lines[3].startswith("goal ['u_f[leader]'"), lines
    else:
        assert lines[0].split()[0] == "goal", lines  # the supervisor as a policy
        assert "mount_yaw_error_deg" in lines[-1], lines
