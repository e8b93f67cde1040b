"""The ROS 2 bag's vocabulary: topics and message types per vehicle, PNG encoding, the QoS of
latched topics (used by :mod:`trials.recording.ros2_writer`)."""

from __future__ import annotations

import logging
import math
from typing import Any

log = logging.getLogger(__name__)

FRAME_FORMATS = ("png", "jpeg")
STORAGES = ("mcap", "sqlite3")
#: rosbag2 metadata version written (rosbags writes 8 or 9)
BAG_VERSION = 8
FORMAT_VERSION = 1

STRING = "std_msgs/msg/String"
TYPES = {
    "image": "sensor_msgs/msg/CompressedImage", "camera_info": "sensor_msgs/msg/CameraInfo",
    "odom": "nav_msgs/msg/Odometry", "pose": "geometry_msgs/msg/PoseStamped",
    "tf": "tf2_msgs/msg/TFMessage", "cmd_vel": "geometry_msgs/msg/Twist",
}


def topics_of(vehicle: str) -> dict[str, tuple[str, str]]:
    """Per stream item of vehicle ``vehicle``: ``(topic, message type)``."""
    v = vehicle
    return {
        "image": (f"/{v}/camera/image_raw/compressed", TYPES["image"]),
        "camera_info": (f"/{v}/camera/camera_info", TYPES["camera_info"]),
        "odom": (f"/{v}/odom", TYPES["odom"]), "pose": (f"/{v}/pose", TYPES["pose"]),
        "cmd_vel": (f"/{v}/cmd_vel", TYPES["cmd_vel"]),
        "wheel_command": (f"/{v}/wheel_command", STRING),
        "percept": (f"/{v}/percept", STRING), "mode": (f"/{v}/mode", STRING),
        "switch": (f"/{v}/switch", STRING),
    }


def yaw_q(theta: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta))


def qos(latched: bool) -> Any:
    """The offered QoS of a topic: reliable, keep last; transient local when ``latched``
    (``/tf_static``), so that ``ros2 bag play`` serves it to late subscribers."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)
