"""Validated reading of a world file's TOML tables, and the error that names what is wrong.

:class:`WorldFileError` names the file, the dotted key (``landmarks[2].radius``), the reason
and, when it can be found, the line. :class:`_Table` reads one TOML table: typed, checked
values (numbers finite and in range, strings from a set, points, colours) and a refusal of
unknown keys. :mod:`worlds.schema` builds the world from these.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

#: Resource bounds of a world file, refused before any scenery is generated or mesh is built
#: (docs/worlds.md, "Limits"): the file's size in bytes, the nesting depth of its tables and
#: arrays, the number of landmarks, of wooded regions, of bodies (landmarks plus the scenery
#: the wooded regions ask for) and of parts of one landmark's mesh (tree limbs and foliage
#: clusters, branch twigs), and the range of the scale.
MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 16
MAX_LANDMARKS = 500
MAX_WOODED_REGIONS = 64
MAX_BODIES = 2_000
MAX_PARTS = 32
SCALE_RANGE = (1e-3, 1e3)

KeyPath = tuple[str | int, ...]

#: The largest magnitude of any number in a world file (metres, degrees, densities alike):
#: larger coordinates would ask for absurd amounts of scenery or overflow.
MAX_MAGNITUDE = 1e5
#: The largest integer (seeds, part counts) in a world file.
MAX_INTEGER = 2**31 - 1


# ---------------------------------------------------------------------------------------------
# Errors


def format_key(key: KeyPath) -> str:
    """``("landmarks", 2, "radius")`` -> ``"landmarks[2].radius"``."""
    out = ""
    for part in key:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out or "<file>"


class WorldFileError(ValueError):
    """A world file that cannot be loaded.

    Attributes:
        path: the file (or ``"<string>"``).
        key: the dotted key, e.g. ``"landmarks[2].radius"`` (``"<file>"`` for the whole file).
        reason: what is wrong, in words.
        line: 1-based line of the key in the file, or ``None`` when it cannot be located.
    """

    def __init__(self, path: str | Path, key: str, reason: str, line: int | None = None):
        self.path = str(path)
        self.key = " ".join(str(key).split())
        self.reason = " ".join(str(reason).split())  # one line, whatever the reason's source
        self.line = line
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {self.key}: {self.reason}")


def _strip_comment(line: str) -> str:
    """``line`` without a trailing ``# comment`` (``#`` inside quotes is kept)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def _split_dotted(name: str) -> list[str]:
    return [p.strip().strip("\"'") for p in name.split(".")]


def locate_key(text: str, key: KeyPath) -> int | None:
    """The 1-based line in TOML ``text`` where ``key`` (or its nearest parent) is written.

    Tracks ``[table]`` and ``[[array]]`` headers (counting array elements) and ``key =`` lines.
    Returns the line of the key itself, else of the deepest parent found (for a key inside an
    inline table or a missing key, the line of its table), else ``None``.
    """
    target = tuple(key)
    array_count: dict[tuple[str, ...], int] = {}
    current: tuple[str | int, ...] = ()
    best: tuple[int, int] | None = None  # (depth matched, line)

    def resolve(names: list[str]) -> tuple[str | int, ...]:
        out: list[str | int] = []
        for i, n in enumerate(names):
            out.append(n)
            prefix = tuple(names[: i + 1])
            if i < len(names) - 1 and prefix in array_count:
                out.append(array_count[prefix])
        return tuple(out)

    def consider(path: tuple[str | int, ...], lineno: int) -> bool:
        nonlocal best
        n = len(path)
        if n and path == target[:n]:
            if n == len(target):
                return True
            if best is None or n > best[0]:
                best = (n, lineno)
        return False

    for lineno, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        m = re.match(r"^\[\[\s*(.+?)\s*\]\]$", line)
        if m:
            names = _split_dotted(m.group(1))
            name_t = tuple(names)
            array_count[name_t] = array_count.get(name_t, -1) + 1
            current = resolve(names[:-1] + [names[-1]]) + (array_count[name_t],)
            if consider(current, lineno):
                return lineno
            continue
        m = re.match(r"^\[\s*(.+?)\s*\]$", line)
        if m:
            current = resolve(_split_dotted(m.group(1)))
            if consider(current, lineno):
                return lineno
            continue
        m = re.match(r"^([A-Za-z0-9_\-.\"' ]+?)\s*=", line)
        if m and consider(current + tuple(_split_dotted(m.group(1))), lineno):
            return lineno
    return best[1] if best else None


class _Context:
    """The file being parsed: builds located :class:`WorldFileError` s."""

    def __init__(self, path: str | Path, text: str, files_dir: str | Path | None = None):
        self.path = str(path)
        self.text = text
        self.files_dir = None if files_dir is None else Path(files_dir)

    def error(self, key: KeyPath, reason: str) -> WorldFileError:
        return WorldFileError(self.path, format_key(key), reason, locate_key(self.text, key))


_MISSING = object()


