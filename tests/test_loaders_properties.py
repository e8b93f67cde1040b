"""Property-based tests of every input boundary: a clear error or a valid result, never
another exception.

Hypothesis generates malformed world files, camera YAML, odometry CSV, recordings (cut,
overwritten bytes and length fields, edited messages) and ``--set`` values. Each example must
either load, or raise a :class:`ValueError` (every loomlab input error is one) whose message is
one line naming the file. The fast suite runs a few examples per loader, derandomized; set
``LOOMLAB_PROPERTY_EXAMPLES=2000`` for the long run (docs/cli.md, "Errors")::

    LOOMLAB_PROPERTY_EXAMPLES=2000 .venv/bin/python -m pytest -q \\
        tests/test_loaders_properties.py --hypothesis-show-statistics
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import struct
import tempfile
from pathlib import Path
from typing import Any

import hostile
import pytest
import recording_stream as rs
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from controllers.supervisor import SupervisorConfig
from trials.cli.info import info_dict
from trials.recording.footage import read_camera_yaml, read_odometry_csv
from trials.recording.landmarks_file import read_landmarks_csv
from trials.recording.overrides import apply_overrides, overrides_under, parse_overrides
from trials.recording.reader import open_recording
from trials.recording.ticks import meta_from_dict
from vision.estimator import EstimatorConfig
from worlds.schema import parse_world

EXAMPLES = int(os.environ.get("LOOMLAB_PROPERTY_EXAMPLES", "25"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 100,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


def clear_error_or(fn, *args: Any, name: str = "") -> Any:
    """``fn(*args)``; a ValueError must be one line naming ``name``; anything else fails."""
    try:
        out = fn(*args)
    except ValueError as exc:
        msg = str(exc)
        assert "\n" not in msg, msg
        assert name in msg, msg
        event(f"error: {type(exc).__name__}")
        return None
    event("valid")
    return out


def load_text(fn, text: str, name: str) -> Any:
    """:func:`clear_error_or` of ``fn`` on a file ``name`` holding ``text`` (surrogates kept
    as their bytes, so invalid UTF-8 reaches the loader)."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / name
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
        return clear_error_or(fn, path, name=name)


# -- JSON/TOML/YAML-like values ---------------------------------------------------------------

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=-1e6, max_value=1e6),
    st.text(max_size=20), st.sampled_from(["", "left", "right", "pole", "u_c[pole]", "*a"]))
values = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)),
    max_leaves=12)


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def mutate(draw, data: Any) -> Any:
    """Up to three random edits of nested data: replace a value, delete a key, add a key,
    scale every number."""
    data = json.loads(json.dumps(data))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        kind = draw(st.sampled_from(["replace", "delete", "add", "scale"]))
        if kind == "scale":
            f = draw(st.sampled_from([-1.0, 1e-300, 1e-3, 1e3, 1e4, 1e6, 1e300]))
            data = _scale(data, f)
            continue
        path = draw(st.sampled_from(paths))
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        if kind == "replace":
            parent[path[-1]] = draw(values)
        elif kind == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(values)
    return data


def _scale(data: Any, f: float) -> Any:
    if isinstance(data, bool):
        return data
    if isinstance(data, int | float):
        try:
            return data * f
        except OverflowError:  # an integer beyond any float stays as it is
            return data
    if isinstance(data, list):
        return [_scale(v, f) for v in data]
    if isinstance(data, dict):
        return {k: _scale(v, f) for k, v in data.items()}
    return data


# -- world files --------------------------------------------------------------------------


def to_toml(data: dict) -> str:
    """Nested data as TOML, every table inline (``None`` values, which TOML lacks, dropped)."""
    return "\n".join(f"{_key(k)} = {_toml_value(v)}" for k, v in data.items()
                     if v is not None) + "\n"


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**4000 else "1" * 5000
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()
                               if x is not None) + "}"
    return '""'


DEFAULT_WORLD = tomllib.loads(hostile.default_world_text())


@st.composite
def world_texts(draw) -> str:
    kind = draw(st.sampled_from(["mutated", "mutated", "mutated", "spliced", "random"]))
    if kind == "mutated":
        return to_toml(mutate(draw, DEFAULT_WORLD))
    if kind == "random":
        return draw(st.text(max_size=300))
    text = hostile.default_world_text()
    at = draw(st.integers(0, len(text)))
    cut = draw(st.integers(0, 50))
    return text[:at] + draw(st.text(max_size=40)) + text[at + cut:]


@SETTINGS
@given(world_texts())
def test_world_files(text):
    clear_error_or(parse_world, text, "w.toml", name="w.toml")


# -- camera YAML --------------------------------------------------------------------------

