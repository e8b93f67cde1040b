"""Read loomlab MCAP recordings robustly: complete, truncated (killed recorder) or damaged.

:func:`open_recording` reads the file once, sequentially, record by record (it never needs the
summary at the end of the file, which a killed recorder never wrote), checking the CRC of every
chunk:

- a **complete** file is read whole;
- a **truncated** file (the writer stopped in the middle of a chunk, e.g. on SIGKILL) yields
  every complete chunk before the cut; :attr:`Recording.truncated` is True and
  :attr:`Recording.problem` says where the file ends;
- a **corrupted** file (bad magic, a chunk whose CRC or compression fails, a record longer than
  the file, a message that is not JSON) raises :class:`RecordingError` naming the file, the byte
  offset and what is wrong. Set ``on_corrupt="stop"`` to keep the messages before the damage
  instead.

Messages are decoded from JSON only (nothing is ever unpickled); the schemas are the JSON
schemas stored in the file.
"""

from __future__ import annotations

import json
import logging
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, InvalidMagic, McapError, RecordLengthLimitExceeded
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from trials.recording.errors import OneLineError
from trials.recording.validate import message_problem

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
#: The largest chunk (uncompressed) the reader accepts; a larger size field is damage.
MAX_CHUNK_BYTES = 1 << 30


class _LengthBeyondFile(ValueError):
    """A length field that asks for more bytes than the whole file has."""


class _BoundedFile:
    """A file whose reads refuse a length larger than the file (a corrupted length field)
    instead of allocating it; shorter reads past the end return what is there, as usual."""

    def __init__(self, fh: Any, size: int) -> None:
        self._fh, self._size = fh, size

    def read(self, n: int = -1) -> bytes:
        if n is not None and n > self._size:
            raise _LengthBeyondFile(f"a length field asks for {n} bytes, the file has "
                                    f"{self._size}")
        return self._fh.read(n)

    def tell(self) -> int:
        return self._fh.tell()


class RecordingError(OneLineError):
    """A recording that cannot be read: not MCAP, corrupted, or without the needed content."""


@dataclass(frozen=True)
class RecordedMessage:
    """One decoded message: its topic, schema name, log time (ns) and JSON content."""

    topic: str
    schema: str
    log_time_ns: int
    data: Any

    @property
    def t(self) -> float:
        """The exact trial time (s): the message's ``t`` field, else the log time."""
        if isinstance(self.data, dict) and isinstance(self.data.get("t"), int | float):
            return float(self.data["t"])
        return self.log_time_ns / 1e9


@dataclass
class ChannelInfo:
    """A channel of the recording and its statistics."""

    id: int
    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    schema_data: bytes = b""
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def json_schema(self) -> dict[str, Any]:
        """The channel's JSON schema (``{}`` when it has none)."""
        if not self.schema_data:
            return {}
        return json.loads(self.schema_data)

    @property
    def rate_hz(self) -> float:
        """Mean message rate over the channel's span (0 with fewer than 2 messages)."""
        if self.count < 2 or self.first_ns is None or self.last_ns is None:
            return 0.0
        span = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / span if span > 0 else 0.0


def rate_text(count: int, rate_hz: float, width: int = 8) -> str:
    """A channel's rate as ``loomlab info`` prints it: ``-`` for a channel with fewer than 2
    messages, which has no rate (its ``rate_hz`` is 0), else Hz with 2 decimals."""
    return f"{'-' if count < 2 else f'{rate_hz:.2f}':>{width}s}"


@dataclass
class Recording:
    """What :func:`open_recording` found in a file (see the module docstring).

    Attributes:
        path: the file.
        library, profile: from the MCAP header.
        channels: topic -> :class:`ChannelInfo` with message counts.
        chunks: number of complete chunks read; ``compression``: their compression(s).
        complete: the footer was read (the recorder closed the file).
        truncated: the file ends inside a record (the recorder was killed).
        problem: what was wrong ("" for a complete file).
        meta: the ``/trial/meta`` message (``None`` if the file has none).
        summary: the ``/trial/summary`` message (``None`` if the trial did not end).
        start_ns, end_ns: the first and last log time.
        bytes_read: the offset up to which the file was read.
    """

    path: Path
    library: str = ""
    profile: str = ""
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    chunks: int = 0
    compression: set[str] = field(default_factory=set)
    complete: bool = False
    truncated: bool = False
    problem: str = ""
    meta: dict[str, Any] | None = None
    summary: dict[str, Any] | None = None
    start_ns: int | None = None
    end_ns: int | None = None
    bytes_read: int = 0
    on_corrupt: str = "raise"

    @property
    def message_count(self) -> int:
        return sum(c.count for c in self.channels.values())

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    def topics(self, schema: str | None = None) -> list[str]:
        """Topics, in order of appearance; only those of ``schema`` when given."""
        return [c.topic for c in self.channels.values() if schema is None or c.schema == schema]

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """The messages (of ``topics``, when given) in file order (= time order for recordings
        made by :class:`trials.recording.recorder.McapRecorder`), decoded from JSON.

        Reads only up to where :func:`open_recording` stopped, so a truncated file yields its
        complete chunks and then ends quietly."""
        wanted = None if topics is None else set(topics)
        for channel, message in _iter_messages(self.path, self.bytes_read, self.on_corrupt):
            if wanted is not None and channel.topic not in wanted:
                continue
            yield RecordedMessage(channel.topic, channel.schema, message.log_time,
                                  _decode(self.path, channel, message))

    def require_meta(self) -> dict[str, Any]:
        """The trial metadata, or a :class:`RecordingError` saying it is missing."""
        if self.meta is None:
            raise RecordingError(f"{self.path}: no /trial/meta message: not a loomlab trial "
                                 "recording (or its first chunk is lost)")
        return self.meta


