"""What a trial's scene shows (paths under ``/meshcat``; the list is in :mod:`trials.viewer`):
the world's meshes, the rovers with their camera frustums and labels, their trails, and the rays
to the features of the active primitive coloured by loom (:func:`loom_colour`).

The live viewer (:mod:`trials.viewer.live`) and the animation (:mod:`trials.viewer.playback`)
both draw through :class:`_Scene`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contract.checks import check_number
from contract.percept import Percept
from trials.sim.stream import CameraInfo, TrialMeta, VehicleSample
from trials.viewer.commands import (
    _ROOT,
    Command,
    _geometry_module,
    set_object,
    set_property,
    set_transform,
)
from trials.viewer.elements import _lines, _rgb_int, _solid, _text_sprite, _tint, _translation
from trials.viewer.errors import ViewerError

#: Loom (1/s) at which the ray colour saturates.
LOOM_COLOUR_MAX = 2.0

_LOOM_NEG = np.array([0.10, 0.55, 1.00])  # receding (lambda < 0): blue
_LOOM_ZERO = np.array([0.85, 0.85, 0.85])  # abeam or far: light grey
_LOOM_POS = np.array([0.95, 0.10, 0.60])  # approaching (lambda > 0): magenta
INVALID_RAY_RGB = (0.30, 0.30, 0.30)


def loom_colour(loom: float, valid: bool = True) -> tuple[float, float, float]:
    """Colour of a ray with loom ``loom`` (1/s): grey at 0, magenta for approach (``λ > 0``),
    blue for recession (``λ < 0``), saturated at ``|λ| = LOOM_COLOUR_MAX``; dark grey when the
    percept is invalid or not finite."""
    if not valid or not math.isfinite(loom):
        return INVALID_RAY_RGB
    s = min(abs(loom) / LOOM_COLOUR_MAX, 1.0)
    end = _LOOM_POS if loom > 0 else _LOOM_NEG
    c = (1.0 - s) * _LOOM_ZERO + s * end
    return (float(c[0]), float(c[1]), float(c[2]))


def _world_from_meta(meta: TrialMeta) -> Any:
    """The :class:`worlds.types.World` of a trial, at the trial's scale."""
    from worlds.loader import load_world
    from worlds.schema import parse_world

    scale = meta.settings.get("scale") if isinstance(meta.settings, Mapping) else None
    scale = float(scale) if isinstance(scale, int | float) and scale > 0 else None
    if meta.world_text:
        from trials.recording.replay import world_folder

        return parse_world(meta.world_text, f"<world {meta.world_name} of the trial>", scale,
                           files_dir=world_folder(meta.settings))
    return load_world(meta.world_name, scale=scale)


def _mesh_colour(colour: Sequence[float] | None, texture: str) -> tuple[float, float, float]:
    from worlds.textures import DEFAULT_COLOURS

    return tuple(colour) if colour is not None else DEFAULT_COLOURS[texture]  # type: ignore


def world_commands(world: Any) -> list[Command]:
    """The ground, landmarks, solid obstacles and scenery of ``world`` as MeshCat objects: the
    PyBullet scene's procedural meshes (:func:`worlds.scene.landmark_meshes`,
    :func:`worlds.solid_scene.solid_mesh`) in flat colours."""
    from worlds import meshes
    from worlds.scene import landmark_meshes

    cmds: list[Command] = []
    b, s = world.bounds, world.scale
    margin = 30.0 * s  # as worlds.scene's ground
    xr, yr = (b.x_min - margin, b.x_max + margin), (b.y_min - margin, b.y_max + margin)
    ground = meshes.ground_grid(xr, yr, cell_m=max(xr[1] - xr[0], yr[1] - yr[0]), tile_m=1.0)
    g_rgb = _mesh_colour(world.ground.colour, world.ground.texture)
    cmds.append(set_object(f"{_ROOT}/world/ground",
                           _solid(ground.vertices, ground.normals, ground.faces, g_rgb)))
    for lm in world.landmarks:
        solid, foliage = landmark_meshes(lm)
        base = f"{_ROOT}/world/landmarks/{lm.id}"
        rgb = _mesh_colour(lm.visual.colour, lm.visual.texture)
        cmds.append(set_object(f"{base}/solid", _solid(solid.vertices, solid.normals,
                                                       solid.faces, rgb)))
        if foliage is not None:
            f_rgb = _mesh_colour(lm.visual.foliage_colour, "foliage")
            cmds.append(set_object(f"{base}/foliage", _solid(foliage.vertices, foliage.normals,
                                                             foliage.faces, f_rgb)))
        cmds.append(set_transform(base, _translation(lm.position[0], lm.position[1])))
    from worlds.solid_scene import solid_mesh  # walls, boxes, cylinders, spheres, meshes

    for solid in world.solids:
        m = solid_mesh(solid, world.scale)
        tex = solid.texture
        rgb = (0.6, 0.6, 0.6) if tex.image is not None else _mesh_colour(tex.colour, tex.kind)
        cmds.append(set_object(f"{_ROOT}/world/obstacles/{solid.id}",
                               _solid(m.vertices, m.normals, m.faces, rgb)))
    # Scenery: merged per part and colour (fewer, larger objects).
    groups: dict[tuple[str, tuple[float, ...]], list[Any]] = {}
    for lm in world.scenery:
        solid, foliage = landmark_meshes(lm)
        off = (lm.position[0], lm.position[1], 0.0)
        rgb = _mesh_colour(lm.visual.colour, lm.visual.texture)
        groups.setdefault(("solid", rgb), []).append(solid.transformed(off))
        if foliage is not None:
            f_rgb = _mesh_colour(lm.visual.foliage_colour, "foliage")
            groups.setdefault(("foliage", f_rgb), []).append(foliage.transformed(off))
    for k, ((part, rgb), parts) in enumerate(sorted(groups.items())):
        m = meshes.merge(parts)
        cmds.append(set_object(f"{_ROOT}/world/scenery/{part}{k}",
                               _solid(m.vertices, m.normals, m.faces, rgb)))
    return cmds


