"""``loomlab world``: list the bundled worlds, or show one (summary and top-down map).

    loomlab world list
    loomlab world show NAME [--out PNG] [--view PNG] [--scale S]
    loomlab world import FILE.world|FILE.sdf [--out WORLD.toml] [--start X,Y[,HEADING_DEG]]
                         [--goal X0,Y0,X1,Y1] [--name NAME]

``NAME`` is a bundled world name or the path of a world file.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

from worlds.loader import DEFAULT_WORLD, list_worlds, load_world
from worlds.solids import Solid
from worlds.types import World


def register(parser: argparse.ArgumentParser) -> None:
    """Add the ``list`` and ``show`` subcommands to the ``world`` parser."""
    sub = parser.add_subparsers(dest="world_command", metavar="ACTION", title="actions")
    sub.required = True
    sub.add_parser("list", help="list the bundled worlds", description="List the bundled worlds.")
    show = sub.add_parser(
        "show",
        help="print a world's summary; with --out draw its top-down map",
        description="Print a world's landmarks, plan and regions; --out also draws a map "
        "like the paper's Fig. 1.",
    )
    show.add_argument("name", metavar="NAME", help="bundled world name or world-file path")
    show.add_argument("--out", metavar="PNG", help="write the top-down map to this PNG file")
    show.add_argument(
        "--scale",
        type=float,
        default=None,
        metavar="S",
        help="build at this scale (default: the file's scale; 1 = bat scale)",
    )
    show.add_argument(
        "--view",
        metavar="PNG",
        help="render the 320x240 view from the start pose (mean entry point and heading, "
        "eye height) with PyBullet's TinyRenderer and write it to this PNG file",
    )


    imp = sub.add_parser(
        "import",
        help="convert a Gazebo SDF world's static models into a world file",
        description="Convert a Gazebo SDF world (.world or .sdf) into a loomlab world file: "
        "box, cylinder and sphere collisions and OBJ/STL meshes of static models, posed; the "
        "ground plane becomes the ground. Everything not converted is listed.",
    )
    imp.add_argument("file", metavar="FILE", help="the .world or .sdf file")
    imp.add_argument("--out", metavar="WORLD.toml",
                     help="world file to write (default: FILE with the suffix .toml)")
    imp.add_argument("--start", metavar="X,Y[,HEADING_DEG]",
                     help="mean entry point and heading (default: derived for a corridor "
                     "along +x)")
    imp.add_argument("--goal", metavar="X0,Y0,X1,Y1",
                     help="goal line (default: derived for a corridor along +x)")
    imp.add_argument("--name", metavar="NAME", help="world name (default: from FILE)")


def _floats(text: str | None, counts: tuple[int, ...], option: str) -> list[float] | None:
    if text is None:
        return None
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) not in counts or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{option} must be {' or '.join(map(str, counts))} comma-separated "
                         f"numbers, got {text!r}")
    return v


def import_world(args: argparse.Namespace) -> tuple[Path, str, str]:
    """Run the import of ``args`` (see :func:`register`): ``(output path, world-file text,
    report)``, the world-file text checked by the loader before anything is written."""
    from worlds.schema import parse_world
    from worlds.sdf import SdfImportError, import_sdf
    from worlds.tables import WorldFileError

    start = _floats(args.start, (2, 3), "--start")
    goal = _floats(args.goal, (4,), "--goal")
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".toml")
    result = import_sdf(args.file, out=out,
                        start=None if start is None else (start[0], start[1],
                                                          start[2] if len(start) > 2 else 0.0),
                        goal=None if goal is None else ((goal[0], goal[1]), (goal[2], goal[3])),
                        name=args.name)
    try:  # the loader's checks, meshes resolved next to ``out``
        parse_world(result.text, out)
    except WorldFileError as exc:
        # ``out`` does not exist yet: name the SDF file and the shape, not a line of ``out``
        raise SdfImportError(args.file, f"the converted world fails the loader's checks and "
                             f"is not written to {out}: {_imported_key(exc.key, result.solids)}"
                             f": {exc.reason}") from None
    lines = [f"converted {len(result.converted)}:"] + [f"  {c}" for c in result.converted]
    lines.append(f"ground: {result.ground or 'none in the file (the default ground)'}")
    lines.append(f"not converted {len(result.skipped)}:")
    lines += [f"  {s}" for s in result.skipped]
    return out, result.text, "\n".join(lines) + "\n"


def _imported_key(key: str, solids: tuple[Solid, ...]) -> str:
    """A loader key of an imported world, ``obstacles[3].size``, with the shape it was
    converted from (the obstacles are written in the order of ``solids``)."""
    m = re.match(r"obstacles\[(\d+)\]", key)
    if m is None or int(m.group(1)) >= len(solids):
        return key
    return f"{key} (shape {solids[int(m.group(1))].id!r})"


def run(args: argparse.Namespace) -> int:
    """Run ``loomlab world ACTION``; returns the exit status."""
    if args.world_command == "import":
        from contract.files import atomic_write_text

        out, text, report = import_world(args)
        atomic_write_text(out, text)
        sys.stdout.write(report + f"world written to {out}\n")
        return 0
    if args.world_command == "list":
        for name in list_worlds():
            world = load_world(name)
            mark = " (default)" if name == DEFAULT_WORLD else ""
            sys.stdout.write(f"{name}{mark}\n    {world.description}\n")
        return 0
    if args.scale is not None and not (math.isfinite(args.scale) and args.scale > 0):
        raise ValueError(f"--scale must be a positive number, got {args.scale}")
    world = load_world(args.name, scale=args.scale)
    sys.stdout.write(summary(world))
    if args.out:
        from worlds.mapplot import draw_map  # matplotlib only when drawing

        path = draw_map(world, args.out)
        sys.stdout.write(f"map written to {path}\n")
    if args.view:
        path = write_start_view(world, args.view)
        sys.stdout.write(f"start view written to {path}\n")
    return 0


def write_start_view(world: World, out: str | Path, width: int = 320, height: int = 240) -> Path:
    """Render ``world`` from its start pose in a fresh DIRECT client and write a PNG,
    atomically (a write that fails leaves no half-written file and names ``out``)."""
    import cv2
    import pybullet as p

    from contract.files import atomic_path
    from worlds.scene import build_scene, render_view, view_clip

    client = p.connect(p.DIRECT)
    try:
        build_scene(world, client)
        x, y, heading = world.start.pose()
        eye = (x, y, world.start.eye_height)
        near, far = view_clip(world, eye)
        rgb, _ = render_view(client, eye, heading, width=width, height=height, near=near,
                             far=far)
    finally:
        p.disconnect(physicsClientId=client)
    out = Path(out)
    with atomic_path(out) as tmp:  # its folders created; the error names out, not tmp
        if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise ValueError(f"could not write the view to {out}")
    return out


def summary(world: World) -> str:
    """A plain-text summary of a world: regions, landmarks, plans."""
    b, st = world.bounds, world.start
    side = {1: "left", -1: "right", 0: "-"}
    lines = [
        f"{world.name} (scale {world.scale:g}): {world.description}",
        f"  bounds x [{b.x_min:g}, {b.x_max:g}] m, y [{b.y_min:g}, {b.y_max:g}] m",
        f"  start: entry {_seg(st.entry)}, mean ({st.mean[0]:g}, {st.mean[1]:g}) m, "
        f"std {st.position_std:g} m, heading {math.degrees(st.heading):g} ± "
        f"{math.degrees(st.heading_std):g} deg, eye height {st.eye_height:g} m",
        f"  goal: {_seg(world.goal.line)}",
        f"  vehicle speed {world.vehicle.speed:g} m/s, "
        f"intersubjective distance {world.vehicle.intersubjective_distance:g} m",
        f"  landmarks ({len(world.landmarks)}):",
    ]
    for lm in world.landmarks:
        lines.append(
            f"    {lm.id:<6} {lm.kind:<7} at ({lm.position[0]:g}, {lm.position[1]:g}) m, "
            f"radius {lm.radius:g} m, height {lm.height:g} m, passed on the {side[lm.side]}"
        )
    for region in world.wooded_regions:
        where = "polygon" if region.closed else f"edge, woods on the {side[region.side]}"
        lines.append(f"  wooded region: {where}, {len(region.points)} points")
    if world.wooded_regions:
        lines.append(
            "  scenery: "
            f"{sum(1 for s in world.scenery if s.kind == 'tree')} trees, "
            f"{sum(1 for s in world.scenery if s.kind == 'bush')} bushes"
        )
    if world.solids:
        lines.append(f"  obstacles ({len(world.solids)}):")
        for o in world.solids:
            lines.append(f"    {o.id:<12} {o.kind:<8} {_solid_text(o)}, texture {o.texture.kind}")
    if world.controller != "supervisor":
        lines.append(f"  controller: {world.controller}")
    lines.append("  plan: " + (" -> ".join(str(p) for p in world.plan) or "(none)"))
    if world.leader_plan:
        lines.append("  leader plan: " + " -> ".join(str(p) for p in world.leader_plan))
    return "\n".join(lines) + "\n"


def _solid_text(o: Solid) -> str:
    if o.kind == "wall":
        return (f"{len(o.points) - 1} segment(s) from ({o.points[0][0]:g}, {o.points[0][1]:g}) "
                f"to ({o.points[-1][0]:g}, {o.points[-1][1]:g}) m, thickness {o.thickness:g} m, "
                f"height {o.height:g} m")
    at = f"at ({o.position[0]:g}, {o.position[1]:g}) m"
    if o.kind == "box":
        return (f"{at}, size {' x '.join(f'{v:g}' for v in o.size)} m, "
                f"yaw {math.degrees(o.yaw):g} deg")
    if o.kind in ("cylinder", "sphere"):
        return f"{at}, radius {o.radius:g} m, top {o.top:g} m"
    return f"{at}, file {o.mesh.name if o.mesh else '?'}, yaw {math.degrees(o.yaw):g} deg"


def _seg(seg: tuple[tuple[float, float], tuple[float, float]]) -> str:
    (x0, y0), (x1, y1) = seg
    return f"({x0:g}, {y0:g}) - ({x1:g}, {y1:g}) m"
