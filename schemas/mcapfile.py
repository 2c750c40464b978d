"""MCAP files as demoreel writes and reads them: profile ``ros2``, CDR messages, zstd chunks.

The writer is crash-safe: it writes to a temporary name, renames on a clean close, and flushes
the open chunk at least every ``flush_interval_s`` so a killed process loses at most that much.
The readers turn every way a file can be broken into one ``InputError`` naming file and byte.
"""

from __future__ import annotations

import json
import os
import struct
import time
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from demoreel import __version__
from demoreel.schemas import registry
from demoreel.schemas.errors import InputError

MAGIC = b"\x89MCAP0\r\n"
CHUNK_SIZE = 1 << 20


def temp_path_for(path: Path) -> Path:
    """Hidden sibling a batch output is written to before the rename."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


class McapWriter:
    """Write one ``ros2``-profile MCAP file.

    Parameters
    ----------
    path : final name; nothing appears there until :meth:`close` succeeds
    temp_path : where the bytes go meanwhile (default: a hidden sibling); a live recording uses
        a visible ``NAME.mcap.part`` so ``demoreel recover`` can find it after a crash
    flush_interval_s : the open chunk is closed and written at least this often

    Use as a context manager: an exception inside removes the temporary file.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        temp_path: str | Path | None = None,
        chunk_size: int = CHUNK_SIZE,
        flush_interval_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.temp_path = Path(temp_path) if temp_path else temp_path_for(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.temp_path, "wb")  # noqa: SIM115 (the writer owns it until close/abort)
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=f"demoreel {__version__}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = defaultdict(int)
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self.closed = False

    def add_channel(self, topic: str, typename: str, definition: str | None = None) -> int:
        """Register ``topic`` with message type ``typename`` (once) and return its id.

        ``definition`` overrides the registry's text (recovery copies a file's own schemas).
        """
        if topic in self._channels:
            return self._channels[topic]
        if typename not in self._schemas:
            text = registry.definition(typename) if definition is None else definition
            self._schemas[typename] = self._writer.register_schema(
                name=typename, encoding="ros2msg", data=text.encode()
            )
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=self._schemas[typename])
        self._channels[topic] = cid
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one CDR payload to a registered topic."""
        cid = self._channels[topic]
        seq = self._sequence[cid]
        self._sequence[cid] = seq + 1
        self._writer.add_message(
            channel_id=cid,
            log_time=int(log_time_ns),
            data=data,
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=seq,
        )
        self.tick()

    def write_many(self, topic: str, payloads: Sequence[bytes], log_time_ns: Iterable[int]) -> None:
        """Append payloads in order, one per log time."""
        self.write_interleaved([(topic, payloads, log_time_ns)])

    def write_interleaved(self, streams: Sequence[tuple[str, Sequence[bytes], Iterable[int]]]) -> None:
        """Append several topics' payloads merged by log time, so that a reader streaming the
        file meets the channels together. Equal times keep the order of ``streams``, then of
        the payloads within a stream; one stream is written in its own order."""
        times = [np.asarray(t, np.int64) for _, _, t in streams]
        for (_, payloads, _), t in zip(streams, times, strict=True):
            if len(payloads) != len(t):
                raise ValueError(f"{len(payloads)} payloads but {len(t)} log times")
        which = np.concatenate([np.full(len(t), k) for k, t in enumerate(times)])
        within = np.concatenate([np.arange(len(t)) for t in times])
        all_times = np.concatenate(times)
        order = np.lexsort((within, which, all_times)) if len(streams) > 1 else slice(None)
        for k, i, t in zip(*(a[order].tolist() for a in (which, within, all_times)), strict=True):
            topic, payloads, _ = streams[k]
            self.write(topic, payloads[i], t)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record; values must be strings (JSON-encode structured ones)."""
        self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})

    def tick(self) -> None:
        """Close the open chunk if the flush interval has passed (call it from idle loops too)."""
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval_s:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        self._writer.flush()
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> Path:
        """Finish the file (summary, index) and rename it to its final name."""
        if not self.closed:
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self.temp_path, self.path)
            self.closed = True
        return self.path

    def abort(self) -> None:
        """Drop the file: nothing is left under either name."""
        if not self.closed:
            self._file.close()
            self.temp_path.unlink(missing_ok=True)
            self.closed = True

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@dataclass
class ChannelData:
    """Raw messages of one channel, in log-time order."""

    topic: str
    typename: str
    definition: str
    log_time_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    payloads: list[bytes] = field(default_factory=list)


@dataclass
class McapContents:
    """Everything demoreel reads of one file."""

    path: Path
    channels: dict[str, ChannelData]
    metadata: dict[str, dict[str, str]]

    def json_metadata(self, name: str, key: str, default=None):
        """A metadata value that holds JSON, decoded."""
        raw = self.metadata.get(name, {}).get(key)
        return default if raw is None else json.loads(raw)


