"""What a ROS bag holds (``loomlab info RUN.bag``): its topics, types, message counts, rates
and duration."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from trials.recording.rosbag_read import BagError, bag_path, open_bag, short_type

log = logging.getLogger(__name__)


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


def describe_bag(path: str | os.PathLike) -> dict[str, Any]:
    """The facts ``loomlab info`` prints about a ROS bag, as JSON-ready data: its kind and
    storage, duration, message count and per topic the type, count and rate (from the receive
    times). Reads every message record (not the data) once.

    Raises:
        BagError: the bag cannot be read."""
    p = bag_path(path)
    with open_bag(p) as reader:
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        count: dict[str, int] = {}
        try:
            for con, ns, _raw in reader.messages():
                first.setdefault(con.topic, ns)
                last[con.topic] = ns
                count[con.topic] = count.get(con.topic, 0) + 1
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
    return {
        "path": str(path), "kind": f"ROS {ros} bag", "storage": storage,
        "messages": sum(count.values()), "start_s": start / 1e9,
        "duration_s": (end - start) / 1e9,
        "topics": [{"topic": t.topic, "type": short_type(t.msgtype), "messages": t.messages,
                    "rate_hz": round(t.rate_hz, 3)} for t in topics],
    }


def describe_text(d: Mapping[str, Any]) -> str:
    """:func:`describe_bag` as the lines ``loomlab info`` prints."""
    lines = [f"file:        {d['path']}", f"kind:        {d['kind']} ({d['storage']} storage)",
             f"start:       {d['start_s']:.3f} s", f"duration:    {d['duration_s']:.3f} s",
             f"messages:    {d['messages']}", "",
             f"{'topic':40s} {'type':32s} {'messages':>8s} {'rate Hz':>8s}"]
    for t in d["topics"]:
        lines.append(f"{t['topic']:40s} {t['type']:32s} {t['messages']:8d} {t['rate_hz']:8.2f}")
    return "\n".join(lines)