class _IntegerTooLong(ValueError):
    pass


def _parse_int(text: str) -> int:
    """JSON integers fit in 64 bits (a longer one is damage, and would overflow a float)."""
    if len(text.lstrip("-")) > 20:
        raise _IntegerTooLong(f"an integer of {len(text)} digits")
    return int(text)


def _decode(path: Path, channel: ChannelInfo, message: Message) -> Any:
    """The message's JSON, checked against loomlab's schema of its channel
    (:mod:`trials.recording.validate`)."""
    if channel.message_encoding != "json":
        bag = (" (a ROS 2 bag, not a loomlab recording: loomlab info and loomlab replay --bag "
               "read it)" if channel.message_encoding == "cdr" else "")
        raise RecordingError(f"{path}: channel {channel.topic} has message encoding "
                             f"{channel.message_encoding!r}; loomlab reads only 'json'{bag}")
    try:
        data = json.loads(message.data, parse_int=_parse_int)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError, _IntegerTooLong) as exc:
        raise RecordingError(f"{path}: message on {channel.topic} at log time "
                             f"{message.log_time} ns is not valid JSON ({exc})") from None
    try:
        problem = message_problem(channel.schema, data)
    except RecursionError:
        problem = "nested too deeply"
    if problem is not None:
        raise RecordingError(f"{path}: message on {channel.topic} at log time "
                             f"{message.log_time} ns is not a valid {channel.schema}: {problem}")
    return data


class _Scan:
    """Sequential walk over the records of a file, tracking channels and the read offset."""

    def __init__(self, path: Path, limit: int | None, on_corrupt: str) -> None:
        self.path = path
        self.size = path.stat().st_size
        self.limit = self.size if limit is None else limit
        self.on_corrupt = on_corrupt
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.header: Header | None = None
        self.complete = False
        self.truncated = False
        self.problem = ""
        self.chunks = 0
        self.compression: set[str] = set()
        self.offset = 0  # end of the last complete record

    def _corrupt(self, what: str) -> None:
        self.problem = what
        if self.on_corrupt == "raise":
            raise RecordingError(f"{self.path}: corrupted recording: {what}")
        log.warning("%s: corrupted recording: %s; reading stops there", self.path, what)

    def _channel(self, record: Channel) -> None:
        if record.id in self.channels:
            return
        schema = self.schemas.get(record.schema_id)
        self.channels[record.id] = ChannelInfo(
            id=record.id, topic=record.topic, schema="" if schema is None else schema.name,
            schema_encoding="" if schema is None else schema.encoding,
            message_encoding=record.message_encoding,
            schema_data=b"" if schema is None else bytes(schema.data))

    def _inner(self, record: Any) -> Iterator[tuple[ChannelInfo, Message]]:
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self._channel(record)
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                self._corrupt(f"message for unknown channel id {record.channel_id} near byte "
                              f"{self.offset}")
                return
            yield channel, record

    def records(self) -> Iterator[tuple[ChannelInfo, Message]]:
        if self.size < len(MAGIC):
            raise RecordingError(f"{self.path}: not an MCAP file: only {self.size} bytes "
                                 "(an MCAP file starts with 8 magic bytes)")
        with open(self.path, "rb") as raw:
            fh = _BoundedFile(raw, self.size)
            reader = StreamReader(fh, emit_chunks=True,  # type: ignore[arg-type]
                                  record_size_limit=self.size)
            it = reader.records
            while True:
                try:
                    record = next(it)
                except StopIteration:
                    return
                except InvalidMagic:
                    if self.offset == 0:
                        raise RecordingError(f"{self.path}: not an MCAP file (bad magic bytes "
                                             "at the start)") from None
                    self._corrupt("bad magic bytes after the footer")
                    return
                except (EndOfFile, struct.error):
                    if self.complete:
                        self.truncated = True
                        self.problem = "the closing magic bytes after the footer are missing"
                        return
                    self.truncated = True
                    if self.size > self.offset:
                        where = (f"file ends inside a record at byte {self.size} (the last "
                                 f"complete record ends at byte {self.offset})")
                    else:
                        where = f"file ends at byte {self.size} without an index and footer"
                    self.problem = f"{where}: the recorder did not close the file"
                    return
                except RecordLengthLimitExceeded as exc:
                    self._corrupt(f"record after byte {self.offset} claims a length beyond "
                                  f"the file ({exc})")
                    return
                except (McapError, UnicodeDecodeError, ValueError) as exc:
                    self._corrupt(f"unreadable record after byte {self.offset} ({exc})")
                    return
                self.offset = fh.tell()
                if self.offset > self.limit:
                    return
                if isinstance(record, Header):
                    self.header = record
                elif isinstance(record, Chunk):
                    if record.uncompressed_size > MAX_CHUNK_BYTES:
                        self._corrupt(f"chunk ending at byte {self.offset} claims "
                                      f"{record.uncompressed_size} bytes uncompressed (at most "
                                      f"{MAX_CHUNK_BYTES})")
                        return
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except CRCValidationError:
                        self._corrupt(f"chunk ending at byte {self.offset} fails its CRC check")
                        return
                    except Exception as exc:  # noqa: BLE001 - zstd/lz4/struct errors vary
                        self._corrupt(f"chunk ending at byte {self.offset} cannot be "
                                      f"decompressed or parsed ({type(exc).__name__}: {exc})")
                        return
                    self.chunks += 1
                    self.compression.add(record.compression or "none")
                    for r in inner:
                        yield from self._inner(r)
                elif isinstance(record, DataEnd):
                    pass
                elif isinstance(record, Footer):
                    self.complete = True
                else:
                    yield from self._inner(record)


