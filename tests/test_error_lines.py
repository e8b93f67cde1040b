"""How the command line ends a failed command (:mod:`trials.cli.errors`, :func:`main`).

Pinned against the module docstring and docs/cli.md ("Errors", "Outputs"): an input error is
one line ``loomlab COMMAND: error: MESSAGE`` (a file-system error as ``FILE: reason``) with
exit status 1, whitespace folded and long messages cut with an ellipsis; Ctrl-C is
``loomlab COMMAND: interrupted`` with status 130; a command that fails takes back the
``--out`` and ``--csv`` folders it created and left empty.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from tests.cli_helpers import fail
from trials.cli import errors, stats
from trials.cli.main import main


def test_whitespace_and_newlines_fold_to_one_space() -> None:
    """Pins: every run of whitespace, newlines and tabs included, is one space; ends trimmed."""
    assert errors.one_line("  a\n\n b\t\tc  \r\n") == "a b c"


def test_a_long_message_is_cut_to_the_limit_with_an_ellipsis() -> None:
    """Pins: a message over the limit is cut so that with its "..." it is exactly the limit
    long; one of exactly the limit is kept whole."""
    assert errors.one_line("x" * 10, limit=10) == "x" * 10
    cut = errors.one_line("abcdefghijk", limit=10)
    assert cut == "abcdefg..." and len(cut) == 10


def test_a_file_system_error_names_the_file_and_the_reason() -> None:
    """Pins: an OSError with a file name reads ``FILE: reason``, as an input error."""
    exc = FileNotFoundError(2, "No such file or directory", "/no/such.csv")
    assert errors.describe("stats", exc) == \
        "loomlab stats: error: /no/such.csv: No such file or directory"
    assert errors.is_input_error(exc) and errors.is_input_error(ValueError("x"))


def test_any_other_error_says_it_is_a_bug() -> None:
    """Pins: an error that is neither ValueError nor OSError is an internal error, with its
    type, pointing to --debug."""
    assert not errors.is_input_error(KeyError("k"))
    assert errors.describe("run", KeyError("k")) == (
        "loomlab run: internal error (a bug in loomlab): KeyError: 'k'; run again with "
        "--debug for the traceback")


def test_report_writes_one_line_and_returns_status_1() -> None:
    """Pins: report() prints the line (and nothing else) and gives the exit status 1."""
    out = io.StringIO()
    assert errors.report("info", ValueError("bad\nfile"), out) == 1
    assert out.getvalue() == "loomlab info: error: bad file\n"


def test_ctrl_c_is_one_line_and_status_130(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                           capsys) -> None:
    """Pins: an interrupted command says so in one line and exits 130, the shell's status of
    SIGINT, and takes back the --out folder it created."""
    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(stats, "run", interrupted)
    out = tmp_path / "new" / "o"
    assert main(["stats", "p.csv", "--out", str(out)]) == 130
    assert capsys.readouterr().err == "loomlab stats: interrupted\n"
    assert list(tmp_path.iterdir()) == []


def test_a_failed_export_takes_back_its_csv_folder(tmp_path: Path, capsys) -> None:
    """Pins: ``--csv`` is an output folder like ``--out``: an export that fails after
    creating it (the recording is not there) leaves no folder behind."""
    csv = tmp_path / "new" / "tables"
    fail(capsys, ["export", str(tmp_path / "none.mcap"), "--csv", str(csv)], "none.mcap")
    assert list(tmp_path.iterdir()) == []


def test_a_nonzero_status_also_takes_back_empty_folders(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    """Pins: a command that returns a status other than 0 (without raising) has failed too:
    the empty folders it created are taken back."""
    def fails_quietly(args: object) -> int:
        Path(args.out).mkdir(parents=True, exist_ok=True)  # type: ignore[attr-defined]
        return 3

    monkeypatch.setattr(stats, "run", fails_quietly)
    assert main(["stats", "p.csv", "--out", str(tmp_path / "new" / "o")]) == 3
    assert list(tmp_path.iterdir()) == []
