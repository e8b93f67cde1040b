"""The rover model: one :class:`RoverSpec` and the URDF generated from it.

The spec is the single place that defines the wheel radius and track width; the drive mapping
(:meth:`RoverSpec.drive`), the odometry and the URDF all read them from here.

Link frames (all in m; the body frame is docs/math.md's: ``x`` ahead, ``y`` left, ``z`` up):

- ``base_link``: origin on the ground under the midpoint of the wheel axle (the footprint);
  it carries the chassis box, the caster spheres (merged from fixed links when loaded) and, for
  the leader, the marker panel.
- ``left_wheel`` / ``right_wheel``: continuous joints at ``(0, ±track_width/2, wheel_radius)``,
  axis ``+y``, so a positive joint velocity rolls the rover forward.
- ``front_caster`` / ``rear_caster``: frictionless spheres (fixed joints); the rear one clears
  the ground by ``rear_caster_clearance`` so the rover rests on three points on flat ground.
- ``camera_<kind>``: one fixed link per camera mount in ``cameras`` (ROS camera-link frame:
  ``x`` optical axis, ``y`` image left, ``z`` image up).

The shipped ``robots/data/rover.urdf`` and ``robots/data/rover_leader.urdf`` are
``rover_urdf(RoverSpec())`` and ``rover_urdf(RoverSpec.leader())``; a test keeps them in sync.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from contract.checks import check_number
from robots.camera import CameraMount
from robots.drive import DifferentialDrive, DriveLimits

RGBA = tuple[float, float, float, float]

FOLLOWER_RGBA: RGBA = (0.18, 0.30, 0.62, 1.0)
"""Chassis colour of an ordinary rover (slate blue)."""
LEADER_RGBA: RGBA = (1.0, 0.30, 0.0, 1.0)
"""Chassis and marker-panel colour of the leader: saturated orange, used nowhere in the worlds."""
WHEEL_RGBA: RGBA = (0.08, 0.08, 0.08, 1.0)
CASTER_RGBA: RGBA = (0.6, 0.6, 0.6, 1.0)
CAMERA_RGBA: RGBA = (0.05, 0.05, 0.05, 1.0)

DATA_DIR = Path(__file__).resolve().parent / "data"


class RoverSpecError(ValueError):
    """A rover-spec field is invalid; the message names it and the reason."""


@dataclass(frozen=True)
class RoverSpec:
    """Geometry, masses and colours of a differential-drive rover (SI units).

    Attributes:
        name: robot name in the URDF.
        wheel_radius: m.  wheel_width: m.  wheel_mass: kg per wheel.
        track_width: distance between the two wheels' mid-planes (contact points), m.
        chassis_size: (length, width, height) of the chassis box, m.
        chassis_offset_x: chassis centre ahead of the axle, m (moves the centre of mass over
            the front caster).
        chassis_clearance: gap between the ground and the chassis bottom, m.
        chassis_mass: kg.
        caster_radius: m.  caster_mass: kg per caster.
        front_caster_x, rear_caster_x: caster positions along ``x``, m.
        rear_caster_clearance: gap under the rear caster on flat ground, m.
        wheel_friction: lateral friction coefficient of the wheels.
        caster_friction: lateral friction coefficient of the casters (and chassis).
        chassis_rgba: chassis colour.
        marker_panel: add a vertical panel on top of the chassis (the leader's marker).
        marker_size: (thickness x, width y, height z) of the panel, m.
        marker_rgba: panel colour.
        cameras: camera mounts that get a camera link.
    """

    name: str = "loomlab_rover"
    wheel_radius: float = 0.05
    wheel_width: float = 0.03
    wheel_mass: float = 0.3
    track_width: float = 0.30
    chassis_size: tuple[float, float, float] = (0.32, 0.22, 0.08)
    chassis_offset_x: float = 0.04
    chassis_clearance: float = 0.03
    chassis_mass: float = 4.0
    caster_radius: float = 0.02
    caster_mass: float = 0.05
    front_caster_x: float = 0.16
    rear_caster_x: float = -0.10
    rear_caster_clearance: float = 0.003
    wheel_friction: float = 1.2
    caster_friction: float = 0.0
    chassis_rgba: RGBA = FOLLOWER_RGBA
    marker_panel: bool = False
    marker_size: tuple[float, float, float] = (0.10, 0.20, 0.16)
    marker_rgba: RGBA = LEADER_RGBA
    cameras: tuple[CameraMount, ...] = field(
        default_factory=lambda: (CameraMount.forward(), CameraMount.left(), CameraMount.right())
    )

    def __post_init__(self) -> None:
        positive = (
            "wheel_radius", "wheel_width", "wheel_mass", "track_width", "chassis_mass",
            "caster_radius", "caster_mass",
        )
        for name in positive:
            check_number(f"RoverSpec.{name}", getattr(self, name), error=RoverSpecError, gt=0)
        for name in ("chassis_clearance", "rear_caster_clearance", "wheel_friction",
                     "caster_friction"):
            check_number(f"RoverSpec.{name}", getattr(self, name), error=RoverSpecError, ge=0)
        for name in ("chassis_size", "marker_size"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(c) and c > 0 for c in value):
                raise RoverSpecError(f"RoverSpec.{name} must be 3 positive lengths, got {value!r}")
        for name in ("chassis_rgba", "marker_rgba"):
            value = getattr(self, name)
            if len(value) != 4 or not all(0.0 <= c <= 1.0 for c in value):
                raise RoverSpecError(f"RoverSpec.{name} must be 4 numbers in [0, 1], got {value!r}")
        if self.track_width <= self.chassis_size[1] + self.wheel_width:
            raise RoverSpecError(
                f"RoverSpec.track_width ({self.track_width}) must exceed the chassis width plus "
                f"the wheel width ({self.chassis_size[1] + self.wheel_width}) so the wheels clear "
                "the chassis"
            )
        if 2 * self.caster_radius > self.chassis_clearance + self.wheel_radius:
            raise RoverSpecError("RoverSpec.caster_radius is too large to fit under the axle")
        if not self.name.replace("_", "").isalnum():
            raise RoverSpecError(
                f"RoverSpec.name must be letters, digits and underscores, got {self.name!r}"
            )
        kinds = [m.kind for m in self.cameras]
        if len(set(kinds)) != len(kinds):
            raise RoverSpecError(f"RoverSpec.cameras has duplicate mount kinds: {kinds}")

    @classmethod
    def leader(cls, **overrides: object) -> RoverSpec:
        """The leader variant: saturated orange chassis plus an orange marker panel."""
        base = {"name": "loomlab_leader", "chassis_rgba": LEADER_RGBA, "marker_panel": True}
        base.update(overrides)
        return cls(**base)  # type: ignore[arg-type]

    def replace(self, **changes: object) -> RoverSpec:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def drive(self, limits: DriveLimits | None = None) -> DifferentialDrive:
        """The command mapping for this rover's wheel radius and track width."""
        return DifferentialDrive(self.wheel_radius, self.track_width, limits or DriveLimits())

    @property
    def chassis_z(self) -> float:
        """Height of the chassis centre above the ground, m."""
        return self.chassis_clearance + 0.5 * self.chassis_size[2]

    @property
    def footprint_radius(self) -> float:
        """Radius of the circle around the chassis on the ground (half its diagonal), m: the
        footprint that clearance and the wood edge are measured against."""
        return 0.5 * math.hypot(*self.chassis_size[:2])

    @property
    def total_mass(self) -> float:
        """kg, without the camera links and the marker panel."""
        return self.chassis_mass + 2 * self.wheel_mass + 2 * self.caster_mass


def _f(x: float) -> str:
    return f"{x:.6g}"


def _v(values: tuple[float, ...] | list[float]) -> str:
    return " ".join(_f(c) for c in values)


def _box_inertia(m: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = size
    return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)


def _inertial(m: float, ixx: float, iyy: float, izz: float, xyz=(0.0, 0.0, 0.0)) -> str:
    return (
        f'    <inertial>\n      <origin xyz="{_v(xyz)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(m)}"/>\n'
        f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
        f'izz="{_f(izz)}"/>\n'
        "    </inertial>\n"
    )


def _material(name: str, rgba: RGBA) -> str:
    return f'      <material name="{name}"><color rgba="{_v(rgba)}"/></material>\n'


def _shape(kind: str, geometry: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0),
           material: str = "") -> str:
    return (
        f"    <{kind}>\n      <origin xyz=\"{_v(xyz)}\" rpy=\"{_v(rpy)}\"/>\n"
        f"      <geometry>{geometry}</geometry>\n{material}    </{kind}>\n"
    )