def is_leader(name: str) -> bool:
    """Whether the vehicle ``name`` is drawn as the leader (its name starts with "leader")."""
    return name.lower().startswith("leader")


def rover_commands(name: str) -> list[Command]:
    """The rover body of vehicle ``name`` (chassis, wheels, the leader's marker panel) in its
    body frame, from :class:`robots.urdf.RoverSpec`."""
    from robots.urdf import WHEEL_RGBA, RoverSpec

    g = _geometry_module()
    spec = RoverSpec.leader() if is_leader(name) else RoverSpec()
    base = f"{_ROOT}/rovers/{name}"
    length, width, height = spec.chassis_size
    chassis = g.Mesh(g.Box([length, width, height]),
                     g.MeshLambertMaterial(color=_rgb_int(spec.chassis_rgba)))
    cmds = [set_object(f"{base}/body/chassis", chassis),
            set_transform(f"{base}/body/chassis",
                          _translation(spec.chassis_offset_x, 0.0, spec.chassis_z))]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        wheel = g.Mesh(g.Cylinder(spec.wheel_width, spec.wheel_radius),  # three.js: axis y
                       g.MeshLambertMaterial(color=_rgb_int(WHEEL_RGBA)))
        cmds += [set_object(f"{base}/body/{side}_wheel", wheel),
                 set_transform(f"{base}/body/{side}_wheel",
                               _translation(0.0, sign * spec.track_width / 2, spec.wheel_radius))]
    if spec.marker_panel:
        mx, my, mz = spec.marker_size
        top = spec.chassis_clearance + height
        x = spec.chassis_offset_x - 0.5 * length + 0.5 * mx + 0.01
        panel = g.Mesh(g.Box([mx, my, mz]), g.MeshLambertMaterial(color=_rgb_int(spec.marker_rgba)))
        cmds += [set_object(f"{base}/body/marker", panel),
                 set_transform(f"{base}/body/marker", _translation(x, 0.0, top + 0.5 * mz))]
    return cmds


def rover_rgb(name: str) -> tuple[float, float, float]:
    """The chassis colour of vehicle ``name``."""
    from robots.urdf import FOLLOWER_RGBA, LEADER_RGBA

    rgba = LEADER_RGBA if is_leader(name) else FOLLOWER_RGBA
    return (rgba[0], rgba[1], rgba[2])


FRUSTUM_RGB = (0.95, 0.80, 0.10)


def camera_rotation(info: CameraInfo) -> np.ndarray:
    """Body-from-camera rotation (columns: the OpenCV camera axes X right, Y down, Z optical in
    the body frame) for ``info``'s yaw, pitch (``pitch_deg > 0`` looks down) and roll, as
    :attr:`robots.camera.CameraMount.rotation`."""
    from robots.camera_model import body_from_camera

    return body_from_camera(info.yaw_deg, info.pitch_deg, info.roll_deg)


