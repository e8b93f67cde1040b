"""Importing a Gazebo SDF world (``.world`` / ``.sdf``) as a loomlab world file.

:func:`import_sdf` reads the file with ``defusedxml`` (the standard library's ElementTree,
refusing entity expansion and external references) and converts the static models' collision
geometry: ``box``, ``cylinder`` and ``sphere`` shapes and ``mesh`` references (OBJ/STL files
that exist, looked up next to the SDF file; ``model://NAME/...`` also in ``models/NAME/...``
there), posed by composing the model, nested model, link and collision poses (SDF's
roll-pitch-yaw, ``scipy.spatial.transform.Rotation``). A model with a ``plane`` (or an
``<include>`` of ``model://ground_plane``) becomes the ground. Everything that is not converted
is listed in :attr:`SdfImport.skipped`, with the reason: non-static models, tilted shapes,
other geometry, other includes, lights, plugins, joints, material scripts (the shapes get a
seeded binary-noise texture, or the diffuse colour's), ...

Start and goal: ``start=(x, y, heading_deg)`` and ``goal=((x0, y0), (x1, y1))``, or defaults
derived for a corridor along +x (:func:`default_start_goal`). The world's controller is tau
balancing. Bad input raises :class:`SdfImportError` (one line naming the SDF file): not XML,
not SDF, no models, a missing mesh file, nothing convertible.
"""

from __future__ import annotations

import math
import os
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, ParseError

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import parse as safe_parse
from scipy.spatial.transform import Rotation

from worlds.sdf_toml import default_start_goal, world_toml
from worlds.solids import Solid, Texture, convex_hull_ccw
from worlds.tables import MAX_MAGNITUDE
from worlds.types import LEADER

#: the deepest nesting of <model> elements imported (Gazebo worlds nest a few levels)
MAX_MODEL_DEPTH = 50

#: Tolerance (rad, as |cos|) for "this axis is vertical".
VERTICAL_TOL = 1e-6
MESH_SUFFIXES = (".obj", ".stl")
#: Metres per repeat of the binary-noise texture imported shapes get (squares of 3/64 m).
BINARY_TILE_M = 3.0


class SdfImportError(ValueError):
    """An SDF file that cannot be imported: ``FILE: reason`` on one line."""

    def __init__(self, path: str | Path, reason: str):
        self.path, self.reason = str(path), " ".join(str(reason).split())
        super().__init__(f"{self.path}: {self.reason}")


@dataclass
class SdfImport:
    """The result of an import: the world file's text, and what was and was not converted."""

    text: str
    name: str
    solids: tuple[Solid, ...]
    converted: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    ground: str | None = None


def _pose(el: Element | None, what: str, skipped: list[str]) -> np.ndarray:
    """The 4x4 transform of an element's ``<pose>`` (identity without one)."""
    t = np.eye(4)
    if el is None:
        return t
    pose = el.find("pose")
    if pose is None or not (pose.text or "").strip():
        return t
    rel = pose.get("relative_to")
    if rel:
        skipped.append(f"{what}: pose relative_to {rel!r} is read as relative to its parent")
    try:
        v = [float(x) for x in pose.text.split()]
    except ValueError:
        raise ValueError(f"{what}: <pose> {pose.text.strip()!r} is not 6 numbers") from None
    if len(v) != 6 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{what}: <pose> {pose.text.strip()!r} is not 6 finite numbers")
    if any(abs(x) > MAX_MAGNITUDE for x in v):
        raise ValueError(f"{what}: <pose> {pose.text.strip()!r} must hold numbers within "
                         f"±{MAX_MAGNITUDE:g}")
    angles = np.radians(v[3:]) if pose.get("degrees", "").lower() == "true" else v[3:]
    t[:3, :3] = Rotation.from_euler("xyz", angles).as_matrix()  # SDF: extrinsic r, p, y
    t[:3, 3] = v[:3]
    return t


def _numbers(el: Element | None, n: int, what: str) -> list[float]:
    if el is None or el.text is None:
        raise ValueError(f"{what} is missing")
    try:
        v = [float(x) for x in el.text.split()]
    except ValueError:
        raise ValueError(f"{what} {el.text.strip()!r} is not {n} number(s)") from None
    if len(v) != n or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{what} {el.text.strip()!r} is not {n} finite number(s)")
    if any(abs(x) > MAX_MAGNITUDE for x in v):
        raise ValueError(f"{what} {el.text.strip()!r} must hold numbers within "
                         f"±{MAX_MAGNITUDE:g}")
    return v


def _static(model: Element, inherited: bool) -> bool:
    s = model.find("static")
    if s is None or s.text is None:
        return inherited
    return s.text.strip().lower() in ("1", "true")