def _contact(friction: float) -> str:
    return (
        f'    <contact>\n      <lateral_friction value="{_f(friction)}"/>\n'
        '      <rolling_friction value="0"/>\n      <spinning_friction value="0"/>\n'
        "    </contact>\n"
    )


def _fixed_joint(name: str, child: str, xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    return (
        f'  <joint name="{name}" type="fixed">\n    <parent link="base_link"/>\n'
        f'    <child link="{child}"/>\n    <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>\n'
        "  </joint>\n"
    )


def rover_urdf(spec: RoverSpec | None = None) -> str:
    """The URDF text of a rover (deterministic: the same spec gives the same bytes)."""
    s = spec if spec is not None else RoverSpec()
    r, b = s.wheel_radius, s.track_width
    length, width, height = s.chassis_size
    chassis_xyz = (s.chassis_offset_x, 0.0, s.chassis_z)
    out = [
        '<?xml version="1.0"?>\n'
        "<!-- Generated by robots/urdf.py from RoverSpec; do not edit. -->\n"
        f'<robot name="{s.name}">\n'
    ]

    # base_link: the chassis (inertia about its own centre, placed at chassis_xyz).
    chassis_geom = f'<box size="{_v(s.chassis_size)}"/>'
    out.append('  <link name="base_link">\n')
    out.append(_inertial(s.chassis_mass, *_box_inertia(s.chassis_mass, s.chassis_size),
                         xyz=chassis_xyz))
    out.append(_shape("visual", chassis_geom, chassis_xyz, material=_material("chassis",
                                                                             s.chassis_rgba)))
    out.append(_shape("collision", chassis_geom, chassis_xyz))
    out.append(_contact(s.caster_friction))
    out.append("  </link>\n")

    # Wheels: cylinders whose axis (URDF z) is turned onto y.
    i_axle = 0.5 * s.wheel_mass * r * r
    i_diam = s.wheel_mass * (3 * r * r + s.wheel_width**2) / 12
    wheel_geom = f'<cylinder radius="{_f(r)}" length="{_f(s.wheel_width)}"/>'
    for side, sign in (("left", 1.0), ("right", -1.0)):
        link = f"{side}_wheel"
        out.append(f'  <link name="{link}">\n')
        out.append(_inertial(s.wheel_mass, i_diam, i_axle, i_diam))
        rpy = (math.pi / 2, 0.0, 0.0)
        out.append(_shape("visual", wheel_geom, rpy=rpy, material=_material("wheel", WHEEL_RGBA)))
        # Sphere collision: an exact rolling radius (Bullet's cylinder margin adds ~1.5 %).
        out.append(_shape("collision", f'<sphere radius="{_f(r)}"/>'))
        out.append(_contact(s.wheel_friction))
        out.append("  </link>\n")
        out.append(
            f'  <joint name="{side}_wheel_joint" type="continuous">\n'
            '    <parent link="base_link"/>\n'
            f'    <child link="{link}"/>\n'
            f'    <origin xyz="0 {_f(sign * b / 2)} {_f(r)}" rpy="0 0 0"/>\n'
            '    <axis xyz="0 1 0"/>\n'
            '    <dynamics damping="0" friction="0"/>\n'
            "  </joint>\n"
        )

    # Casters: frictionless spheres.
    rc = s.caster_radius
    i_sphere = 0.4 * s.caster_mass * rc * rc
    caster_geom = f'<sphere radius="{_f(rc)}"/>'
    for name, x, gap in (("front", s.front_caster_x, 0.0),
                         ("rear", s.rear_caster_x, s.rear_caster_clearance)):
        link = f"{name}_caster"
        out.append(f'  <link name="{link}">\n')
        out.append(_inertial(s.caster_mass, i_sphere, i_sphere, i_sphere))
        out.append(_shape("visual", caster_geom, material=_material("caster", CASTER_RGBA)))
        out.append(_shape("collision", caster_geom))
        out.append(_contact(s.caster_friction))
        out.append("  </link>\n")
        out.append(_fixed_joint(f"{name}_caster_joint", link, (x, 0.0, rc + gap)))

    # Leader marker panel on top of the chassis, towards the rear.
    if s.marker_panel:
        mx, my, mz = s.marker_size
        m = 0.1
        out.append('  <link name="marker_panel">\n')
        out.append(_inertial(m, *_box_inertia(m, s.marker_size)))
        geom = f'<box size="{_v(s.marker_size)}"/>'
        out.append(_shape("visual", geom, material=_material("marker", s.marker_rgba)))
        out.append(_shape("collision", geom))
        out.append("  </link>\n")
        top = s.chassis_clearance + height
        x = s.chassis_offset_x - 0.5 * length + 0.5 * mx + 0.01
        out.append(_fixed_joint("marker_panel_joint", "marker_panel", (x, 0.0, top + 0.5 * mz)))

    # Camera links: a small dark box just behind each optical centre.
    for mount in s.cameras:
        link = f"camera_{mount.kind}"
        m = 0.02
        size = (0.02, 0.03, 0.02)
        out.append(f'  <link name="{link}">\n')
        out.append(_inertial(m, *_box_inertia(m, size)))
        out.append(_shape("visual", f'<box size="{_v(size)}"/>', xyz=(-0.012, 0.0, 0.0),
                          material=_material("camera", CAMERA_RGBA)))
        out.append("  </link>\n")
        out.append(_fixed_joint(f"{link}_joint", link, mount.offset_m, mount.rpy()))

    out.append("</robot>\n")
    return "".join(out)


def write_urdf(spec: RoverSpec | None = None, directory: str | os.PathLike | None = None) -> Path:
    """Write the URDF of ``spec`` and return its path.

    By default the file goes to a per-user cache directory under the system temp directory and
    is named by a hash of its contents, so repeated calls reuse it; the write is atomic, so
    parallel processes are safe.
    """
    text = rover_urdf(spec)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    name = (spec or RoverSpec()).name
    folder = Path(directory) if directory is not None else (
        Path(tempfile.gettempdir()) / f"loomlab-urdf-{os.getuid() if hasattr(os, 'getuid') else 0}"
    )
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}-{digest}.urdf"
    if path.exists() and path.read_text() == text:
        return path
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf.tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return path


def urdf_path(spec: RoverSpec | None = None) -> Path:
    """A URDF file for ``spec``: the shipped file when it matches, else :func:`write_urdf`."""
    text = rover_urdf(spec)
    for leader in (False, True):
        shipped = shipped_urdf(leader)
        if shipped.is_file() and shipped.read_text() == text:
            return shipped
    return write_urdf(spec)


def shipped_urdf(leader: bool = False) -> Path:
    """Path of the shipped URDF of the default rover (or the default leader)."""
    return DATA_DIR / ("rover_leader.urdf" if leader else "rover.urdf")


def main() -> None:  # pragma: no cover - regenerates the shipped files
    """Regenerate ``robots/data/rover.urdf`` and ``robots/data/rover_leader.urdf``."""
    DATA_DIR.mkdir(exist_ok=True)
    shipped_urdf(False).write_text(rover_urdf(RoverSpec()))
    shipped_urdf(True).write_text(rover_urdf(RoverSpec.leader()))


if __name__ == "__main__":  # pragma: no cover
    main()