def frustum_points(info: CameraInfo, depth_m: float) -> np.ndarray:
    """The camera frustum as 16 segment end points (8 segments: apex to the 4 image corners at
    ``depth_m`` along the optical axis, and the far rectangle), in the body frame."""
    corners_px = [(0.0, 0.0), (info.width, 0.0), (info.width, info.height), (0.0, info.height)]
    rot = camera_rotation(info)
    apex = np.asarray(info.offset_m, float)
    far = [apex + depth_m * rot @ np.array([(u - info.cx) / info.fx, (v - info.cy) / info.fy, 1.0])
           for u, v in corners_px]
    pts = []
    for i in range(4):
        pts += [apex, far[i], far[i], far[(i + 1) % 4]]
    return np.array(pts)


def cameras_of(meta: TrialMeta, vehicle: str) -> list[CameraInfo]:
    """The cameras of ``vehicle`` in ``meta.cameras``: keys equal to the vehicle name or
    starting with ``"<name>/"``; with a single vehicle every camera is its own."""
    out = []
    for key, info in meta.cameras.items():
        if key == vehicle or key.startswith(vehicle + "/") or len(meta.vehicles) == 1:
            out.append(info)
    return out


_PRIMITIVE_RE = re.compile(r"^\s*u_[a-z]+\s*\[([^\]]*)\]")


def targets_of(mode: str) -> tuple[str, ...]:
    """The features a primitive label uses: ``"u_d[b,c]"`` -> ``("b", "c")``; ``()`` when the
    label is not ``LAW[id, ...]``."""
    m = _PRIMITIVE_RE.match(mode or "")
    if not m:
        return ()
    return tuple(a.strip() for a in m.group(1).split(",") if a.strip())


@dataclass
class _VehicleState:
    """What the viewer knows of one vehicle."""

    name: str
    camera_z: float
    sample: VehicleSample | None = None
    percept: Percept | None = None
    mode: str = ""
    trail: list[tuple[float, float]] = field(default_factory=list)


def ray_segments(world: Any, states: Mapping[str, _VehicleState], name: str,
                 percept_max_age_s: float = 1.0) -> list[tuple[str, np.ndarray, np.ndarray,
                                                              tuple[float, float, float]]]:
    """Rays of vehicle ``name``: ``(target id, start xyz, end xyz, rgb)`` per feature of its
    active primitive that the world (a landmark) or the trial (``leader``) knows."""
    from vision.geometry import truth_landmark_percept, truth_leader_percept

    st = states[name]
    smp = st.sample
    if smp is None:
        return []
    heading = (math.cos(smp.theta), math.sin(smp.theta))
    z = st.camera_z
    percept = st.percept
    if percept is not None and abs(percept.t - smp.t) > percept_max_age_s:
        percept = None
    landmarks = {lm.id: lm for lm in world.landmarks}
    out = []
    for target in targets_of(st.mode):
        if target in landmarks:
            xy = landmarks[target].position
            lp = percept.landmarks.get(target) if percept is not None else None
            if lp is None:
                lp = truth_landmark_percept(target, (smp.x, smp.y), heading, smp.v, xy)
            colour = loom_colour(lp.loom, lp.valid)
        else:
            other = next((s for s in states.values() if s.name != name and is_leader(s.name)
                          and s.sample is not None), None) if target == "leader" else None
            if other is None or other.sample is None:
                continue
            o = other.sample
            xy = (o.x, o.y)
            lead = percept.leader if percept is not None else None
            if lead is None:
                lead = truth_leader_percept((smp.x, smp.y), heading, smp.v, xy,
                                            (math.cos(o.theta), math.sin(o.theta)), o.v)
            colour = loom_colour(lead.virtual_loom, lead.valid and lead.virtual_loom_valid)
        out.append((target, np.array([smp.x, smp.y, z]), np.array([xy[0], xy[1], z]), colour))
    return out


@dataclass(frozen=True)
class ViewOptions:
    """How the scene is drawn.

    Attributes:
        eye, target: the browser camera position and the point it looks at (world m); ``None``
            places it over the world's open side, looking at the middle of the world.
        fov_deg: vertical field of view of the browser camera.
        frustum_m: depth of the drawn camera frustums (m, times the world scale).
        trail_step_m: a trail point is added when the rover has moved this far (m, times the
            world scale).
        label_m: width of the primitive label (m, times the world scale).
        background: top and bottom colours of the background gradient.
    """

    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    fov_deg: float = 50.0
    frustum_m: float = 1.0
    trail_step_m: float = 0.05
    label_m: float = 2.5
    background: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.62, 0.74, 0.88), (0.93, 0.95, 0.97))

    def __post_init__(self) -> None:
        for name in ("fov_deg", "frustum_m", "trail_step_m", "label_m"):
            check_number(f"ViewOptions.{name}", getattr(self, name), error=ViewerError, gt=0)
        for name in ("eye", "target"):
            v = getattr(self, name)
            if v is not None and (len(v) != 3 or not all(math.isfinite(float(c)) for c in v)):
                raise ViewerError(f"ViewOptions.{name} must be 3 finite numbers, got {v!r}")
        if not 1.0 <= self.fov_deg <= 170.0:
            raise ViewerError(f"ViewOptions.fov_deg must be in [1, 170], got {self.fov_deg!r}")