class _Table:
    """One TOML table being read: typed getters, then :meth:`finish` rejects unknown keys."""

    def __init__(self, ctx: _Context, data: Any, key: KeyPath):
        if not isinstance(data, dict):
            raise ctx.error(key, f"must be a table, got {_type_name(data)}")
        self.ctx, self.data, self.key = ctx, data, key
        self.used: set[str] = set()

    def get(self, name: str, default: Any = _MISSING) -> tuple[bool, Any]:
        """``(present, value)``; a missing key gives ``(False, default)`` or raises if required."""
        self.used.add(name)
        if name in self.data:
            return True, self.data[name]
        if default is _MISSING:
            raise self.ctx.error(self.key + (name,), "required key is missing")
        return False, default

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        return self.get(name, default)[1]

    def err(self, name: str | int, reason: str, *sub: str | int) -> WorldFileError:
        return self.ctx.error(self.key + (name, *sub), reason)

    def string(self, name: str, default: Any = _MISSING, choices: tuple[str, ...] = ()) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if not isinstance(v, str):
            raise self.err(name, f"must be a string, got {_type_name(v)}")
        if choices and v not in choices:
            raise self.err(name, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def number(
        self,
        name: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        at_most: float | None = None,
    ) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        x = _as_float(v)
        if x is None:
            raise self.err(name, f"must be a number, got {_type_name(v)} {_short(v)}"
                           + (" (numbers must be finite)" if isinstance(v, float) else ""))
        if abs(x) > MAX_MAGNITUDE:
            raise self.err(name, f"must be within ±{MAX_MAGNITUDE:g}, got {x:g}")
        if positive and not x > 0:
            raise self.err(name, f"must be > 0, got {x:g}")
        if nonnegative and x < 0:
            raise self.err(name, f"must be >= 0, got {x:g}")
        if at_most is not None and x > at_most:
            raise self.err(name, f"must be <= {at_most:g}, got {x:g}")
        return x

    def integer(self, name: str, default: Any = _MISSING, *, minimum: int | None = None,
                maximum: int = MAX_INTEGER) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(name, f"must be an integer, got {_type_name(v)}")
        if minimum is not None and v < minimum:
            raise self.err(name, f"must be >= {minimum}, got {_short(v)}")
        if v > maximum:
            raise self.err(name, f"must be <= {maximum}, got {_short(v)}")
        return v

    def vector(self, name: str, n: int, default: Any = _MISSING) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        return self._vector(v, n, (name,))

    def _vector(self, v: Any, n: int, sub: tuple[str | int, ...]) -> tuple[float, ...]:
        what = {2: "[x, y]", 3: "[r, g, b]"}.get(n, f"{n} numbers")
        if not isinstance(v, list) or len(v) != n:
            raise self.ctx.error(
                self.key + sub, f"must be an array {what}, got {_type_name(v)} {_short(v)}"
            )
        out = []
        for x in v:
            f = _as_float(x)
            if f is None:
                raise self.ctx.error(self.key + sub,
                                     f"must hold finite numbers, got {_type_name(x)} {_short(x)}")
            if abs(f) > MAX_MAGNITUDE:
                raise self.ctx.error(self.key + sub,
                                     f"must hold numbers within ±{MAX_MAGNITUDE:g}, got {f:g}")
            out.append(f)
        return tuple(out)

    def points(self, name: str, minimum: int, default: Any = _MISSING,
               maximum: int = 10_000) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if not isinstance(v, list) or len(v) < minimum:
            raise self.err(
                name, f"must be an array of at least {minimum} points [x, y], got {_short(v)}"
            )
        if len(v) > maximum:
            raise self.err(name, f"must have at most {maximum} points, got {len(v)}")
        return tuple(self._vector(p, 2, (name, i)) for i, p in enumerate(v))

    def interval(self, name: str, default: Any = _MISSING, *, positive: bool = False) -> Any:
        if name not in self.data and default is not _MISSING:
            self.used.add(name)
            return default
        v = self.vector(name, 2)
        if not v[0] < v[1]:
            raise self.err(name, f"must be [low, high] with low < high, got {list(v)}")
        if positive and v[0] <= 0:
            raise self.err(name, f"must be positive, got {list(v)}")
        return v

    def table(self, name: str, required: bool = False) -> _Table:
        v = self.raw(name, _MISSING if required else {})
        return _Table(self.ctx, v, self.key + (name,))

    def finish(self, optional: tuple[str, ...] = ()) -> None:
        """Refuse a key that was not read, listing the keys allowed here: those read, and
        ``optional``, the ones read only in some files (e.g. ``[plan] leader``)."""
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            allowed = ", ".join(sorted(set(self.used) | set(optional)))
            raise self.err(unknown[0], f"unknown key (allowed here: {allowed})")


def _as_float(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    try:
        f = float(v)
    except OverflowError:  # an integer beyond any float
        return None
    return f if math.isfinite(f) else None


def _type_name(v: Any) -> str:
    return {
        bool: "a boolean", int: "an integer", float: "a float", str: "a string",
        list: "an array", dict: "a table",
    }.get(type(v), type(v).__name__)  # fmt: skip


def _short(v: Any) -> str:
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**30:
        return f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    try:
        s = repr(v)
    except (RecursionError, ValueError):  # deeply nested values; ints past str()'s digit limit
        return f"<{_type_name(v)}>"
    return s if len(s) <= 40 else s[:37] + "..."
