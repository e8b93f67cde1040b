"""Output paths of the commands: checked before any work starts, written atomically.

:func:`check_output_dir` and :func:`check_output_file` run before a trial (or any other work)
starts: an output that cannot be written (a directory where a file is wanted, a path under an
existing file, a device such as ``/dev/null``, a name over the file system's limit, a folder
without write permission) raises :class:`OutputError` naming the option, the path and the
reason, which the command line prints as one line with exit status 1.

``contract.files.atomic_path`` and ``atomic_write_text`` (re-exported here) write a file under
a temporary name in the same folder and rename it into place only when it is complete, so a
crash never leaves a complete-looking, half-written ``results.json``, PNG or HTML file.

:func:`missing_folders` and :func:`remove_empty_folders` let the command line take back the
folders a failed command created and left empty (``loomlab population --out NEW`` that stops
on a world without a plan leaves no ``NEW``); a folder with anything in it is kept.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from contract.files import atomic_path, atomic_write_text

__all__ = ["OutputError", "atomic_path", "atomic_write_text", "check_bag_apart",
           "check_not_input", "check_output_bag", "check_output_dir", "check_output_file",
           "missing_folders", "remove_empty_folders"]


class OutputError(ValueError):
    """An output path that cannot be written; names the option, the path and why."""


def missing_folders(path: str | os.PathLike) -> list[Path]:
    """The folders on the way to ``path`` (``path`` included) that do not exist yet,
    outermost first; empty when ``path`` exists or is not a usable name."""
    try:
        p = Path(path).absolute()
        missing = []
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
    except (OSError, ValueError):
        return []
    return missing[::-1]


def remove_empty_folders(folders: list[Path]) -> None:
    """Remove ``folders`` (as :func:`missing_folders` gave them) that are empty folders,
    innermost first, stopping at the first that is not."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except FileNotFoundError:
            continue
        except OSError:  # not empty, not a folder, or not ours to remove: keep it and above
            return


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_names(option: str, path: Path) -> None:
    base = _existing_ancestor(path.parent if path.parent != path else path)
    limit = _name_max(base if base.is_dir() else Path("."))
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            raise OutputError(f"{option} {path}: the name {part[:40]!r}... is longer than "
                              f"{limit} bytes, the file system's limit")


def _make_folder(option: str, folder: Path, shown: Path) -> None:
    anc = _existing_ancestor(folder)
    if anc.exists() and not anc.is_dir():
        raise OutputError(f"{option} {shown}: {anc} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {shown}: cannot create the folder {folder} "
                          f"({exc.strerror or exc})") from None


def _probe(option: str, folder: Path, shown: Path) -> None:
    """Create and remove a file in ``folder``: the one sure test that it is writable."""
    try:
        fd, name = tempfile.mkstemp(prefix=".loomlab-probe-", dir=folder)
    except OSError as exc:
        raise OutputError(f"{option} {shown}: cannot write in {folder} "
                          f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)


def check_output_dir(path: str | os.PathLike, option: str) -> Path:
    """Make sure ``path`` is (or can be created as) a folder we can write files in; create it.

    Raises:
        OutputError: naming ``option`` (e.g. ``--out``), the path and the reason.
    """
    p = Path(path)
    _check_names(option, p)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {p}: exists and is not a folder")
    _make_folder(option, p, p)
    _probe(option, p, p)
    return p


def check_output_file(path: str | os.PathLike, option: str,
                      suffixes: tuple[str, ...] = ()) -> Path:
    """Make sure the file ``path`` can be written (its folder is created when missing).

    Args:
        suffixes: allowed file name endings (case-insensitive), e.g. ``(".png",)``.

    Raises:
        OutputError: naming ``option``, the path and the reason.
    """
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{option} {str(path)!r}: is not a file name")
    _check_names(option, p)
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputError(f"{option} {p}: must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise OutputError(f"{option} {p}: is a folder, not a file")
    if p.exists() and not p.is_file():
        raise OutputError(f"{option} {p}: exists and is not a regular file")
    _make_folder(option, p.parent, p)
    _probe(option, p.parent, p)
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"{option} {p}: exists and is not writable")
    return p


def check_output_bag(path: str | os.PathLike, option: str) -> Path:
    """Make sure a ROS 2 bag (a folder) can be written at ``path``: its parent folder is
    writable (created when missing), and ``path`` is new or a bag that holds nothing else
    (:func:`trials.recording.ros2_writer.replace_problem`).

    Raises:
        OutputError: naming ``option``, the path and the reason.
    """
    from trials.recording.ros2_writer import replace_problem

    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{option} {str(path)!r}: is not a folder name")
    _check_names(option, p)
    why = replace_problem(p)
    if why is not None:
        raise OutputError(f"{option} {p}: {why}")
    if p.suffix.lower() in (".mcap", ".db3") and not p.is_dir():
        raise OutputError(f"{option} {p}: a ROS 2 bag is a folder (holding {p.stem}.mcap); give "
                          f"the folder's name, e.g. {p.with_suffix('')}")
    _make_folder(option, p.parent, p)
    _probe(option, p.parent, p)
    return p


def check_not_input(path: str | os.PathLike, option: str,
                    inputs: dict[str, str | os.PathLike | None], *,
                    folder_inputs: tuple[str, ...] = (), replaces_folder: bool = False) -> None:
    """Refuse an output ``path`` that is one of the command's ``inputs`` (``{option: path}``;
    ``None`` for one not given) or the same file under another name; one inside an input of
    ``folder_inputs`` (a ROS 2 bag); and with ``replaces_folder`` (the output is a folder that
    replaces what is there) one that holds an input.

    Raises:
        OutputError: naming ``option``, the path and the input.
    """
    out = Path(path).absolute().resolve()
    for name, given in inputs.items():
        if given is None:
            continue
        q = Path(given).absolute().resolve()
        same = out == q or (out.exists() and q.exists() and os.path.samefile(out, q))
        inside = name in folder_inputs and q in out.parents
        holds = replaces_folder and out in q.parents
        if same or inside or holds:
            where = "is" if same else "lies inside" if inside else "holds"
            raise OutputError(f"{option} {path}: {where} the input {name} {given}; write the "
                              "output elsewhere")


def check_bag_apart(bag: str | os.PathLike, option: str,
                    others: dict[str, str | os.PathLike | None]) -> None:
    """Refuse outputs ``others`` (``{option: path}``, None for one not given) that are the ROS
    2 bag folder ``bag`` or lie inside it: a bag's folder holds the bag alone (and a bag is
    replaced only when it does, :func:`check_output_bag`). Checked before any folder is made.

    Raises:
        OutputError: naming both options and paths.
    """
    b = Path(bag).absolute().resolve()
    for name, given in others.items():
        if given is None:
            continue
        o = Path(given).absolute().resolve()
        if o == b or b in o.parents:
            raise OutputError(f"{name} {given}: {'is' if o == b else 'lies inside'} the {option} "
                              f"bag folder {bag}, which holds the bag alone; write it elsewhere")
