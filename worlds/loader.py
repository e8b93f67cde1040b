"""Finding and loading world files.

Bundled worlds live in ``worlds/data/NAME.toml``. :func:`load_world` accepts a bundled name or
the path of any world file; :func:`list_worlds` lists the bundled names.
"""

from __future__ import annotations

import logging
from importlib import resources
from pathlib import Path

from worlds.schema import WorldFileError, parse_world
from worlds.tables import MAX_FILE_BYTES, SCALE_RANGE
from worlds.types import World

log = logging.getLogger(__name__)

#: The default world: the reconstructed corridor of the paper's Fig. 1.
DEFAULT_WORLD = "bamberger-corridor"


def _data_dir() -> Path:
    return Path(str(resources.files("worlds") / "data"))


def list_worlds() -> tuple[str, ...]:
    """Names of the bundled worlds, sorted (the default world among them)."""
    return tuple(sorted(p.stem for p in _data_dir().glob("*.toml")))


def world_path(name_or_path: str | Path) -> Path:
    """The file of a bundled world name, or ``name_or_path`` itself if it is a file path.

    Raises:
        FileNotFoundError: a path that does not exist.
        ValueError: a name that is not a bundled world (the message lists them).
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.parent != Path(".") or p.exists():
        if p.is_dir():
            raise WorldFileError(p, "<file>", "is a directory, not a world file")
        if not p.is_file():
            raise FileNotFoundError(f"world file {str(p)!r} does not exist")
        return p
    candidate = _data_dir() / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise ValueError(
            f"unknown world {str(name_or_path)!r}; bundled worlds: {', '.join(list_worlds())}"
        )
    return candidate


def load_world(name_or_path: str | Path = DEFAULT_WORLD, scale: float | None = None) -> World:
    """Load and validate a world, built at ``scale`` (``None``: the file's own ``scale``).

    Args:
        name_or_path: a bundled world name (see :func:`list_worlds`) or a ``.toml`` path.
        scale: multiply every length of the file by this (1 = bat scale).

    Raises:
        WorldFileError: the file is malformed (names file, key, reason, line).
        ValueError: unknown world name or a non-positive scale.
        FileNotFoundError: the path does not exist.
    """
    if scale is not None and not (isinstance(scale, int | float) and scale > 0):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    if scale is not None and not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:
        raise ValueError(f"scale must be in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}], "
                         f"got {scale:g}")
    path = world_path(name_or_path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise WorldFileError(path, "<file>", f"is {size} bytes; a world file may have at "
                                 f"most {MAX_FILE_BYTES}")
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise WorldFileError(path, "<file>", f"not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise WorldFileError(path, "<file>", f"cannot be read ({exc.strerror or exc})") from None
    world = parse_world(text, path, scale)
    log.debug("loaded world %s from %s at scale %g", world.name, path, world.scale)
    return world
