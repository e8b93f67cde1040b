"""A command that fails leaves no folder it created and left empty, and keeps everything else:
folders that were there before, and folders it wrote files in."""

from __future__ import annotations

from pathlib import Path

from cli_helpers import fail

from trials.cli.main import main
from trials.cli.outputs import missing_folders, remove_empty_folders

# a population flies the supervisor's plan: the wall corridor has none, an error after
# --out was checked (and created)
NO_PLAN = ["population", "--world", "wall-corridor", "--no-figures"]


def test_a_failed_command_takes_back_the_folders_it_created(tmp_path: Path, capsys) -> None:
    out = tmp_path / "new" / "a" / "b"
    fail(capsys, [*NO_PLAN, "--out", str(out)], "wall-corridor", "plan")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_command_keeps_a_folder_that_was_there(tmp_path: Path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    fail(capsys, [*NO_PLAN, "--out", str(out / "sub")], "plan")
    assert [p.name for p in tmp_path.iterdir()] == ["mine"] and list(out.iterdir()) == []


def test_a_failed_command_keeps_what_it_wrote(tmp_path: Path, capsys) -> None:
    out = tmp_path / "new" / "run"
    made = missing_folders(out)
    assert made == [tmp_path / "new", out]
    out.mkdir(parents=True)
    (out / "partial.json").write_text("{}")
    remove_empty_folders(made)
    assert (out / "partial.json").read_text() == "{}"
    (out / "partial.json").unlink()
    remove_empty_folders(made)
    assert list(tmp_path.iterdir()) == []


def test_a_command_that_succeeds_keeps_its_folder(tmp_path: Path, capsys) -> None:
    out = tmp_path / "new" / "stats"
    csv = tmp_path / "paths.csv"
    csv.write_text("id,t,x,y\na,0,0,0\na,1,1,0\nb,0.5,0,0.1\nb,1.5,1,0.1\n")
    assert main(["stats", str(csv), "--no-figures", "--out", str(out)]) == 0
    assert (out / "stats.json").is_file()


def test_nothing_is_missing_on_the_way_to_an_existing_folder(tmp_path: Path) -> None:
    assert missing_folders(tmp_path) == []
    assert missing_folders(tmp_path / "a") == [tmp_path / "a"]
