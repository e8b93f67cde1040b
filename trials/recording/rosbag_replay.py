"""A real rover run from a ROS bag through the vision stack (``loomlab replay --bag``).

:func:`replay_bag` takes the camera stream, the camera calibration and the odometry out of a
bag (topics found by message type, :mod:`trials.recording.rosbag_read`) and hands them to the
one footage path, :func:`trials.recording.footage_replay.replay_frames` (the trial's own vision
perception, percepts to CSV or MCAP). The camera's mount is read from the bag's ``/tf_static``
(:mod:`trials.recording.rosbag_mount`) unless a camera YAML gives it.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trials.recording.footage import read_camera_yaml
from trials.recording.footage_replay import VideoReplayResult, check_out, replay_frames
from trials.recording.rosbag_mount import STATIC_TOPIC, StaticTransforms, describe_default
from trials.recording.rosbag_read import (
    CAMERA_INFO_TYPE,
    DEFAULT_MOUNT,
    IMAGE_TYPES,
    ODOMETRY_TYPE,
    TF_TYPE,
    BagError,
    OdometryReadings,
    TfReadings,
    camera_from_info,
    choose_topic,
    decode_image,
    is_rectified_topic,
    jpeg_bytes,
    messages,
    open_bag,
    short_type,
    sibling_info_topic,
    stamp_s,
)

log = logging.getLogger(__name__)


@dataclass
class BagReplayResult(VideoReplayResult):
    """What :func:`replay_bag` did: the footage result plus the topics it read."""

    image_topic: str = ""
    odometry_topic: str = ""
    camera_source: str = ""
    camera_mount: str = ""  # where the mount came from, and what it is


def replay_bag(
    bag: str | os.PathLike, out: str | os.PathLike, *,
    image_topic: str | None = None,
    odom_topic: str | None = None,
    camera_info_topic: str | None = None,
    camera_yaml: str | os.PathLike | None = None,
    world: str | os.PathLike | None = None,
    landmarks: str | os.PathLike | None = None,
    overrides: Mapping[str, Any] | None = None,
    percept_fn: Any = None,
    vehicle: str = "rover",
    frame_format: str = "jpeg",
    record_frames: bool = True,
    max_frames: int | None = None,
    start_s: float = 0.0,
    duration_s: float | None = None,
    image_latency_s: float = 0.0,
    downscale: int = 1,
) -> BagReplayResult:
    """Run a bag's camera stream with its odometry through the vision perception and write the
    percepts (``out``: ``.csv`` or ``.mcap``, as :func:`~trials.recording.footage_replay.
    replay_frames`). Topics as in the module docstring; the mount from ``/tf_static`` (the
    chain from the body frame to the images' optical frame), else forward at the default
    offset; ``camera_yaml`` replaces the bag's ``CameraInfo`` and gives the mount.

    A frame's time is its header stamp minus ``image_latency_s`` (a camera driver that stamps
    frames on arrival stamps them that much after the exposure; the odometry is interpolated
    at the corrected time). Only the frames from ``start_s`` after the first frame, for
    ``duration_s`` (default: to the end), are replayed; the bag's later part is not read.
    ``downscale`` > 1 averages the frames over blocks of that many pixels a side before the
    estimator (:mod:`trials.recording.downscale`).

    Raises:
        BagError: no image or odometry topic, several and no choice, no calibration, an
        unknown encoding, a damaged or truncated bag, stamps out of order, a camera on
        ``/tf_static`` that no loomlab mount describes; FileNotFoundError.
    """
    out = Path(out)
    start_s, duration_s, image_latency_s = _window(start_s, duration_s, image_latency_s)
    check_out(out)
    with open_bag(bag) as reader:
        img_topic = choose_topic(reader, bag, IMAGE_TYPES, image_topic, "image",
                                 "--image-topic")
        if img_topic is None:
            raise BagError(f"{bag}: no image topic (sensor_msgs/Image or CompressedImage); "
                           f"topics: {_listing(reader)}")
        img_con = [c for c in reader.connections if c.topic == img_topic]
        n_images = sum(c.msgcount for c in img_con)
        kinds = {c.topic: c.msgtype for c in reader.connections}
        odo_src = tf_src = None
        if odom_topic is not None and kinds.get(odom_topic) == TF_TYPE:
            tf_src = odom_topic
        else:
            odo_src = choose_topic(reader, bag, (ODOMETRY_TYPE,), odom_topic, "odometry",
                                   "--odom-topic")
            if odo_src is None:
                tf_src = choose_topic(reader, bag, (TF_TYPE,), None, "tf", "--odom-topic",
                                      prefer="/tf")
        if odo_src is None and tf_src is None:
            raise BagError(f"{bag}: no odometry (nav_msgs/Odometry, or transforms on /tf); "
                           f"topics: {_listing(reader)}")
        info_con: list[Any] = []
        if camera_yaml is None:
            info_topic = choose_topic(reader, bag, (CAMERA_INFO_TYPE,), camera_info_topic,
                                      "camera info", "--camera-info-topic",
                                      prefer=sibling_info_topic(img_topic))
            if info_topic is None:
                raise BagError(f"{bag}: no sensor_msgs/CameraInfo topic; give --camera "
                               "CAMERA.yaml")
            info_con = [c for c in reader.connections if c.topic == info_topic]
        odo_topic = odo_src or tf_src or ""
        readings = OdometryReadings() if odo_src is not None else TfReadings()
        # one pass for the image stamps (the first frame decoded, so that a bad encoding is
        # known before anything is written), the odometry and the calibration; the frames are
        # the second (a compressed ROS 1 or MCAP bag is decompressed once per pass)
        static = StaticTransforms()
        static_con = ([c for c in reader.connections
                       if c.topic == STATIC_TOPIC and c.msgtype == TF_TYPE]
                      if camera_yaml is None else [])
        stamps, info, image_frame = _survey(reader, bag, img_con, odo_topic, readings, info_con,
                                            static, static_con)
        if len(stamps) < 1:
            raise BagError(f"{bag}: {img_topic} has no messages")
        span = stamps[-1] - stamps[0]
        rate = (len(stamps) - 1) / span if len(stamps) > 1 and span > 0 else 30.0
        # the window in stamps (the latency moves every frame alike)
        lo = stamps[0] + start_s
        hi = math.inf if duration_s is None else lo + duration_s
        slack = 1e-9  # stamps are whole nanoseconds
        if not any(lo - slack <= t <= hi + slack for t in stamps):
            raise BagError(f"{bag}: {img_topic}: no frame between {start_s:g} s and "
                           f"{'the end' if duration_s is None else f'{start_s + duration_s:g} s'}"
                           f" after the first ({len(stamps)} frames over {span:.3f} s)")
        if isinstance(readings, OdometryReadings):
            table = readings.table(f"{bag}: {odo_topic}")
            odo_name, odo_frame = odo_topic, readings.child_frame
        else:
            table, odo_frame = readings.table(f"{bag}: {odo_topic}")
            odo_name = f"{odo_topic} ({odo_frame})"
        if camera_yaml is not None:
            cam = read_camera_yaml(camera_yaml, rate_hz=rate)
            cam_src = mount_src = str(camera_yaml)
        else:
            if info is None:
                raise BagError(f"{bag}: {info_topic} has no messages; give --camera "
                               "CAMERA.yaml")
            cam, cam_src, mount_src = _bag_camera(bag, info, info_topic, img_topic,
                                                  image_frame, static, odo_frame, rate)

        def frames() -> Iterator[tuple[int, float, np.ndarray, bytes | None]]:
            last = -math.inf
            for i, (_, ns, m) in enumerate(messages(reader, img_con, bag)):
                t = stamp_s(m, ns)
                if t <= last:
                    raise BagError(f"{bag}: {img_topic}: header stamps must increase: message "
                                   f"{i} is at {t:.9f} s after {last:.9f} s")
                last = t
                if t < lo - slack:
                    continue
                if t > hi + slack:
                    return
                rgb = decode_image(m, f"{bag}: {img_topic}: message {i}")
                yield i, t - image_latency_s, rgb, jpeg_bytes(m)

        res = replay_frames(
            frames(), cam, table, out, source=f"{bag}: {img_topic}", world=world,
            landmarks=landmarks,
            percept_fn=percept_fn, overrides=overrides, vehicle=vehicle,
            frame_format=frame_format, record_frames=record_frames, max_frames=max_frames,
            downscale=downscale,
            settings={"bag": str(bag), "image_topic": img_topic, "odometry": odo_name,
                      "camera": cam_src, "camera_mount": mount_src, "fps": rate,
                      "images": n_images, "start_s": start_s, "duration_s": duration_s,
                      "image_latency_s": image_latency_s})
    return BagReplayResult(res.out, res.frames, res.skipped, res.fps, res.percepts,
                           img_topic, odo_name, cam_src, mount_src)


def _bag_camera(bag: Any, info: Any, info_topic: str, img_topic: str, image_frame: str,
                static: StaticTransforms, odo_frame: str, rate: float
                ) -> tuple[Any, str, str]:
    """The camera of the bag's ``CameraInfo`` message ``info`` at its mount on ``/tf_static``
    (the images' optical frame, else the calibration's), the default mount when no chain
    reaches it; ``P`` for a rectified image topic. Returns the camera, its source and the
    mount's description."""
    optical = image_frame or str(info.header.frame_id or "")
    try:
        found = static.mount(optical, odo_frame)
    except BagError as exc:
        raise BagError(f"{bag}: {exc}") from None
    if found is None:
        mount, mount_src = DEFAULT_MOUNT, describe_default(optical)
        log.warning("%s: mount %s; give --camera CAMERA.yaml with the mount if it differs",
                    bag, mount_src)
    else:
        mount = (found.kind, found.offset_m, found.yaw_deg, found.pitch_deg, found.roll_deg)
        mount_src = found.describe()
    rectified = is_rectified_topic(img_topic)
    cam = camera_from_info(info, f"{bag}: {info_topic}", rate, mount, rectified)
    return cam, f"{info_topic} (P: rectified images)" if rectified else info_topic, mount_src


