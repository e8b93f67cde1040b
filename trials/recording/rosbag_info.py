"""What a ROS bag holds (``loomlab info RUN.bag``): its topics, types, message counts, rates
and duration, and per ``CameraInfo`` topic the camera a replay would assume: image size, focal
lengths, distortion model, and the mount its ``/tf_static`` gives
(:mod:`trials.recording.rosbag_mount`). A bag loomlab wrote (``run --record-format ros2``,
``export --ros2``) also holds the trial's metadata on ``/trial/meta``: its world, seed,
perception and vehicles are shown, and the world file's text with ``--world``."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from trials.recording.reader import rate_text
from trials.recording.rosbag_mount import STATIC_TOPIC, StaticTransforms, describe_default
from trials.recording.rosbag_read import (
    CAMERA_INFO_TYPE,
    IMAGE_TYPES,
    ODOMETRY_TYPE,
    TF_TYPE,
    BagError,
    bag_path,
    camera_from_info,
    choose_topic,
    open_bag,
    short_type,
    sibling_info_topic,
)

log = logging.getLogger(__name__)

#: where loomlab's ROS 2 bags keep the trial's metadata (``std_msgs/String``, JSON)
META_TOPIC = "/trial/meta"
STRING_TYPE = "std_msgs/msg/String"
#: the metadata fields ``loomlab info`` shows
META_FIELDS = ("world_name", "seed", "perception", "physics_hz", "control_hz", "vehicles")


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its type, message count, time span (receive times) and rate."""

    topic: str
    msgtype: str
    messages: int
    first_s: float | None
    last_s: float | None

    @property
    def rate_hz(self) -> float:
        if self.messages < 2 or self.first_s is None or self.last_s is None:
            return 0.0
        span = self.last_s - self.first_s
        return (self.messages - 1) / span if span > 0 else 0.0


def describe_bag(path: str | os.PathLike, *, world_text: bool = False) -> dict[str, Any]:
    """The facts ``loomlab info`` prints about a ROS bag, as JSON-ready data: its kind and
    storage, duration, message count, per topic the type, count and rate (from the receive
    times), the cameras (:func:`_cameras`), and ``trial``: the loomlab trial metadata of
    :data:`META_FIELDS` with ``world_text_chars`` (and ``world_text`` when ``world_text``), or
    None for a bag without them. Reads every message record once, and decodes only the first
    message of each ``CameraInfo`` topic, the ``/tf_static`` messages and the first
    ``/trial/meta``.

    Raises:
        BagError: the bag cannot be read."""
    p = bag_path(path)
    with open_bag(p) as reader:
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        count: dict[str, int] = {}
        infos: dict[str, Any] = {}
        static = StaticTransforms()
        meta: Any = None
        try:
            for con, ns, raw in reader.messages():
                first.setdefault(con.topic, ns)
                last[con.topic] = ns
                count[con.topic] = count.get(con.topic, 0) + 1
                if con.msgtype == CAMERA_INFO_TYPE and con.topic not in infos:
                    infos[con.topic] = reader.deserialize(raw, con.msgtype)
                elif con.topic == STATIC_TOPIC and con.msgtype == TF_TYPE:
                    static.add(reader.deserialize(raw, con.msgtype))
                elif con.topic == META_TOPIC and con.msgtype == STRING_TYPE and meta is None:
                    meta = reader.deserialize(raw, con.msgtype).data
        except Exception as exc:  # noqa: BLE001 - rosbags' storages raise many types
            raise BagError(f"{path}: the bag is damaged or truncated after "
                           f"{sum(count.values())} messages ({type(exc).__name__}: {exc})"
                           ) from None
        types = {c.topic: c.msgtype for c in reader.connections}
        topics = [TopicSummary(t, types[t], count.get(t, 0),
                               first[t] / 1e9 if t in first else None,
                               last[t] / 1e9 if t in last else None) for t in sorted(types)]
        ros = 2 if reader.is2 else 1
        storage = ("rosbag1" if ros == 1 else
                   "mcap" if (p.suffix.lower() == ".mcap" or any(p.glob("*.mcap")))
                   else "sqlite3")
        start = min(first.values()) if first else 0
        end = max(last.values()) if last else 0
        replay = _replay_choice(reader, p)
    return {
        "path": str(path), "kind": f"ROS {ros} bag", "storage": storage,
        "messages": sum(count.values()), "start_s": start / 1e9,
        "duration_s": (end - start) / 1e9,
        "topics": [{"topic": t.topic, "type": short_type(t.msgtype), "messages": t.messages,
                    "rate_hz": round(t.rate_hz, 3)} for t in topics],
        "cameras": _cameras(infos, static),
        "replay": replay,
        "trial": _trial(path, meta, world_text),
    }


