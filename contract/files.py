"""Outputs are written atomically: under a temporary name in the same folder, renamed into
place only when complete, so a crash never leaves a complete-looking, half-written file
(``results.json``, a PNG, an HTML page, a CSV).

Every package that writes files uses these (docs/architecture.md, "Rules the code keeps").
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path next to ``path`` (same suffix, so writers that go by the suffix pick
    the right format); renamed to ``path`` when the block ends without an error, removed
    otherwise. Parent folders are created."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{p.stem[:40]}.", suffix=f".tmp{p.suffix}",
                                dir=p.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 -> the mode a plain write gives
        os.replace(tmp, p)
    except OSError as exc:
        raise _naming(exc, tmp, p) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _naming(exc: OSError, tmp: Path, path: Path) -> OSError:
    """``exc`` naming ``path`` where it names the temporary file ``tmp`` or no file at all
    (a write that failed part-way), so that the error a user sees names the output they
    asked for, not a hidden ``.name.xxxx.tmp`` file; an error about another file as it is."""
    named = exc.filename
    try:
        ours = named is None or os.path.abspath(os.fsdecode(named)) == os.path.abspath(tmp)
    except TypeError:  # a file descriptor, or something else that is not a path
        ours = False
    if not ours or exc.errno is None:
        return exc
    try:
        return type(exc)(exc.errno, exc.strerror or os.strerror(exc.errno), str(path))
    except TypeError:  # a subclass with another signature: keep it as it was
        return exc


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`), synced to disk."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    return atomic_write_bytes(path, text.encode(encoding))
