"""The camera's mount on the rover from a ROS bag's static transforms (``/tf_static``).

A camera's images and ``CameraInfo`` are stamped in the camera's optical frame (ROS REP 103 and
``sensor_msgs/CameraInfo``: ``x`` right, ``y`` down, ``z`` along the optical axis), and a robot
description publishes how that frame sits on the robot on ``/tf_static`` (for example
``base_footprint -> base_link -> camera_link -> camera_optical_frame``). :class:`StaticTransforms`
gathers those transforms message by message, in the same pass over the bag as the odometry;
:meth:`StaticTransforms.mount` composes the chain from the body frame to the camera frame with
``scipy.spatial.transform.Rotation`` and returns loomlab's mount (:class:`BagMount`):

- the body frame is loomlab's, on the ground under the axle midpoint: ``base_footprint`` when
  the camera's transform tree has one (REP 120), else the odometry's child frame, else
  ``base_link`` (the camera height is then taken above that frame, as loomlab's own rover and
  bags put ``base_link`` on the ground; logged at info level);
- ``offset_m`` is the optical frame's origin in the body frame (ahead, left, up);
- the kind is the supported mount nearest the optical axis's heading: ``forward`` (0°),
  ``left`` (+90°) or ``right`` (-90°); ``yaw_deg`` is the axis's heading itself (left
  positive), ``pitch_deg`` its tilt below the horizontal and ``roll_deg`` the camera's turn
  about it (:func:`robots.camera_model.body_from_camera`), all three replayed as they are.

A camera :data:`MAX_DEVIATION_DEG` or more off every supported heading (looking backward), or
rolled by that much, is refused (:class:`~trials.recording.rosbag_read.BagError`, naming the
frames and the angle), as is an optical axis within :data:`VERTICAL_MARGIN_DEG` of vertical
(usually images stamped in ``camera_link``, not the optical frame). Frame names are compared
without a leading ``/`` (ROS 1). A later transform of the same child frame replaces an earlier
one.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from robots.camera_model import MAX_MOUNT_DEVIATION_DEG, MOUNT_YAW_DEG
from trials.recording.rosbag_read import DEFAULT_MOUNT, BagError

log = logging.getLogger(__name__)

STATIC_TOPIC = "/tf_static"
#: heading away from every supported mount, or roll, (deg) from which a camera is refused
MAX_DEVIATION_DEG = MAX_MOUNT_DEVIATION_DEG
#: an optical axis this close (deg) to vertical is refused
VERTICAL_MARGIN_DEG = 10.0
#: angles smaller than this (deg) are rounding: a camera square to its kind stays square
SQUARE_DEG = 1e-9
#: body frames looked for in the camera's tree, in this order (the odometry's child frame
#: goes between the first and the second)
GROUND_FRAME = "base_footprint"
BASE_FRAME = "base_link"


@dataclass(frozen=True)
class BagMount:
    """A camera mount read from ``/tf_static``: loomlab's ``kind``, ``offset_m`` (ahead, left,
    up of ``body_frame``, m), the optical axis's ``yaw_deg`` (left positive, within
    :data:`MAX_DEVIATION_DEG` of the kind's), ``pitch_deg`` (down positive) and the camera's
    ``roll_deg``, and the frames it was composed between."""

    kind: str
    offset_m: tuple[float, float, float]
    yaw_deg: float
    pitch_deg: float
    body_frame: str
    camera_frame: str
    roll_deg: float = 0.0

    @property
    def yaw_offset_deg(self) -> float:
        """The heading left of the kind's axis (deg)."""
        return self.yaw_deg - MOUNT_YAW_DEG[self.kind]

    def describe(self) -> str:
        x, y, z = (_tidy(v, 3) for v in self.offset_m)
        turned = "".join(f", {name} {_tidy(v, 2):.2f} deg" for name, v in
                         (("yaw offset", self.yaw_offset_deg), ("roll", self.roll_deg)) if v)
        return (f"{self.kind} at ({x:.3f}, {y:.3f}, {z:.3f}) m, pitch "
                f"{_tidy(self.pitch_deg, 2):.2f} deg{turned} ({STATIC_TOPIC}: "
                f"{self.body_frame} -> {self.camera_frame})")


def describe_default(camera_frame: str) -> str:
    """What a replay says of a camera that no static chain places: the default mount."""
    kind, (x, y, z), _, pitch, _ = DEFAULT_MOUNT
    return (f"default: {kind} at ({x:.3f}, {y:.3f}, {z:.3f}) m, pitch {pitch:.2f} deg (no "
            f"{STATIC_TOPIC} chain from a body frame to {camera_frame or 'the camera frame'!r})")


def frame_name(frame_id: Any) -> str:
    """A frame id as compared here: a string without ROS 1's leading ``/``."""
    return str(frame_id or "").strip().lstrip("/")


def _matches(frame: str, name: str) -> bool:
    return frame == name or frame.endswith("/" + name)


