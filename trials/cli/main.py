"""The ``loomlab`` command line.

Each subcommand lives in its own module, which provides ``register(parser)`` (adds the
subcommand's arguments) and ``run(args) -> int``. Modules are imported only when their
subcommand runs, so ``loomlab --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys
from collections.abc import Sequence

from trials.cli.errors import report
from trials.pybullet_banner import import_pybullet_quietly

# name -> (module, one-line help). Add a subcommand by adding a line here.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("trials.cli.run", "the main job: a vision-in-the-loop trial in a corridor"),
    "gap": ("trials.cli.gap", "sim-to-real gap: one seed with truth, vision and blind perception"),
    "demo": ("trials.cli.demo", "kinematic leader-follower demo with u_f, Fig. 8-style PNG"),
    "world": ("trials.cli.world", "list, draw (top-down map) or import (SDF) worlds"),
    "info": ("trials.cli.info", "what a .mcap or a ROS bag holds: topics, counts, duration"),
    "replay": ("trials.cli.replay", "replay a recording, real footage or a ROS bag through vision"),
    "export": ("trials.cli.export", "export a recording: mp4 with overlay, CSV tables, ROS 2 bag"),
    "view": ("trials.cli.view", "show a recording in MeshCat (browser), or write it as one HTML"),
    "population": ("trials.cli.population", "a Poisson population: paths CSV, statistics, figures"),
    "stats": ("trials.cli.stats", "the paper's path statistics on your own trajectories CSV"),
    "paper": ("trials.cli.paper", "the paper's claims against the simulation, as one table"),
    "batch": ("trials.cli.batch", "many trials: seeds x swept settings, local processes or Ray"),
}


#: a value that starts with a minus sign and a digit: a negative number or a list of numbers
#: (``-8,0,0``, ``-16,0``, ``-3:2``, ``-1e-3``); no loomlab option looks like one
NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.,:eE+-]*$")


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that takes a negative comma or colon list as an option's value.

    argparse reads ``--mount-error -8,0,0`` as the option ``-8,0,0`` ("expected one
    argument"), since only a plain negative number (``-8``, ``-0.5``) counts as a value: this
    parser, and each subcommand's (argparse gives subparsers the parent's class), counts
    every :data:`NEGATIVE_VALUE` as one, so ``--mount-error -8,0,0``, ``--principal-error
    -16,0``, ``world import --start -2,0,0`` and ``batch --seeds -3:2`` reach their option's
    own check (``--opt=-8,0,0`` works as well).
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = NEGATIVE_VALUE


def _formatter(prog: str) -> argparse.HelpFormatter:
    # Wide enough that every subcommand's help stays on one line in any terminal.
    return argparse.HelpFormatter(prog, max_help_position=20, width=110)


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and the (still empty) parser of each subcommand."""
    parser = Parser(
        prog="loomlab",
        description="Vision-in-the-loop steering testbed (Kong et al., paired bat flight).",
        formatter_class=_formatter,
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error instead of its one-line message")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    commands = {
        name: sub.add_parser(name, help=help_text, description=help_text,
                             formatter_class=_formatter)
        for name, (_, help_text) in SUBCOMMANDS.items()
    }
    return parser, commands


#: the options that name an output folder or file (``--out``; ``export --csv``)
OUTPUT_OPTIONS = ("out", "csv")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``loomlab`` console command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # anywhere on the line: `loomlab run ... --debug` works too
    argv = [a for a in argv if a != "--debug"]
    parser, commands = build_parser()
    # The first token that is not an option names the subcommand; only its module is imported.
    name = next((a for a in argv if not a.startswith("-")), None)
    if name in commands:
        import_pybullet_quietly()
        module = importlib.import_module(SUBCOMMANDS[name][0])
        module.register(commands[name])
    else:
        module = None
    args, extra = parser.parse_known_args(argv)
    if extra:  # named by the subcommand, with its usage: `loomlab run: error: ...`
        (commands[name] if module is not None else parser).error(
            f"unrecognized arguments: {' '.join(extra)}")
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    if module is None:
        parser.print_help()
        return 2
    from trials.cli.outputs import missing_folders, remove_empty_folders

    # the output folders this command may create: taken back if it fails and leaves them empty
    made = [f for option in OUTPUT_OPTIONS
            if isinstance(getattr(args, option, None), (str, os.PathLike))
            for f in missing_folders(getattr(args, option))]
    succeeded = False
    try:
        status = int(module.run(args) or 0)
        succeeded = status == 0
        return status
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        sys.stderr.write(f"loomlab {name}: interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - every error ends as one line (trials.cli.errors)
        if debug:
            raise
        raise SystemExit(report(str(name), exc)) from None
    finally:
        if not succeeded:
            remove_empty_folders(made)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