def default_camera(world: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(eye, target)``: over the open side (``-y``) of the world, looking at its middle."""
    b = world.bounds
    target = np.array([(b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, 0.0])
    span = max(b.x_max - b.x_min, b.y_max - b.y_min)
    eye = target + np.array([-0.1 * span, -0.55 * span, 0.75 * span])
    return eye, target


def camera_commands(world: Any, options: ViewOptions) -> list[Command]:
    """Browser camera, background; MeshCat's grid and axes hidden."""
    g = _geometry_module()
    eye0, target0 = default_camera(world)
    eye = np.asarray(options.eye if options.eye is not None else eye0, float)
    target = np.asarray(options.target if options.target is not None else target0, float)
    rel = eye - target
    far = 20.0 * float(np.linalg.norm(rel)) + 100.0
    top, bottom = options.background
    return [
        set_object("/Cameras/default/rotated",
                   g.PerspectiveCamera(fov=options.fov_deg, aspect=4 / 3, near=0.02, far=far)),
        # MeshCat's orbit controls always look at the origin: the scene is moved instead, so
        # that ``target`` sits at the origin. The camera's "rotated" frame is y-up: world
        # (x, y, z) -> (x, z, -y).
        set_transform(_ROOT, _translation(*(-target))),
        set_property("/Cameras/default/rotated/<object>", "position",
                     [float(rel[0]), float(rel[2]), float(-rel[1])]),
        set_property("/Grid", "visible", False),
        set_property("/Axes", "visible", False),
        set_property("/Background", "top_color", list(top)),
        set_property("/Background", "bottom_color", list(bottom)),
    ]


#: Height of the drawn trails above the ground (m).
_TRAIL_Z_M = 0.02


def _trail_line(name: str, points: Sequence[tuple[float, float]]) -> Any:
    """A piece of the trail of vehicle ``name``: a line strip through ``points`` (x, y) just
    above the ground, in a light tint of the rover's colour."""
    xyz = np.column_stack([np.asarray(points, float).reshape(-1, 2),
                           np.full(len(points), _TRAIL_Z_M)])
    return _lines(xyz, _tint(rover_rgb(name)), segments=False)


class _Scene:
    """The static part of a trial's scene and the per-vehicle state (shared by the live viewer
    and the animation builder)."""

    def __init__(self, meta: TrialMeta, options: ViewOptions) -> None:
        self.meta = meta
        self.options = options
        self.world = _world_from_meta(meta)
        self.scale = float(self.world.scale)
        self.states: dict[str, _VehicleState] = {}
        for name in meta.vehicles:
            cams = cameras_of(meta, name)
            z = float(cams[0].offset_m[2]) if cams else 0.15
            self.states[name] = _VehicleState(name, z)

    def setup_commands(self) -> list[Command]:
        cmds = camera_commands(self.world, self.options) + world_commands(self.world)
        depth = self.options.frustum_m * self.scale
        for name in self.meta.vehicles:
            cmds += rover_commands(name)
            for k, info in enumerate(cameras_of(self.meta, name)):
                cmds.append(set_object(f"{_ROOT}/rovers/{name}/frustum/{k}",
                                       _lines(frustum_points(info, depth), FRUSTUM_RGB,
                                              segments=True)))
        return cmds

    def extend_trail(self, trail: list[tuple[float, float]], x: float, y: float) -> None:
        """Append ``(x, y)`` to ``trail`` when it is the first point or at least
        ``trail_step_m`` (times the world scale) from the last one."""
        if not trail or math.dist(trail[-1], (x, y)) >= self.options.trail_step_m * self.scale:
            trail.append((x, y))

    def label_commands(self, path: str, name: str, text: str) -> list[Command]:
        """The label ``"<name>: <text>"`` (``name`` alone without text) at ``path``, a rover's
        child, floating over the rover."""
        sprite = _text_sprite(f"{name}: {text}" if text else name,
                              size_m=self.options.label_m * self.scale)
        height = 0.45 * self.options.label_m * self.scale + 0.3
        return [set_object(path, sprite), set_transform(path, _translation(0.0, 0.0, height))]
