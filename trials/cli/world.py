"""``loomlab world``: :mod:`worlds.cli` with its output files checked before any work and
written atomically (:mod:`trials.cli.outputs`)."""

from __future__ import annotations

import argparse
import math
import sys

from trials.cli.outputs import atomic_path, check_output_file
from worlds import cli as world_cli

register = world_cli.register


def run(args: argparse.Namespace) -> int:
    """``loomlab world list`` as in :mod:`worlds.cli`; ``show`` and ``import`` with checked,
    atomic outputs."""
    if args.world_command == "import":
        from pathlib import Path

        check_output_file(args.out or Path(args.file).with_suffix(".toml"), "--out", (".toml",))
        out, text, report = world_cli.import_world(args)
        with atomic_path(out) as tmp:
            tmp.write_text(text, encoding="utf-8")
        sys.stdout.write(report + f"world written to {out}\n")
        return 0
    if args.world_command != "show":
        return world_cli.run(args)
    for option in ("out", "view"):
        if getattr(args, option):
            check_output_file(getattr(args, option), f"--{option}", (".png",))
    if args.scale is not None and not (math.isfinite(args.scale) and args.scale > 0):
        raise ValueError(f"--scale must be a positive number, got {args.scale}")
    from worlds.loader import load_world

    world = load_world(args.name, scale=args.scale)
    sys.stdout.write(world_cli.summary(world))
    if args.out:
        from worlds.mapplot import draw_map  # matplotlib only when drawing

        with atomic_path(args.out) as tmp:
            draw_map(world, tmp)
        sys.stdout.write(f"map written to {args.out}\n")
    if args.view:  # atomic itself, and its error names args.view (not a temporary name)
        world_cli.write_start_view(world, args.view)
        sys.stdout.write(f"start view written to {args.view}\n")
    return 0