DEFAULT_CAMERA = yaml.safe_load(hostile.CAMERA_YAML)


@st.composite
def camera_texts(draw) -> str:
    kind = draw(st.sampled_from(["mutated", "mutated", "mutated", "spliced", "aliases"]))
    if kind == "mutated":
        return yaml.safe_dump(mutate(draw, DEFAULT_CAMERA), allow_unicode=True)
    if kind == "aliases":
        return hostile.billion_laughs(draw(st.integers(1, 9)))
    text = hostile.CAMERA_YAML
    at = draw(st.integers(0, len(text)))
    extra = draw(st.one_of(st.text(max_size=30), st.sampled_from(
        ["&a [1, 2]", "*a", "[[[[[[[[[[[[", "{", ": :", "!!python/object:os.system", ".inf",
         "\t", "- - - - - - - - - - -"])))
    return text[:at] + extra + text[at + draw(st.integers(0, 20)):]


@SETTINGS
@given(camera_texts())
def test_camera_yaml(text):
    cam = load_text(read_camera_yaml, text, "camera.yaml")
    if cam is not None:
        assert cam.info.width * cam.info.height > 0 and math.isfinite(cam.info.pitch_deg)


# -- odometry CSV -------------------------------------------------------------------------

_cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(-(10**30), 10**30).map(str), st.text(max_size=10),
                   st.sampled_from(["", "1e308", "-1e400", "nan", "0x10", "1_0"]))


def _csv_text(header: list, rows: list) -> str:
    """A header and rows as CSV text, as the loaders read it."""
    buf = io.StringIO()
    csv.writer(buf).writerows([header, *rows])
    return buf.getvalue()


@st.composite
def odometry_texts(draw) -> str:
    if draw(st.integers(0, 3)) == 0:  # a well-formed table with extreme values
        cols = draw(st.sampled_from([["t", "v", "omega"], ["t", "v", "omega", "x", "y", "theta"],
                                     ["omega", "t", "junk", "v"]]))
        n = draw(st.integers(2, 8))
        dt = draw(st.sampled_from([1e-12, 1e-3, 0.1, 1e6, 1e9]))
        rows = [[repr(k * dt + 1.0) if c == "t" else repr(draw(st.floats(-120.0, 120.0)))
                 for c in cols] for k in range(n)]
        buf = io.StringIO()
        csv.writer(buf).writerows([cols, *rows])
        return buf.getvalue()
    header = draw(st.lists(st.sampled_from(["t", "v", "omega", "x", "y", "theta", "junk", ""]),
                           min_size=0, max_size=7))
    if draw(st.booleans()):
        header = ["t", "v", "omega"] + header
    rows = draw(st.lists(st.lists(_cells, max_size=len(header) + 1), max_size=8))
    if draw(st.booleans()):  # a plausible body: increasing t
        rows = [[f"{k * draw(st.sampled_from([0.1, 1e-9, 1e150])):g}", "0.5", "0.1"]
                for k in range(draw(st.integers(2, 6)))] + rows[:1]
    return _csv_text(header, rows)


@SETTINGS
@given(odometry_texts())
def test_odometry_csv(text):
    table = load_text(read_odometry_csv, text, "odom.csv")
    if table is not None:
        assert all(math.isfinite(float(v)) for v in (*table.x, *table.y, *table.theta))


# -- landmarks CSV --------------------------------------------------------------------------


@st.composite
def landmark_texts(draw) -> str:
    header = draw(st.lists(st.sampled_from(["id", "x", "y", "radius", "junk", ""]),
                           min_size=0, max_size=5))
    if draw(st.booleans()):
        header = ["id", "x", "y"] + header
    ids = st.one_of(st.sampled_from(["pole", "b", "leader", "a b", "", "x" * 70]),
                    st.text(max_size=8))
    rows = draw(st.lists(st.lists(st.one_of(_cells, ids), max_size=len(header) + 1),
                         max_size=6))
    if draw(st.booleans()):  # a plausible table, now and then with an extreme value
        header = ["id", "x", "y", "radius"]
        good_ids = st.sampled_from(["pole", "b", "c", "vine_2", "tree-7"])
        rows = [[draw(st.one_of(good_ids, good_ids, ids)),
                 repr(draw(st.floats(-1e6, 1e6))),
                 repr(draw(st.one_of(st.floats(-1e6, 1e6), st.floats(-1e7, 1e7)))),
                 draw(st.one_of(st.sampled_from(["0", "0.15", "5"]), _cells))]
                for _ in range(draw(st.integers(1, 4)))] + rows[:draw(st.integers(0, 1))]
    return _csv_text(header, rows)


