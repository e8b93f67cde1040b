"""Malformed inputs for the hardening tests: world files, camera YAML, odometry CSV, edited and
cut recordings, a tiny video. Shared by tests/test_hardening.py and the property tests."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from worlds.loader import world_path

CAMERA_YAML = """image_width: 320
image_height: 240
camera_name: front
camera_matrix: {rows: 3, cols: 3, data: [160.0, 0.0, 159.5, 0.0, 160.0, 119.5, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
"""

ODOMETRY_CSV = "t,v,omega\n" + "".join(f"{k / 30:.6f},0.5,0.0\n" for k in range(31))


def default_world_text() -> str:
    return world_path("bamberger-corridor").read_text(encoding="utf-8")


def scaled_world(factor: float) -> str:
    """The default world file with every coordinate inside an array multiplied by ``factor``."""
    return re.sub(r"(?<=[\[ ,])-?\d+\.\d+(?=[\],])",
                  lambda m: repr(float(m.group(0)) * factor), default_world_text())


def billion_laughs(levels: int = 9) -> str:
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        prev = chr(ord("a") + i - 1)
        cur = chr(ord("a") + i)
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\nimage_width: 320\n"


def write_video(path: Path, frames: int = 4, size: tuple[int, int] = (320, 240)) -> Path:
    rng = np.random.default_rng(0)
    w = imageio.get_writer(str(path), fps=30, codec="libx264", pixelformat="yuv420p",
                           ffmpeg_log_level="error", macro_block_size=16)
    for _ in range(frames):
        w.append_data(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    w.close()
    return path


def rewrite_recording(src: Path, dst: Path,
                      edit: Callable[[str, Any], Any]) -> Path:
    """Copy a recording message by message, with ``edit(topic, data)`` giving each message's
    new JSON data (``data`` itself to keep it). Schemas and channels are kept."""
    with open(src, "rb") as fh, open(dst, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start("x-loomlab-test", "hostile.py")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in make_reader(fh).iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id])
            data = edit(channel.topic, json.loads(message.data))
            writer.add_message(channels[channel.id], log_time=message.log_time,
                               data=json.dumps(data).encode(),
                               publish_time=message.publish_time)
        writer.finish()
    return dst