def _safe_id(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", text).strip("_") or "shape"


class _Converter:
    def __init__(self, path: Path, out_dir: Path):
        self.path, self.out_dir = path, out_dir
        self.solids: list[Solid] = []
        self.converted: list[str] = []
        self.skipped: list[str] = []
        self.ground: str | None = None
        self._ids: set[str] = set()
        self.materials: dict[str, list[str]] = {}  # material script -> shapes that name it

    def material_notes(self) -> list[str]:
        """One line per material script the shapes named (none is converted)."""
        out = []
        for script, ids in self.materials.items():
            more = f", ... ({len(ids)} shapes)" if len(ids) > 3 else ""
            out.append(f"material script {script!r} of {', '.join(ids[:3])}{more}: not "
                       "converted, a seeded binary-noise texture instead")
        return out

    def unique(self, base: str) -> str:
        """A new obstacle id for ``base``: cleaned, numbered when taken, and never the id the
        loader reserves for the leader rover (``leader`` becomes ``leader-2``)."""
        sid, k = _safe_id(base), 2
        while sid in self._ids or sid == LEADER:
            sid, k = f"{_safe_id(base)}-{k}", k + 1
        self._ids.add(sid)
        return sid

    def model(self, model: Element, parent: np.ndarray, static: bool, prefix: str,
              depth: int = 1) -> None:
        name = prefix + model.get("name", "model")
        if depth > MAX_MODEL_DEPTH:
            raise ValueError(f"model {name[:60]!r}...: models nested more than "
                             f"{MAX_MODEL_DEPTH} deep")
        pose = parent @ _pose(model, f"model {name!r}", self.skipped)
        static = _static(model, static)
        shapes = [(link, col) for link in model.findall("link")
                  for col in link.findall("collision")]
        if not static and (shapes or model.findall("link")):
            self.skipped.append(f"model {name!r}: not static (a moving model)")
        for tag in ("joint", "plugin"):
            for el in model.findall(tag):
                self.skipped.append(f"model {name!r}: <{tag}> {el.get('name', '')!r}")
        for link in model.findall("link"):
            lname = f"model {name!r} link {link.get('name', '')!r}"
            if not link.findall("collision") and link.findall("visual"):
                self.skipped.append(f"{lname}: visual only (no <collision>)")
            for el in link.findall("sensor"):
                self.skipped.append(f"{lname}: <sensor> {el.get('name', '')!r}")
        if static:
            single = len(shapes) == 1
            for link, col in shapes:
                lpose = pose @ _pose(link, f"{name} link", self.skipped)
                cpose = lpose @ _pose(col, f"{name} collision", self.skipped)
                base = (name if single else
                        f"{name}-{link.get('name', 'link')}-{col.get('name', 'c')}")
                self.collision(col, link, cpose, base, f"model {name!r} link "
                               f"{link.get('name', '')!r} collision {col.get('name', '')!r}")
        for sub in model.findall("model"):
            self.model(sub, pose, static, f"{name}-", depth + 1)
        for inc in model.findall("include"):
            self.include(inc)

    def include(self, inc: Element) -> None:
        uri = (inc.findtext("uri") or "").strip()
        if uri.rstrip("/").split("/")[-1] == "ground_plane":
            self.ground = f"include {uri}"
        else:
            self.skipped.append(f"include {uri!r}: included model files are not resolved")

    def texture(self, link: Element, sid: str) -> Texture:
        seed = zlib.crc32(sid.encode()) & 0x7FFFFFFF
        colour = None
        for vis in link.findall("visual"):
            mat = vis.find("material")
            if mat is None:
                continue
            script = mat.find("script")
            if script is not None:
                self.materials.setdefault(script.findtext("name", "").strip(), []).append(sid)
            diffuse = mat.find("diffuse")
            if diffuse is not None and diffuse.text:
                try:
                    rgb = [float(x) for x in diffuse.text.split()][:3]
                    if len(rgb) == 3 and all(0 <= c <= 1 for c in rgb):
                        colour = tuple(rgb)
                except ValueError:
                    pass
            break
        return Texture("binary", seed, BINARY_TILE_M, colour)  # type: ignore[arg-type]

    def collision(self, col: Element, link: Element, pose: np.ndarray, base: str,
                  what: str) -> None:
        geo = col.find("geometry")
        shape = geo[0] if geo is not None and len(geo) else None
        if shape is None:
            self.skipped.append(f"{what}: no geometry")
            return
        rot, c = pose[:3, :3], pose[:3, 3]
        if shape.tag == "plane":
            self.ground = what
            return
        if shape.tag == "box":
            sizes = _numbers(shape.find("size"), 3, f"{what}: box <size>")
            if min(sizes) <= 0:
                raise ValueError(f"{what}: box <size> must be positive, got {sizes}")
            up = [k for k in range(3) if abs(abs(rot[2, k]) - 1.0) < VERTICAL_TOL]
            if not up:
                self.skipped.append(f"{what}: box tilted (roll/pitch not a multiple of 90 deg)")
                return
            k = up[0]
            i, j = (k + 1) % 3, (k + 2) % 3
            yaw = math.atan2(rot[1, i], rot[0, i])
            zh = self._vertical(c[2], sizes[k], what, "box", "its vertical <size>")
            if zh is None:
                return
            z, h = zh
            self.add(Solid(self.unique(base), "box", self.texture(link, base), (c[0], c[1]),
                           yaw, z, (sizes[i], sizes[j], h)), what)
        elif shape.tag in ("cylinder", "sphere"):
            radius = _numbers(shape.find("radius"), 1, f"{what}: {shape.tag} <radius>")[0]
            height = (2 * radius if shape.tag == "sphere" else
                      _numbers(shape.find("length"), 1, f"{what}: cylinder <length>")[0])
            if radius <= 0 or height <= 0:
                raise ValueError(f"{what}: {shape.tag} sizes must be positive")
            if shape.tag == "cylinder" and abs(abs(rot[2, 2]) - 1.0) >= VERTICAL_TOL:
                self.skipped.append(f"{what}: cylinder not upright")
                return
            zh = self._vertical(c[2], height, what, shape.tag,
                                "twice its <radius>" if shape.tag == "sphere" else "<length>")
            if zh is None:
                return
            z, h = zh
            solid = Solid(self.unique(base), shape.tag, self.texture(link, base), (c[0], c[1]),
                          z=z, radius=radius, height=h if shape.tag == "cylinder" else 0.0)
            self.add(solid, what)
        elif shape.tag == "mesh":
            self.mesh(shape, link, pose, base, what)
        else:
            self.skipped.append(f"{what}: <{shape.tag}> geometry is not converted")

    def _vertical(self, centre_z: float, height: float, what: str, kind: str,
                  height_field: str) -> tuple[float, float] | None:
        """The ``(z, height)`` above the ground of a shape centred at ``centre_z``: a box or
        cylinder reaching below ``z = 0`` is cut there, a sphere (whose world-file ``z`` is its
        lowest point, at least 0) is lifted onto the ground; each is listed. A shape with
        nothing above the ground (a foundation, a buried pipe) is nothing a rover can meet:
        ``None``, and it is listed as not converted, naming the SDF fields that put it there."""
        bottom, top = centre_z - height / 2, centre_z + height / 2
        if top <= 1e-9:
            self.skipped.append(
                f"{what}: the {kind} lies wholly below the ground, not converted: its top is at "
                f"z = {top:g} m (its centre at z = {centre_z:g} m from its composed <pose>s, "
                f"{height_field} {height:g} m)")
            return None
        if bottom < -1e-9:
            if kind == "sphere":
                self.skipped.append(f"{what}: reaches below the ground (z < 0): lifted by "
                                    f"{-bottom:g} m to rest on it")
                return 0.0, height
            self.skipped.append(f"{what}: the part below the ground (z < 0) is cut off")
        return max(bottom, 0.0), top - max(bottom, 0.0)

    def mesh(self, shape: Element, link: Element, pose: np.ndarray, base: str,
             what: str) -> None:
        uri = (shape.findtext("uri") or "").strip()
        file = self.resolve(uri, what)
        if file.suffix.lower() not in MESH_SUFFIXES:
            self.skipped.append(f"{what}: mesh {uri!r} ({file.suffix}) is not OBJ or STL")
            return
        rot = pose[:3, :3]
        if abs(rot[2, 2] - 1.0) >= VERTICAL_TOL:
            self.skipped.append(f"{what}: mesh {uri!r} tilted (roll/pitch not 0)")
            return
        scale = (_numbers(shape.find("scale"), 3, f"{what}: mesh <scale>")
                 if shape.find("scale") is not None else [1.0, 1.0, 1.0])
        rel = Path(os.path.relpath(file, self.out_dir))
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        try:
            import trimesh

            vertices = np.asarray(trimesh.load(str(file), force="mesh", process=False).vertices,
                                  float).reshape(-1, 3) * np.asarray(scale)
        except Exception as exc:  # noqa: BLE001 - an unreadable mesh is one line
            raise SdfImportError(self.path, f"{what}: mesh {uri!r} cannot be read ({exc})"
                                 ) from None
        if len(vertices) == 0:
            raise SdfImportError(self.path, f"{what}: mesh {uri!r} has no vertices")
        top = float(pose[2, 3] + vertices[:, 2].max())
        if top <= 1e-9:
            self.skipped.append(f"{what}: mesh {uri!r} lies wholly below the ground, not "
                                f"converted: its top is at z = {top:g} m")
            return
        from scipy.spatial import QhullError

        try:
            hull = convex_hull_ccw(vertices[:, :2])
        except QhullError:
            self.skipped.append(f"{what}: mesh {uri!r}: its footprint has no area (a vertical "
                                "sheet or a line), not converted")
            return
        sid = self.unique(base)
        self.solids.append(Solid(sid, "mesh", self.texture(link, base),
                                 (pose[0, 3], pose[1, 3]), yaw, float(pose[2, 3]),
                                 mesh=rel, mesh_scale=tuple(scale),  # type: ignore[arg-type]
                                 hull=tuple((float(a), float(b)) for a, b in hull)))
        self.converted.append(f"{what}: mesh {rel.as_posix()} -> {sid}")

    def resolve(self, uri: str, what: str) -> Path:
        folder = self.path.parent
        if uri.startswith("file://"):
            candidates = [Path(uri[len("file://"):])]
        elif uri.startswith("model://"):
            rest = uri[len("model://"):]
            candidates = [folder / rest, folder / "models" / rest]
        else:
            candidates = [folder / uri]
        for cand in candidates:
            if cand.is_file():
                return cand.resolve()
        raise SdfImportError(self.path, f"{what}: mesh file {uri!r} not found (looked for "
                             + ", ".join(str(c) for c in candidates) + ")")

    def add(self, solid: Solid, what: str) -> None:
        self.solids.append(solid)
        self.converted.append(f"{what}: {solid.kind} -> {solid.id}")


def _read(path: Path) -> Element:
    try:
        root = safe_parse(str(path)).getroot()
    except ParseError as exc:
        raise SdfImportError(path, f"not XML ({exc})") from None
    except DefusedXmlException as exc:
        raise SdfImportError(path, f"refused: {exc} (entities and DTDs are not read)") from None
    except OSError as exc:
        raise SdfImportError(path, f"cannot be read ({exc.strerror or exc})") from None
    if root.tag != "sdf":
        raise SdfImportError(path, f"not an SDF file (its root element is <{root.tag}>, "
                                   "not <sdf>)")
    return root


def import_sdf(path: str | Path, *, out: str | Path | None = None,
               start: tuple[float, float, float] | None = None,
               goal: tuple[tuple[float, float], tuple[float, float]] | None = None,
               name: str | None = None) -> SdfImport:
    """Convert the SDF world ``path`` into world-file text (module docstring).

    Args:
        path: the ``.world`` / ``.sdf`` file.
        out: where the world file will be written (mesh paths are made relative to its
            folder; default: ``path`` with the suffix ``.toml``).
        start: ``(x, y, heading_deg)`` of the mean entry point; ``None``: derived.
        goal: the goal line's two points; ``None``: derived.
        name: the world's name (default: the file's stem, made a valid name).

    Raises:
        SdfImportError: bad input (one line naming the file and the reason).
    """
    path = Path(path)
    out_path = Path(out) if out is not None else path.with_suffix(".toml")
    root = _read(path)
    worlds = root.findall("world")
    conv = _Converter(path, out_path.resolve().parent)
    container = worlds[0] if worlds else root
    for extra in worlds[1:]:
        conv.skipped.append(f"world {extra.get('name', '')!r}: only the first <world> is read")
    models = container.findall("model")
    includes = container.findall("include")
    if not models and not includes:
        raise SdfImportError(path, "no <model> to import (the file holds no models)")
    for tag in ("light", "actor", "plugin", "population", "road", "state"):
        for el in container.findall(tag):
            conv.skipped.append(f"<{tag}> {el.get('name', '')!r}")
    try:
        for model in models:
            conv.model(model, np.eye(4), False, "")
        for inc in includes:
            conv.include(inc)
    except ValueError as exc:
        if isinstance(exc, SdfImportError):
            raise
        raise SdfImportError(path, str(exc)) from None
    conv.skipped += conv.material_notes()
    if not conv.solids:
        why = "; ".join(conv.skipped) or "no box, cylinder, sphere or mesh collision"
        raise SdfImportError(path, f"nothing to convert ({why})")
    if conv.ground is None:
        conv.skipped.append("no ground plane: the default ground is used")
    world_name = name or _safe_id(path.stem)
    try:
        start_pose, goal_line = default_start_goal(conv.solids, start, goal)
    except ValueError as exc:
        raise SdfImportError(path, str(exc)) from None
    text = world_toml(world_name, path.name, conv.solids, start_pose, goal_line,
                      conv.ground, conv.skipped)
    return SdfImport(text, world_name, tuple(conv.solids), conv.converted, conv.skipped,
                     conv.ground)