def check_magic(path: Path) -> None:
    """Raise ``InputError`` unless ``path`` exists and starts like an MCAP file."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "", "is a directory, not an MCAP file") from None
    if not head:
        raise InputError(path, "byte 0", "empty file")
    if head != MAGIC[: len(head)] or len(head) < len(MAGIC):
        raise InputError(path, "byte 0", "not an MCAP file (bad magic)")


def read_mcap(path: str | Path, topics: Iterable[str] | None = None) -> McapContents:
    """Read a complete MCAP file: every message of ``topics`` (all if None) and all metadata.

    A truncated or corrupt file is an ``InputError`` that points to ``demoreel recover``.
    """
    path = Path(path)
    check_magic(path)
    wanted = None if topics is None else set(topics)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary section")
            schemas = summary.schemas
            channels: dict[str, ChannelData] = {}
            by_id: dict[int, ChannelData] = {}
            for cid, ch in summary.channels.items():
                sc = schemas.get(ch.schema_id)
                cd = ChannelData(ch.topic, sc.name if sc else "", sc.data.decode() if sc else "")
                channels[ch.topic] = by_id[cid] = cd
            times: dict[int, list[int]] = defaultdict(list)
            ids = {cid for cid, cd in by_id.items() if wanted is None or cd.topic in wanted}
            if ids and summary.chunk_indexes and all(ci.compression in _DECOMPRESS for ci in summary.chunk_indexes):
                _read_chunks(f, summary.chunk_indexes, ids, by_id, times)
            elif ids:
                topic_filter = None if wanted is None else list(wanted)
                for _, channel, message in reader.iter_messages(topics=topic_filter, log_time_order=False):
                    by_id[channel.id].payloads.append(message.data)
                    times[channel.id].append(message.log_time)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except InputError:
        raise
    except Exception as err:  # mcap raises many types for broken files
        raise InputError(
            path, f"byte {_size(path)}", f"truncated or corrupt MCAP ({err.__class__.__name__}); try `demoreel recover`"
        ) from None
    for cid, cd in by_id.items():
        t = np.asarray(times.get(cid, []), np.int64)
        if len(t) > 1 and np.any(np.diff(t) < 0):  # chunks can overlap: restore log-time order
            order = np.argsort(t, kind="stable")
            t, cd.payloads = t[order], [cd.payloads[i] for i in order]
        cd.log_time_ns = t
    return McapContents(path, channels, metadata)


def _zstd(data: bytes, size: int) -> bytes:
    import zstandard

    return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)


def _lz4(data: bytes, size: int) -> bytes:
    import lz4.frame

    return lz4.frame.decompress(data)


_DECOMPRESS = {"": lambda data, size: data, "zstd": _zstd, "lz4": _lz4}
_CHUNK, _MESSAGE = 0x06, 0x05
_U64, _MSG_HEAD = struct.Struct("<Q"), struct.Struct("<HIQQ")  # channel, sequence, log and publish time


def _read_chunks(f, chunk_indexes, ids: set[int], by_id: dict, times: dict) -> None:
    """Every message of channels ``ids`` from the chunks the summary indexes, in file order:
    the records parsed with ``struct`` straight from each decompressed chunk, about 5x faster
    than the mcap package's record objects (what dominates reading a take)."""
    for ci in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
        if not ids & set(ci.message_index_offsets):
            continue
        f.seek(ci.chunk_start_offset)
        head = f.read(9)
        if len(head) < 9 or head[0] != _CHUNK:
            raise McapError(f"no chunk record at byte {ci.chunk_start_offset}")
        body = f.read(_U64.unpack_from(head, 1)[0])
        # message start and end time, uncompressed size and crc, then the compression's name
        size = _U64.unpack_from(body, 16)[0]
        name_len = struct.unpack_from("<I", body, 28)[0]
        at = 32 + name_len
        records_len = _U64.unpack_from(body, at)[0]
        data = body[at + 8 : at + 8 + records_len]
        buf = _DECOMPRESS[ci.compression](data, size)
        if len(buf) != size:
            raise McapError(f"chunk at byte {ci.chunk_start_offset} inflates to {len(buf)} bytes, not {size}")
        o, end = 0, len(buf)
        while o < end:
            op, length = buf[o], _U64.unpack_from(buf, o + 1)[0]
            if op == _MESSAGE:
                cid, _, log_time, _ = _MSG_HEAD.unpack_from(buf, o + 9)
                if cid in ids:
                    by_id[cid].payloads.append(buf[o + 31 : o + 9 + length])
                    times[cid].append(log_time)
            o += 9 + length
        if o != end:
            raise McapError(f"chunk at byte {ci.chunk_start_offset} ends inside a record")


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


@dataclass
class StreamedRecords:
    """What a streaming read of a possibly truncated file recovered."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    metadata: list[Metadata]
    error: str | None  # why the stream stopped early, None if the file was complete
    valid_bytes: int = 0  # where the last complete record ends: the rest was cut off


def stream_records(path: str | Path) -> StreamedRecords:
    """Read every complete record of ``path`` in file order, stopping quietly at a broken tail."""
    path = Path(path)
    check_magic(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    error = None
    valid = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                valid = f.tell()  # records inside a chunk come after the whole chunk is read
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except Exception as err:  # the tail of a killed writer: keep what was complete
            error = f"{err.__class__.__name__}: {err}"
    return StreamedRecords(schemas, channels, messages, metadata, error, valid)


def iter_topics(contents: McapContents) -> Iterator[tuple[str, ChannelData]]:
    yield from sorted(contents.channels.items())
