"""The `loomlab` console command."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from trials.cli.main import SUBCOMMANDS, main

LOOMLAB = Path(sys.executable).with_name("loomlab")


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LOOMLAB), *args], capture_output=True, text=True, timeout=120,
                          env={"COLUMNS": "60", "PATH": "/usr/bin:/bin"})


def test_help_lists_every_subcommand_on_one_line() -> None:
    out = _run("--help")
    assert out.returncode == 0, out.stderr
    for name, (_, help_text) in SUBCOMMANDS.items():
        assert re.search(rf"^\s+{name}\s+{re.escape(help_text)}$", out.stdout, re.M), out.stdout


def test_demo_writes_png_and_prints_alpha_and_lambda(tmp_path: Path) -> None:
    out = _run("demo", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    png = tmp_path / "following.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    alpha = float(re.search(r"final alpha\s+=\s+(\S+) deg", out.stdout).group(1))
    lam = float(re.search(r"final lambda\s+=\s+(\S+) 1/s", out.stdout).group(1))
    assert abs(alpha) < 0.1 and abs(lam) < 1e-3


def test_bad_argument_gives_a_one_line_error(tmp_path: Path) -> None:
    out = _run("demo", "--out", str(tmp_path), "--k", "-1")
    assert out.returncode == 1
    assert "k must be a finite number > 0" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_an_unknown_option_is_named_by_its_subcommand(command: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown option after a subcommand ends as that subcommand's usage error (exit 2,
    its usage, ``loomlab COMMAND: error: ...``), not the top-level parser's; nothing runs.
    (Where the subcommand misses a required argument or takes the stray value as its
    positional, argparse names that first: still the subcommand's error.)"""
    with pytest.raises(SystemExit) as exc:
        main([command, "--bogus-option", "7"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.rstrip().splitlines()
    assert any(line.startswith(f"usage: loomlab {command}") for line in err)
    assert err[-1].startswith(f"loomlab {command}: error: ")


@pytest.mark.parametrize("argv", [["run"], ["world", "list"], ["info", "x.mcap"],
                                  ["replay", "x.mcap"], ["stats", "paths.csv"]])
def test_an_unknown_option_is_reported_as_unrecognized(argv: list[str],
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """With the subcommand's arguments complete, the stray option itself is named."""
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--bogus-option", "7"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.rstrip().endswith(
        f"loomlab {argv[0]}: error: unrecognized arguments: --bogus-option 7")


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_every_subcommand_prints_its_help(command: str, capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    """argparse formats help strings with %: a bare % in one (e.g. '±5%') crashes --help."""
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: loomlab " + command in capsys.readouterr().out
