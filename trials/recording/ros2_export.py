"""A loomlab recording (MCAP) converted to a ROS 2 bag (``loomlab export --ros2``)."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from trials.recording.ros2_messages import FRAME_FORMATS
from trials.recording.ros2_writer import Ros2BagRecorder
from trials.sim.stream import (
    SwitchEvent,
    TrialSummary,
)

log = logging.getLogger(__name__)


def export_ros2(recording: Any, out: str | os.PathLike, *, storage: str = "mcap") -> Path:
    """Convert a loomlab MCAP recording (``trials.recording.reader.Recording``) into a ROS 2
    bag at ``out``, with the topics of the module docstring; frames are copied as recorded
    (PNG or JPEG, not re-encoded).

    Raises:
        RecordingError: the recording has no metadata or is damaged; RecorderError."""
    import base64

    from contract.percept import percept_from_dict
    from trials.recording.ticks import iter_ticks, meta_from_dict, sample_from_tick

    meta = recording.require_meta()
    fmt = str((meta.get("recording") or {}).get("frame_format", "png"))
    writer = Ros2BagRecorder(out, frame_format=fmt if fmt in FRAME_FORMATS else "png",
                             storage=storage)
    writer.start(meta_from_dict(meta))
    try:
        for tick in iter_ticks(recording):
            for sw in tick.switches:
                writer.switch(SwitchEvent(float(sw["t"]), tick.vehicle, sw["from_primitive"],
                                          sw["to_primitive"], sw["reason"]))
            sample = sample_from_tick(tick)
            if sample is not None:
                writer.vehicle(sample)
            elif tick.odometry is not None:  # real footage: odometry, no true pose or command
                o = tick.odometry
                writer.odometry(tick.t, tick.vehicle, o["x"], o["y"], o["theta"], o["v"],
                                o["omega"])
            if tick.image is not None:
                data = base64.b64decode(tick.image["data"])
                percept = None if tick.percept is None else percept_from_dict(tick.percept)
                writer.encoded_frame(tick.t, tick.vehicle, data,
                                     str(tick.image.get("format", "png")), percept)
        s = recording.summary
        summary = None if s is None else TrialSummary(float(s.get("t", 0.0)),
                                                      str(s.get("outcome", "")),
                                                      dict(s.get("metrics") or {}))
    except BaseException:
        writer.abort()
        raise
    writer.close(summary)
    return writer.path
