"""Options whose value starts with a minus sign take it as documented (``--opt -8,0,0``), not
only as ``--opt=-8,0,0``: argparse alone reads ``-8,0,0`` as an unknown option ("expected one
argument"). Parse only: no trial runs."""

from __future__ import annotations

import importlib

import pytest

from trials.cli.main import SUBCOMMANDS, build_parser, main


def parse(argv: list[str]):
    parser, commands = build_parser()
    importlib.import_module(SUBCOMMANDS[argv[0]][0]).register(commands[argv[0]])
    return parser.parse_args(argv)


def test_run_mount_and_principal_errors() -> None:
    args = parse(["run", "--mount-error", "-8,0,0", "--principal-error", "-16,-2.5"])
    assert args.mount_error == (-8.0, 0.0, 0.0)
    assert args.principal_error == (-16.0, -2.5)
    assert parse(["run", "--mount-error=-8,0,0"]).mount_error == (-8.0, 0.0, 0.0)


def test_gap_mount_error() -> None:
    assert parse(["gap", "--mount-error", "-.5,1e-3,-2"]).mount_error == (-0.5, 1e-3, -2.0)


def test_world_import_start_and_goal() -> None:
    args = parse(["world", "import", "x.sdf", "--start", "-2,0,0", "--goal", "-1,-2,3,4"])
    assert (args.start, args.goal) == ("-2,0,0", "-1,-2,3,4")


def test_batch_seeds() -> None:
    assert parse(["batch", "--seeds", "-3:2", "--out", "b"]).seeds == "-3:2"


def test_stats_and_population_windows() -> None:
    assert parse(["stats", "p.csv", "--window", "-5e3", "-1"]).window == [-5000.0, -1.0]
    assert parse(["population", "--window", "-10", "20"]).window == [-10.0, 20.0]


def test_batch_negative_seeds_reach_their_own_check(tmp_path, capsys) -> None:
    """Not a usage error about the option: the seeds' own one line (exit 1)."""
    with pytest.raises(SystemExit) as info:
        main(["batch", "--seeds", "-3:2", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert info.value.code == 1 and "expected one argument" not in err, err
    assert "--seeds" in err and err.count("\n") == 1, err


def test_an_unknown_option_is_still_one() -> None:
    with pytest.raises(SystemExit) as info:
        parse(["run", "--mount-eror", "1,2,3"])
    assert info.value.code == 2