def _iter_messages(path: Path, limit: int | None, on_corrupt: str
                   ) -> Iterator[tuple[ChannelInfo, Message]]:
    yield from _Scan(path, limit, on_corrupt).records()


def open_recording(path: str | os.PathLike, *, on_corrupt: str = "raise") -> Recording:
    """Scan ``path`` and return what it holds (see the module docstring).

    Args:
        path: an ``.mcap`` file.
        on_corrupt: ``"raise"`` (default) raises :class:`RecordingError` on damage;
            ``"stop"`` keeps the messages before it and records the damage in ``problem``.

    Raises:
        FileNotFoundError: no such file.
        RecordingError: not MCAP, damaged (with ``on_corrupt="raise"``), or no complete chunk.
    """
    if on_corrupt not in ("raise", "stop"):
        raise ValueError(f"on_corrupt must be 'raise' or 'stop', got {on_corrupt!r}")
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such recording: {p}")
    if p.is_dir() or p.suffix.lower() in (".bag", ".db3"):
        from trials.recording.rosbag_read import is_ros_bag

        if is_ros_bag(p):
            raise RecordingError(f"{p}: a ROS bag, not a loomlab recording (loomlab info and "
                                 f"loomlab replay --bag read it)")
    if p.is_dir():
        raise RecordingError(f"{p}: is a directory, not an MCAP file")
    scan = _Scan(p, None, on_corrupt)
    rec = Recording(path=p, on_corrupt=on_corrupt)
    for channel, message in scan.records():
        channel.count += 1
        ns = message.log_time
        channel.first_ns = ns if channel.first_ns is None else min(channel.first_ns, ns)
        channel.last_ns = ns if channel.last_ns is None else max(channel.last_ns, ns)
        rec.start_ns = ns if rec.start_ns is None else min(rec.start_ns, ns)
        rec.end_ns = ns if rec.end_ns is None else max(rec.end_ns, ns)
        if channel.topic == "/trial/meta" and rec.meta is None:
            rec.meta = _decode(p, channel, message)
        elif channel.topic == "/trial/summary":
            rec.summary = _decode(p, channel, message)
    if scan.header is None:
        raise RecordingError(f"{p}: truncated before the MCAP header: no data")
    rec.library, rec.profile = scan.header.library, scan.header.profile
    rec.channels = {c.topic: c for c in scan.channels.values()}
    rec.chunks, rec.compression = scan.chunks, scan.compression
    rec.complete, rec.truncated, rec.problem = scan.complete, scan.truncated, scan.problem
    rec.bytes_read = scan.offset
    if rec.message_count == 0:
        raise RecordingError(f"{p}: holds no complete chunk of messages"
                             + (f" ({rec.problem})" if rec.problem else ""))
    if rec.truncated:
        log.warning("%s: %s; %d complete chunks read", p, rec.problem, rec.chunks)
    return rec