def _window(start_s: Any, duration_s: Any, latency_s: Any) -> tuple[float, float | None, float]:
    """The replay window and latency as floats, checked: ``start_s`` >= 0, ``duration_s`` > 0
    (or None), ``latency_s`` within a second either way."""
    def number(name: str, value: Any) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise BagError(f"{name} must be a number, got {value!r}") from None
        if not math.isfinite(v):
            raise BagError(f"{name} must be finite, got {value!r}")
        return v

    start = number("--start", start_s)
    if start < 0:
        raise BagError(f"--start must be >= 0 s, got {start:g}")
    duration = None if duration_s is None else number("--duration", duration_s)
    if duration is not None and duration <= 0:
        raise BagError(f"--duration must be > 0 s, got {duration:g}")
    latency = number("--image-latency", latency_s)
    if abs(latency) > 1.0:
        raise BagError(f"--image-latency must be within 1 s either way, got {latency:g}")
    return start, duration, latency


def _survey(reader: Any, bag: Any, img_con: Sequence[Any], odo_topic: str,
            readings: OdometryReadings | TfReadings, info_con: Sequence[Any],
            static: StaticTransforms, static_con: Sequence[Any]
            ) -> tuple[list[float], Any, str]:
    """One pass over the image, odometry, camera-info and static-transform connections in bag
    order: the image stamps (the first image decoded), the odometry into ``readings``, the
    static transforms into ``static``, the first ``CameraInfo`` message (None when there is
    none or no ``info_con``) and the first image's frame id."""
    image_topic = img_con[0].topic
    odo_con = [c for c in reader.connections if c.topic == odo_topic]
    static_con = [c for c in static_con if c.topic != odo_topic]
    stamps: list[float] = []
    info, frame = None, ""
    for con, ns, m in messages(reader, [*img_con, *odo_con, *info_con, *static_con], bag):
        if con.topic == image_topic:
            if not stamps:
                decode_image(m, f"{bag}: {image_topic}: message 0")
                frame = str(m.header.frame_id or "")
            stamps.append(stamp_s(m, ns))
        elif con.topic == odo_topic:
            readings.add(m, ns)
        elif con.topic == STATIC_TOPIC:
            static.add(m, ns)
        elif info is None:
            info = m
    return stamps, info, frame


def _listing(reader: Any) -> str:
    kinds = {c.topic: c.msgtype for c in reader.connections}
    return ", ".join(f"{t} ({short_type(k)})" for t, k in sorted(kinds.items())) or "none"
