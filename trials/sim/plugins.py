"""Loading a user's factory from a ``module:factory`` (or ``path/to/file.py:factory``) spec.

``loomlab run --controller my_controllers:make`` imports ``my_controllers`` (from the
installed packages, or ``my_controllers.py`` in the working directory) and calls
``make(ctx)`` once per vehicle with the vehicle's :class:`~trials.sim.vehicle.VehicleContext`.
The factory may be nested in the module (``module:Class.build``).
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

log = logging.getLogger(__name__)


class PluginError(ValueError):
    """A ``module:factory`` spec that cannot be loaded; the message names the spec and why."""


def _module_from_file(path: Path, spec_text: str) -> ModuleType:
    if not path.is_file():
        raise PluginError(f"{spec_text}: no such file {path}")
    name = f"loomlab_plugin_{path.stem}_{abs(hash(path.resolve())):x}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"{spec_text}: {path} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # as an import does: dataclasses and pickle look it up there
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # the user's module failed while importing
        sys.modules.pop(name, None)
        raise PluginError(f"{spec_text}: importing {path} failed ({type(exc).__name__}: "
                          f"{exc})") from exc
    return module


def _is_file_name(name: str) -> bool:
    """Whether a spec's module part names a file (``file.py``, ``path/to/x``)."""
    return name.endswith(".py") or "/" in name or "\\" in name


def _local_file(name: str) -> Path:
    """Where a module ``name`` not on the path is looked for: ``name.py`` in the working
    directory."""
    return Path.cwd() / (name.replace(".", "/") + ".py")


def plugin_file(spec_text: str) -> Path | None:
    """The file of the module a ``MODULE:FACTORY`` spec names, found as :func:`load_factory`
    finds it but without importing it (its own file, not what it imports); ``None`` for a
    spec that is not such a string or a module that cannot be found."""
    if not isinstance(spec_text, str) or ":" not in spec_text:
        return None
    name = spec_text.rpartition(":")[0]
    if _is_file_name(name):
        return Path(name)
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        found = None
    if found is not None and found.origin and Path(found.origin).is_file():
        return Path(found.origin)
    if found is None and _installed(name.split(".")[0]):
        return None  # a missing submodule of an installed package: no local file stands in
    local = _local_file(name)
    return local if local.is_file() else None


def _installed(top: str) -> bool:
    """Whether importlib finds a top-level module or package ``top``."""
    try:
        return importlib.util.find_spec(top) is not None
    except (ImportError, ValueError):
        return False


def _module(name: str, spec_text: str) -> ModuleType:
    if _is_file_name(name):
        return _module_from_file(Path(name), spec_text)
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        local = _local_file(name)
        if exc.name == name.split(".")[0] and local.is_file():
            return _module_from_file(local, spec_text)
        raise PluginError(f"{spec_text}: no module named {exc.name!r}") from exc
    except Exception as exc:
        raise PluginError(f"{spec_text}: importing {name!r} failed ({type(exc).__name__}: "
                          f"{exc})") from exc


def load_factory(spec_text: str) -> Callable[..., Any]:
    """The callable named by ``spec_text`` (``"module:attr"``, ``"module:Class.attr"`` or
    ``"file.py:attr"``).

    Raises:
        PluginError: a malformed spec, a module that cannot be imported, a missing attribute
            or one that is not callable.
    """
    if not isinstance(spec_text, str) or spec_text.count(":") < 1:
        raise PluginError(f"{spec_text!r}: expected MODULE:FACTORY (e.g. my_module:make)")
    module_name, _, attr = spec_text.rpartition(":")
    if not module_name or not attr:
        raise PluginError(f"{spec_text!r}: expected MODULE:FACTORY (e.g. my_module:make)")
    obj: Any = _module(module_name, spec_text)
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{spec_text}: {module_name} has no attribute {attr!r}") from None
    if not callable(obj):
        raise PluginError(f"{spec_text}: {attr!r} is not callable")
    log.debug("loaded factory %s", spec_text)
    return obj