@SETTINGS
@given(landmark_texts())
def test_landmarks_csv(text):
    out = load_text(read_landmarks_csv, text, "landmarks.csv")
    if out is not None:
        assert out and "leader" not in out
        assert all(math.isfinite(v) for xyz in out.values() for v in xyz)
        assert all(0.0 <= r <= 5.0 for _, _, r in out.values())


# -- recordings ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("prop") / "run.mcap"
    rs.record(path, 0.5)
    return path


def read_everything(path: Path) -> None:
    rec = open_recording(path)
    info_dict(rec)
    meta_from_dict(rec.require_meta())
    for _ in rec.messages():
        pass


@SETTINGS
@given(data=st.data())
def test_recordings_with_damaged_bytes(recording, data):
    buf = bytearray(recording.read_bytes())
    for _ in range(data.draw(st.integers(1, 3))):
        kind = data.draw(st.sampled_from(["cut", "bytes", "u64", "u32"]))
        if not buf:
            break
        at = data.draw(st.integers(0, len(buf) - 1))
        if kind == "cut":
            del buf[at:]
        elif kind == "bytes":
            chunk = data.draw(st.binary(min_size=1, max_size=16))
            buf[at:at + len(chunk)] = chunk
        elif at + 8 <= len(buf) and kind == "u64":
            struct.pack_into("<Q", buf, at, data.draw(st.integers(0, 2**64 - 1)))
        elif at + 4 <= len(buf):
            struct.pack_into("<I", buf, at, data.draw(st.integers(0, 2**32 - 1)))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "run.mcap"
        path.write_bytes(bytes(buf))
        clear_error_or(read_everything, path, name="run.mcap")


@SETTINGS
@given(data=st.data())
def test_recordings_with_edited_messages(recording, tmp_path_factory, data):
    d = tmp_path_factory.mktemp("edit")
    src = recording
    topics = ["/trial/meta", "/follower/percept", "/follower/odometry", "/follower/mode",
              "/trial/summary", "/follower/camera/image"]
    topic = data.draw(st.sampled_from(topics))
    nth = data.draw(st.integers(0, 3))
    seen = {"n": 0}

    def edit(t: str, message: Any) -> Any:
        if t != topic:
            return message
        seen["n"] += 1
        if seen["n"] - 1 != nth:
            return message
        return mutate(data.draw, message) if isinstance(message, dict) else message

    path = hostile.rewrite_recording(src, d / "run.mcap", edit)
    clear_error_or(read_everything, path, name="run.mcap")


# -- replay --set -------------------------------------------------------------------------


def _config_keys(config: Any, prefix: str) -> list[str]:
    import dataclasses

    out = []
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        out.append(f"{prefix}.{f.name}")
        if dataclasses.is_dataclass(v):
            out += _config_keys(v, f"{prefix}.{f.name}")
    return out


SET_KEYS = _config_keys(EstimatorConfig(), "vision") + _config_keys(SupervisorConfig(),
                                                                    "supervisor")
_DEFAULTS = {"vision": EstimatorConfig(), "supervisor": SupervisorConfig()}


def _current(key: str) -> Any:
    obj: Any = _DEFAULTS[key.split(".")[0]]
    for part in key.split(".")[1:]:
        obj = getattr(obj, part)
    return obj


@st.composite
def setting_items(draw) -> tuple[str, str]:
    """A key and a value: often the field's own value, scaled or of another type."""
    if draw(st.booleans()):
        key = draw(st.sampled_from(SET_KEYS))
        value = _current(key)
        if not hasattr(value, "__dataclass_fields__"):
            if isinstance(value, int | float) and not isinstance(value, bool):
                value = type(value)(value * draw(st.sampled_from([1, 2, 0.5, -1, 0, 1e6])))
            return key, json.dumps(value, allow_nan=True)
    return (draw(st.one_of(st.sampled_from(SET_KEYS), st.text(max_size=20))),
            draw(st.one_of(values.map(lambda v: json.dumps(v, allow_nan=True)),
                           st.text(max_size=20), st.sampled_from(
                               ["NaN", "Infinity", "-Infinity", "1e400", "[8, 6]", "null"]))))


def apply_settings(items: list[str]) -> None:
    overrides = parse_overrides(items)
    apply_overrides(EstimatorConfig(), overrides_under(overrides, "vision"), "vision")
    apply_overrides(SupervisorConfig(), overrides_under(overrides, "supervisor"), "supervisor")


@SETTINGS
@given(st.lists(setting_items(), min_size=1, max_size=3))
def test_replay_set_values(items):
    clear_error_or(apply_settings, [f"{k}={v}" for k, v in items], name="setting")