def _trial(path: Any, text: str | None, world_text: bool) -> dict[str, Any] | None:
    """The trial metadata of a ``/trial/meta`` message's JSON ``text`` (None: none in the
    bag; a text that is not a JSON object is reported with a warning and left out)."""
    if text is None:
        return None
    try:
        meta = json.loads(text)
    except ValueError as exc:
        log.warning("%s: %s is not JSON (%s); its trial metadata is not shown", path,
                    META_TOPIC, exc)
        return None
    if not isinstance(meta, dict):
        log.warning("%s: %s is not a JSON object; its trial metadata is not shown", path,
                    META_TOPIC)
        return None
    out = {k: meta[k] for k in META_FIELDS if k in meta}
    world = meta.get("world_text")
    world = world if isinstance(world, str) else ""
    out["world_text_chars"] = len(world)
    if world_text:
        out["world_text"] = world
    return out


def _replay_choice(reader: Any, path: Any) -> dict[str, str]:
    """The topics ``replay --bag`` would take without options (the choice of
    :func:`~trials.recording.rosbag_read.choose_topic`), or why it needs one."""
    def pick(types: tuple[str, ...], what: str, option: str, prefer: str | None = None) -> str:
        try:
            topic = choose_topic(reader, path, types, None, what, option, prefer=prefer)
        except BagError as exc:  # several candidates: the message lists them
            return str(exc).removeprefix(f"{path}: ")
        return topic or "none"

    image = pick(IMAGE_TYPES, "image", "--image-topic")
    odometry = pick((ODOMETRY_TYPE,), "odometry", "--odom-topic")
    if odometry == "none":
        odometry = pick((TF_TYPE,), "tf", "--odom-topic", prefer="/tf")
    info = pick((CAMERA_INFO_TYPE,), "camera info", "--camera-info-topic",
                prefer=sibling_info_topic(image) if image.startswith("/") else None)
    return {"image_topic": image, "odometry_topic": odometry, "camera_info_topic": info}


def _cameras(infos: Mapping[str, Any], static: StaticTransforms) -> list[dict[str, Any]]:
    """Per ``CameraInfo`` topic (its first message): frame, size, fx, fy and the distortion
    model (``none`` when every coefficient is zero) as a replay reads them
    (:func:`~trials.recording.rosbag_read.camera_from_info`; ``calibration`` says why it is
    refused instead), and the mount from ``/tf_static`` (its description, the default one's, or
    why it is refused)."""
    out = []
    for topic, m in sorted(infos.items()):
        frame = str(m.header.frame_id or "")
        entry: dict[str, Any] = {"topic": topic, "frame_id": frame}
        try:  # read as a replay reads it
            cam = camera_from_info(m, topic, 0.0)
            entry.update(width=cam.info.width, height=cam.info.height, fx=cam.info.fx,
                         fy=cam.info.fy,
                         distortion_model=cam.distortion_model if cam.distorted else "none")
        except BagError as exc:
            entry["calibration"] = f"refused: {exc}"
        try:
            found = static.mount(frame)
            entry["mount"] = found.describe() if found is not None else describe_default(frame)
        except BagError as exc:
            entry["mount"] = f"refused: {exc}"
        out.append(entry)
    return out


def describe_text(d: Mapping[str, Any]) -> str:
    """:func:`describe_bag` as the lines ``loomlab info`` prints."""
    lines = [f"file:        {d['path']}", f"kind:        {d['kind']} ({d['storage']} storage)",
             f"start:       {d['start_s']:.3f} s", f"duration:    {d['duration_s']:.3f} s",
             f"messages:    {d['messages']}", "",
             f"{'topic':40s} {'type':32s} {'messages':>8s} {'rate Hz':>8s}"]
    for t in d["topics"]:
        lines.append(f"{t['topic']:40s} {t['type']:32s} {t['messages']:8d} "
                     f"{rate_text(t['messages'], t['rate_hz'])}")
    r = d.get("replay")
    if r:
        lines += ["", f"replay --bag would read: images {r['image_topic']}; odometry "
                      f"{r['odometry_topic']}; calibration {r['camera_info_topic']}"]
    for c in d.get("cameras", []):
        calib = c.get("calibration") or (
            f"{c['width']}x{c['height']} px, fx {c['fx']:.2f}, fy {c['fy']:.2f}, "
            f"distortion {c['distortion_model']}")
        lines += ["", f"camera:      {c['topic']} (frame {c['frame_id'] or 'none'}): {calib}",
                  f"  mount:     {c['mount']}"]
    trial = d.get("trial")
    if trial is not None:
        lines += ["", "trial:       (written by loomlab, /trial/meta)"]
        lines += [f"  {k + ':':12s} {trial[k]}" for k in META_FIELDS if k in trial]
        lines.append(f"  {'world file:':12s} {trial['world_text_chars']} characters recorded")
        if "world_text" in trial:
            lines += ["", "world file:", trial["world_text"]]
    return "\n".join(lines)
