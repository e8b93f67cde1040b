"""Settings overrides of a replay (``loomlab replay --set vision.tracker.detector.threshold=30``):
parsed, typed against the config field they set, and applied to frozen settings dataclasses."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from trials.recording.errors import OneLineError

log = logging.getLogger(__name__)


class SettingError(OneLineError):
    """A ``--set`` item (or a recorded setting) that cannot be applied; names the setting and
    why, on one line."""


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["vision.tracker.detector.threshold=30", ...]`` -> ``{"vision.tracker...": 30}``.

    Values are read as JSON when they parse (``30``, ``0.5``, ``true``, ``[8, 6]``), else kept
    as strings. Raises ValueError naming a malformed item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise SettingError(f"setting {item!r} must look like KEY.PATH=VALUE, e.g. "
                             "vision.tracker.detector.threshold=30")
        if key.split(".")[0] not in SETTING_ROOTS or "." not in key:
            raise SettingError(f"setting {key}: only vision.* and supervisor.* settings can be "
                             f"changed")
        if len(raw) > 10_000:
            raise SettingError(f"setting {key}: value of {len(raw)} characters is too long")
        try:
            out[key] = json.loads(raw)
        except (json.JSONDecodeError, RecursionError):
            out[key] = raw.strip()
    return out


#: The settings ``--set`` may change: the estimator's (``vision.``) and the supervisor's.
SETTING_ROOTS = ("vision", "supervisor")
#: Integers of a setting fit in 32 bits (OpenCV's int parameters).
_INT_LIMIT = 2**31 - 1


def typed_value(hint: Any, value: Any, full: str) -> Any:
    """``value`` (JSON data) checked against the type ``hint`` of a config field, converted
    where JSON cannot say it (a list for a tuple, an integer for a float).

    Raises ValueError naming the setting, the type it needs and the value given."""
    def bad(need: str) -> ValueError:
        return SettingError(f"setting {full}: must be {need}, got {_shown(value)}")

    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        choices = typing.get_args(hint)
        if value not in choices or isinstance(value, bool) != isinstance(choices[0], bool):
            raise bad("one of " + ", ".join(map(repr, choices)))
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return typed_value(arg, value, full)
            except ValueError as exc:
                errors.append(str(exc))
        raise bad(" or ".join(str(a) for a in args)) if len(errors) != 1 else SettingError(
            errors[0])
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise bad(f"an array ({hint})")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(typed_value(args[0], v, full) for v in value)
        if len(value) != len(args):
            raise bad(f"an array of {len(args)} ({hint})")
        return tuple(typed_value(a, v, full) for a, v in zip(args, value, strict=True))
    if hint is bool:
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
        if abs(value) > _INT_LIMIT:
            raise bad(f"an integer within ±{_INT_LIMIT}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad("a number")
        try:
            f = float(value)
        except OverflowError:
            raise bad("a finite number") from None
        if not math.isfinite(f):
            raise bad("a finite number")
        return f
    if hint is str:
        if not isinstance(value, str):
            raise bad("a string")
        return value
    return value  # a type without a JSON form of its own: the config's own check decides


def overrides_under(overrides: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    n = len(prefix) + 1
    return {k[n:]: v for k, v in overrides.items() if k.startswith(prefix + ".")}


def apply_overrides(config: Any, overrides: Mapping[str, Any], what: str) -> Any:
    """A copy of the (nested, frozen) dataclass ``config`` with dotted-path fields changed.

    Raises ValueError naming an unknown key or a value the config rejects."""
    for key, value in overrides.items():
        config = _set_path(config, key.split("."), value, f"{what}.{key}")
    return config


def _set_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise SettingError(f"setting {full}: {type(obj).__name__} has no fields")
    names = {f.name for f in dataclasses.fields(obj)}
    head = path[0]
    if head not in names:
        raise SettingError(f"setting {full}: unknown field {head!r} of {type(obj).__name__} "
                         f"(known: {', '.join(sorted(names))})")
    current = getattr(obj, head)
    if len(path) > 1:
        new = _set_path(current, path[1:], value, full)
    elif dataclasses.is_dataclass(current) and value is None and _optional(obj, head):
        new = None  # an optional group switched off (vision.region_tau=null)
    elif dataclasses.is_dataclass(current):
        if not isinstance(value, Mapping):
            raise SettingError(f"setting {full}: is a group of settings; set one of its fields "
                               f"({full}.NAME=VALUE) or give a JSON object"
                               + (" (or null)" if _optional(obj, head) else ""))
        new = apply_overrides(current, {str(k): v for k, v in value.items()}, full)
    else:
        try:
            hint = typing.get_type_hints(type(obj))[head]
        except Exception:  # noqa: BLE001 - an unresolvable annotation: no type to check
            hint = typing.Any
        new = typed_value(hint, value, full)
    try:
        return replace(obj, **{head: new})
    except (TypeError, ValueError) as exc:
        raise SettingError(f"setting {full}={_shown(value)} rejected: {exc}") from None


def _optional(obj: Any, name: str) -> bool:
    """Whether the dataclass field ``name`` of ``obj`` may be None (``X | None``)."""
    try:
        hint = typing.get_type_hints(type(obj))[name]
    except Exception:  # noqa: BLE001 - an unresolvable annotation: not known to be optional
        return False
    return (typing.get_origin(hint) in (typing.Union, types.UnionType)
            and type(None) in typing.get_args(hint))


def _shown(value: Any) -> str:
    try:
        shown = repr(value)
    except ValueError:  # an integer past Python's digit limit for str()
        shown = "<a very long integer>"
    return shown if len(shown) <= 60 else shown[:57] + "..."
