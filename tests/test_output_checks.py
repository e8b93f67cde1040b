"""The output-path checks of :mod:`trials.cli.outputs`, called directly and through commands.

Each check must refuse, naming the option and the path, what its docstring (and docs/cli.md,
"Outputs") says it refuses, before any work: a folder the process cannot create files in
(``/proc``, which refuses new files even to root, so the test does not depend on the user),
a file name with the wrong ending (compared case-insensitively), a folder where a file is
wanted, a device such as ``/dev/null``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.cli_helpers import fail
from trials.cli.outputs import (
    OutputError,
    check_not_input,
    check_output_bag,
    check_output_dir,
    check_output_file,
    remove_empty_folders,
)

#: a folder that exists and in which no process, root included, can create a file
UNWRITABLE = Path("/proc")


def test_the_unwritable_folder_is_there() -> None:
    """Pins the premise of the tests below (they must not pass for want of /proc)."""
    assert UNWRITABLE.is_dir()


def test_a_folder_that_cannot_be_written_in_is_refused() -> None:
    """Pins: check_output_dir probes the folder: an existing folder that takes no new file is
    refused naming the option and the path."""
    with pytest.raises(OutputError, match=r"^--out /proc: cannot write in /proc"):
        check_output_dir(UNWRITABLE, "--out")


def test_a_file_in_a_folder_that_cannot_be_written_in_is_refused() -> None:
    """Pins: check_output_file probes the file's folder (the file itself does not exist)."""
    with pytest.raises(OutputError, match=r"^--html /proc/v\.html: cannot write in /proc"):
        check_output_file(UNWRITABLE / "v.html", "--html", (".html",))


def test_run_refuses_an_out_folder_it_cannot_write_in_before_the_trial(tmp_path: Path,
                                                                       capsys) -> None:
    """Pins: ``loomlab run --out /proc`` ends at once, in one line, exit status 1."""
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.2", "--out",
                  str(UNWRITABLE)], "--out /proc", "cannot write")


def test_run_refuses_a_record_in_a_folder_it_cannot_write_in(tmp_path: Path, capsys) -> None:
    """Pins: ``--record`` is probed before the trial too, and no results are written."""
    out = tmp_path / "o"
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.2", "--out",
                  str(out), "--record", str(UNWRITABLE / "r.mcap")], "--record", "cannot write")
    assert not (out / "results.json").exists()


@pytest.mark.parametrize("name", ["r.MCAP", "r.Mcap", "r.mcap"])
def test_the_file_ending_is_compared_case_insensitively(tmp_path: Path, name: str) -> None:
    """Pins: the allowed endings are case-insensitive (the docstring of check_output_file)."""
    assert check_output_file(tmp_path / name, "--record", (".mcap",)) == tmp_path / name


@pytest.mark.parametrize(("name", "ending"), [("r.txt", ".mcap"), ("r", ".mcap"),
                                              ("r.mcap.bak", ".mcap")])
def test_a_file_with_another_ending_is_refused(tmp_path: Path, name: str, ending: str) -> None:
    """Pins: a name without an allowed ending is refused, naming the ending wanted."""
    with pytest.raises(OutputError, match=rf"^--record {tmp_path / name}: must end in {ending}"):
        check_output_file(tmp_path / name, "--record", (".mcap",))
    assert not (tmp_path / name).exists()


def test_run_record_with_the_wrong_ending_is_refused_before_the_trial(tmp_path: Path,
                                                                      capsys) -> None:
    """Pins: ``loomlab run --record r.txt`` is one line naming --record and .mcap."""
    fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.2", "--out",
                  str(tmp_path / "o"), "--record", str(tmp_path / "r.txt")],
         "--record", "r.txt", ".mcap")
    assert not (tmp_path / "o" / "results.json").exists()


def test_a_folder_where_a_file_is_wanted_is_refused(tmp_path: Path) -> None:
    """Pins: an existing folder is not a file to write (and is kept)."""
    (tmp_path / "v.mp4").mkdir()
    with pytest.raises(OutputError, match=r": is a folder, not a file$"):
        check_output_file(tmp_path / "v.mp4", "--video", (".mp4",))
    assert (tmp_path / "v.mp4").is_dir()