class StaticTransforms:
    """The transforms of ``tf2_msgs/TFMessage`` messages on ``/tf_static``, gathered message by
    message (:meth:`add`): child frame -> (parent frame, rotation, translation)."""

    def __init__(self) -> None:
        self._edges: dict[str, tuple[str, Rotation, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self._edges)

    def add(self, msg: Any, ns: int = 0) -> None:
        for tf in msg.transforms:
            q, t = tf.transform.rotation, tf.transform.translation
            quat = np.array([float(q.x), float(q.y), float(q.z), float(q.w)])
            xyz = np.array([float(t.x), float(t.y), float(t.z)])
            child, parent = frame_name(tf.child_frame_id), frame_name(tf.header.frame_id)
            if not (child and parent and np.all(np.isfinite(quat)) and np.all(np.isfinite(xyz))
                    and np.linalg.norm(quat) > 1e-9):
                log.warning("%s: transform %r -> %r skipped: empty frame name or non-finite "
                            "values", STATIC_TOPIC, parent, child)
                continue
            self._edges[child] = (parent, Rotation.from_quat(quat), xyz)

    def _neighbours(self) -> dict[str, list[tuple[str, Rotation, np.ndarray]]]:
        """Frame -> [(neighbour, rotation, translation of the neighbour in the frame)]."""
        out: dict[str, list[tuple[str, Rotation, np.ndarray]]] = {}
        for child, (parent, rot, xyz) in self._edges.items():
            out.setdefault(parent, []).append((child, rot, xyz))
            inv = rot.inv()
            out.setdefault(child, []).append((parent, inv, -inv.apply(xyz)))
        return out

    def _poses_from(self, frame: str) -> dict[str, tuple[Rotation, np.ndarray]]:
        """Every frame connected to ``frame``, with its pose (rotation, origin) in ``frame``."""
        nb = self._neighbours()
        poses = {frame: (Rotation.identity(), np.zeros(3))}
        todo = deque([frame])
        while todo:
            f = todo.popleft()
            rot, org = poses[f]
            for g, r, t in nb.get(f, []):
                if g not in poses:
                    poses[g] = (rot * r, org + rot.apply(t))
                    todo.append(g)
        return poses

    def mount(self, camera_frame: str, odometry_frame: str = "") -> BagMount | None:
        """The mount of the camera whose optical frame is ``camera_frame``, or None when no
        transform chain joins it to a body frame (see the module docstring).

        Raises:
            BagError: the optical axis is MAX_DEVIATION_DEG or more off every supported
            heading or within VERTICAL_MARGIN_DEG of vertical, or the camera is rolled by
            MAX_DEVIATION_DEG or more.
        """
        camera_frame = frame_name(camera_frame)
        if not camera_frame:
            return None
        tree = self._poses_from(camera_frame)
        frames = sorted(tree)
        odometry_frame = frame_name(odometry_frame)
        body = (next((f for f in frames if _matches(f, GROUND_FRAME)), None)
                or (odometry_frame if odometry_frame in tree else None)
                or next((f for f in frames if _matches(f, BASE_FRAME)), None))
        if body is None or body == camera_frame:
            return None
        if not _matches(body, GROUND_FRAME):
            log.info("%s: no %s in the camera's transform tree: the camera height is taken "
                     "above %s; give --camera CAMERA.yaml with offset_m if that frame is not "
                     "on the ground", STATIC_TOPIC, GROUND_FRAME, body)
        rot_body, org_body = tree[body]
        inv = rot_body.inv()
        m = inv.as_matrix()  # the camera's axes (columns) in the body frame
        offset = inv.apply(-org_body)
        axis, right = m[:, 2], m[:, 0]
        yaw = math.degrees(math.atan2(axis[1], axis[0]))
        pitch = math.degrees(math.asin(max(-1.0, min(1.0, -axis[2]))))
        kind = min(MOUNT_YAW_DEG, key=lambda k: abs(_wrap_deg(yaw - MOUNT_YAW_DEG[k])))
        off_heading = abs(_wrap_deg(yaw - MOUNT_YAW_DEG[kind]))
        # roll: the image's right axis out of the horizontal plane, about the optical axis
        level_right = np.cross(axis, [0.0, 0.0, 1.0])
        norm = float(np.linalg.norm(level_right))
        roll = (math.degrees(math.atan2(float(np.dot(np.cross(level_right / norm, right), axis)),
                                        float(np.dot(level_right / norm, right))))
                if norm > 1e-9 else 0.0)
        where = f"{STATIC_TOPIC}: {body} -> {camera_frame}"
        if abs(pitch) >= 90.0 - VERTICAL_MARGIN_DEG:
            raise BagError(f"{where}: the optical axis points {'down' if pitch > 0 else 'up'} "
                           f"({pitch:.1f} deg below the horizontal; is {camera_frame} the "
                           "optical frame, z along the axis?); loomlab's cameras look forward "
                           "or sideways: give --camera CAMERA.yaml to override")
        if off_heading >= MAX_DEVIATION_DEG or abs(roll) >= MAX_DEVIATION_DEG:
            raise BagError(f"{where}: the camera looks {yaw:.1f} deg from ahead, rolled "
                           f"{roll:.1f} deg; loomlab's mounts look ahead, left or right, "
                           f"within {MAX_DEVIATION_DEG:g} deg and rolled less than that: give "
                           "--camera CAMERA.yaml to override")
        yaw_offset = _wrap_deg(yaw - MOUNT_YAW_DEG[kind])
        yaw_offset = yaw_offset if abs(yaw_offset) >= SQUARE_DEG else 0.0
        roll = roll if abs(roll) >= SQUARE_DEG else 0.0
        return BagMount(kind, (float(offset[0]), float(offset[1]), float(offset[2])),
                        MOUNT_YAW_DEG[kind] + yaw_offset, float(pitch), body, camera_frame,
                        float(roll))


def _tidy(v: float, digits: int) -> float:
    """``v`` rounded to ``digits``, without the sign of a rounded-away negative (no -0.00)."""
    return round(v, digits) + 0.0


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0