def test_a_device_is_not_a_file_to_write() -> None:
    """Pins: /dev/null exists, is writable, and is not a regular file: refused."""
    assert os.access(os.devnull, os.W_OK)
    with pytest.raises(OutputError, match=r"^--out /dev/null: exists and is not a regular file"):
        check_output_file(os.devnull, "--out")


@pytest.mark.parametrize("given", ["", ".", ".."])
def test_a_path_without_a_file_name_is_refused(tmp_path: Path, given: str) -> None:
    """Pins: '', '.' and '..' name no file; refused naming the option."""
    with pytest.raises(OutputError, match=r"^--out .*: is not a file name$"):
        check_output_file(given, "--out")


def test_a_bag_path_ending_in_db3_is_refused(tmp_path: Path) -> None:
    """Pins: a ROS 2 bag is a folder: a path ending in .db3 (or .mcap) is refused, suggesting
    the folder's name."""
    with pytest.raises(OutputError, match=r"a ROS 2 bag is a folder .* e\.g\. .*/run$"):
        check_output_bag(tmp_path / "run.db3", "--ros2")


def test_an_output_under_another_name_for_the_input_is_refused(tmp_path: Path) -> None:
    """Pins: a hard link to the input is the input (the same file under another name)."""
    src = tmp_path / "run.mcap"
    src.write_bytes(b"x")
    os.link(src, tmp_path / "again.mcap")
    with pytest.raises(OutputError, match=r"is the input recording"):
        check_not_input(tmp_path / "again.mcap", "--out", {"recording": src})


def test_an_output_folder_that_holds_an_input_is_refused_only_when_replaced(tmp_path: Path
                                                                            ) -> None:
    """Pins: with ``replaces_folder`` an output folder holding an input is refused ("holds");
    without it the same folder is fine (files are written beside the input)."""
    src = tmp_path / "d" / "run.mcap"
    src.parent.mkdir()
    src.write_bytes(b"x")
    check_not_input(tmp_path / "d", "--csv", {"recording": src})
    with pytest.raises(OutputError, match=rf"^--ros2 {tmp_path / 'd'}: holds the input "
                                          rf"recording {src}"):
        check_not_input(tmp_path / "d", "--ros2", {"recording": src}, replaces_folder=True)


def test_an_output_inside_a_folder_input_is_refused(tmp_path: Path) -> None:
    """Pins: an output inside an input of ``folder_inputs`` (a bag folder) "lies inside" it;
    inside an input that is not a folder input it is not refused."""
    bag = tmp_path / "bag"
    bag.mkdir()
    with pytest.raises(OutputError, match=r": lies inside the input --bag "):
        check_not_input(bag / "p.csv", "--out", {"--bag": bag}, folder_inputs=("--bag",))
    check_not_input(bag / "p.csv", "--out", {"--world": bag})


def test_taking_back_folders_skips_one_already_gone(tmp_path: Path) -> None:
    """Pins: remove_empty_folders goes on past a folder that is no longer there (removed by
    the command itself) and removes the empty ones above it."""
    outer, inner = tmp_path / "a", tmp_path / "a" / "b"
    outer.mkdir()  # inner was never made, or already removed
    remove_empty_folders([outer, inner])
    assert not outer.exists()


def test_a_path_under_a_file_names_the_file(tmp_path: Path, capsys) -> None:
    """Pins the line of docs/cli.md ("Errors"): ``--record out/x/r.mcap`` where ``out/x`` is a
    file says ``--record out/x/r.mcap: out/x is a file, not a folder``, before the trial."""
    blocker = tmp_path / "x"
    blocker.write_text("not a folder")
    record = blocker / "r.mcap"
    line = fail(capsys, ["run", "--perception", "truth", "--no-video", "--duration", "0.2",
                         "--out", str(tmp_path / "o"), "--record", str(record)], "--record")
    assert line == f"loomlab run: error: --record {record}: {blocker} is a file, not a folder"
    assert blocker.read_text() == "not a folder"
