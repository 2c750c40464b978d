"""Reading MCAP files, every one of them untrusted: CRCs checked, sizes bounded.

:func:`read_mcap` reads a complete file (what every command reads); :func:`read_metadata`
one metadata record through the summary's index, without the data section (a derived file's
provenance, when only its up-to-dateness is asked); :func:`stream_records` reads what a
killed or damaged file still holds (``demoreel recover``). Every way a file can be broken is
one ``InputError`` naming the file and the byte.
"""

from __future__ import annotations

import contextlib
import io
import mmap
import struct
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Message, Metadata, MetadataIndex, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from demoreel.schemas.errors import InputError, not_a_file, untrusted_json

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class ChannelData:
    """Raw messages of one channel, in log-time order."""

    topic: str
    typename: str
    definition: str
    log_time_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    payloads: list[bytes] = field(default_factory=list)
    message_encoding: str = "cdr"
    schema_encoding: str = "ros2msg"


@dataclass
class McapContents:
    """Everything demoreel reads of one file."""

    path: Path
    channels: dict[str, ChannelData]
    metadata: dict[str, dict[str, str]]

    def json_metadata(self, name: str, key: str, default: Any = None) -> Any:
        """A metadata value that holds JSON, decoded; ``ValueError`` when it is not JSON."""
        raw = self.metadata.get(name, {}).get(key)
        return default if raw is None else untrusted_json(raw)


def check_magic(path: Path) -> None:
    """Raise ``InputError`` unless ``path`` is a regular file that starts like an MCAP file."""
    what = not_a_file(path)
    if what is not None:
        raise InputError(path, "", f"{what}, not an MCAP file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "", "is a directory, not an MCAP file") from None
    except PermissionError:
        raise InputError(path, "", "cannot be read (permission denied)") from None
    if not head:
        raise InputError(path, "byte 0", "empty file")
    if head != MAGIC[: len(head)] or len(head) < len(MAGIC):
        raise InputError(path, "byte 0", "not an MCAP file (bad magic)")


def recover_hint(path: str | Path) -> str:
    """The command that makes a complete take of a cut file, as a hint a user can run:
    ``TAKE.mcap.part`` back to ``TAKE.mcap``, anything else to ``NAME.recovered.mcap``."""
    path = Path(path)
    if path.name.endswith(".mcap.part"):
        out = path.with_name(path.name.removesuffix(".part"))
    else:
        out = path.with_name(path.name.removesuffix(".mcap") + ".recovered.mcap")
    return f"try `demoreel recover {path} -o {out}`"


_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, summary offset start, crc
_DATA_END_SIZE = 1 + 8 + 4  # opcode, length, data section crc
# A chunk inflates at most this much: a larger claimed size is a corrupt header, and trusting it
# would allocate whatever a flipped bit asks for.
_MAX_INFLATION = 1000
_MAX_CHUNK_BYTES = 1 << 30


def _corrupt(path: Path, offset: int, what: str) -> InputError:
    return InputError(path, f"byte {offset}", f"truncated or corrupt MCAP: {what}; {recover_hint(path)}")


def _check_crcs(path: Path, buf: bytes | mmap.mmap) -> int:
    """The file's framing and its summary and data-section CRCs (where the writer set them);
    returns where the data section ends (its data-end record).

    Every demoreel file carries both (``McapWriter``); files from other writers may set 0,
    which means "not computed" and is not checked. Chunk CRCs are checked as chunks are read.
    """
    n = len(buf)
    if n < 2 * len(MAGIC) + _FOOTER_SIZE + _DATA_END_SIZE or buf[-len(MAGIC) :] != MAGIC:
        raise _corrupt(path, n, "it ends without a footer (its writer did not finish)")
    footer = n - len(MAGIC) - _FOOTER_SIZE
    if buf[footer] != Opcode.FOOTER:
        raise _corrupt(path, footer, "no footer record before the closing magic")
    summary_start, summary_offset_start, summary_crc = struct.unpack_from("<QQI", buf, footer + 9)
    if summary_start and not len(MAGIC) < summary_start <= footer:
        raise _corrupt(path, footer, f"the footer's summary offset {summary_start} lies outside the file")
    if summary_offset_start and not summary_start <= summary_offset_start <= footer:
        raise _corrupt(path, footer, "the footer's summary-offset section lies outside the summary")
    # the summary CRC covers the summary section and the footer up to the CRC itself
    if summary_crc and zlib.crc32(buf[summary_start or footer : footer + 1 + 8 + 8 + 8]) != summary_crc:
        raise _corrupt(path, summary_start or footer, "the summary section fails its CRC")
    data_end = (summary_start or footer) - _DATA_END_SIZE
    if data_end < len(MAGIC) or buf[data_end] != Opcode.DATA_END:
        raise _corrupt(path, max(data_end, 0), "no data-end record where the summary says the data section ends")
    (data_crc,) = struct.unpack_from("<I", buf, data_end + 9)
    if data_crc and zlib.crc32(memoryview(buf)[:data_end]) != data_crc:  # a view: no copy of the file
        bad = _first_bad_chunk(buf, data_end)
        if bad is not None:
            raise _corrupt(path, bad, "the chunk here fails its CRC")
        raise _corrupt(path, data_end, "the data section fails its CRC (a record outside the chunks is damaged)")
    return data_end


def _first_bad_chunk(buf: bytes | mmap.mmap, data_end: int) -> int | None:
    """Offset of the first top-level record before ``data_end`` that is damaged: a length that
    runs past the data section, or a chunk whose contents fail their CRC."""
    pos = len(MAGIC)
    while pos < data_end:
        opcode = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        if pos + 9 + length > data_end:
            return pos
        if opcode == Opcode.CHUNK:
            try:
                _chunk_records(Chunk.read(ReadDataStream(io.BytesIO(buf[pos + 9 : pos + 9 + length]))))
            except Exception:  # any failure to decode the chunk: it is the damaged one
                return pos
        pos += 9 + length
    return None


def _chunk_records(chunk: Chunk) -> list:
    """The records of one chunk, its CRC checked and its claimed size bounded first."""
    if chunk.uncompressed_size > min(_MAX_CHUNK_BYTES, _MAX_INFLATION * max(len(chunk.data), 1)):
        raise McapError(f"chunk claims {chunk.uncompressed_size} bytes uncompressed")
    return breakup_chunk(chunk, validate_crc=True)


def _zstd(data: bytes, size: int) -> bytes:
    import zstandard

    return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)


def _lz4(data: bytes, size: int) -> bytes:
    import lz4.frame

    return lz4.frame.decompress(data)


_DECOMPRESS = {"": lambda data, size: data, "zstd": _zstd, "lz4": _lz4}
_MSG_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log and publish time
_U64 = struct.Struct("<Q")


def _chunk_messages(buf: bytes | mmap.mmap, at: int, ids: set[int], by_id: dict, times: dict) -> None:
    """Every message of channels ``ids`` in the chunk record at byte ``at`` of ``buf``: its
    claimed size bounded, its CRC checked, its records parsed with ``struct`` straight from
    the decompressed bytes (about 5x faster than the mcap package's record objects, which is
    what dominates reading a take)."""
    if not len(MAGIC) <= at < len(buf) - 9 or buf[at] != Opcode.CHUNK:
        raise McapError(f"no chunk record at byte {at}")
    body = memoryview(buf)[at + 9 : at + 9 + _U64.unpack_from(buf, at + 1)[0]]
    # message start and end time, uncompressed size and crc, then the compression's name
    size, crc = _U64.unpack_from(body, 16)[0], struct.unpack_from("<I", body, 24)[0]
    name_len = struct.unpack_from("<I", body, 28)[0]
    compression = bytes(body[32 : 32 + name_len]).decode()
    records_len = _U64.unpack_from(body, 32 + name_len)[0]
    data = bytes(body[40 + name_len : 40 + name_len + records_len])
    if compression not in _DECOMPRESS:
        raise McapError(f"chunk compression {compression!r} is not one demoreel reads")
    if size > min(_MAX_CHUNK_BYTES, _MAX_INFLATION * max(len(data), 1)):
        raise McapError(f"chunk claims {size} bytes uncompressed")
    records = _DECOMPRESS[compression](data, size)
    if len(records) != size or (crc and zlib.crc32(records) != crc):
        raise McapError(f"the chunk at byte {at} fails its CRC")
    if _records_messages(records, 0, len(records), ids, by_id, times) != len(records):
        raise McapError(f"the chunk at byte {at} ends inside a record")


def _records_messages(
    records: bytes | mmap.mmap, start: int, end: int, ids: set[int], by_id: dict, times: dict, top_level: bool = False
) -> int:
    """Every message of channels ``ids`` among the records from ``start`` to ``end`` of
    ``records`` (a chunk's, or with ``top_level`` a file's data section, whose chunks are read
    with :func:`_chunk_messages`); returns where the last record ends."""
    # the loop runs once per message of every take read: its lookups are bound to locals
    o, message, chunk = start, int(Opcode.MESSAGE), int(Opcode.CHUNK)
    length_at, head_at = _U64.unpack_from, _MSG_HEAD.unpack_from
    while o < end:
        length = length_at(records, o + 1)[0]
        op = records[o]
        if op == message:
            cid, _, log_time, _ = head_at(records, o + 9)
            if cid in ids:
                by_id[cid].payloads.append(records[o + 31 : o + 9 + length])
                times[cid].append(log_time)
            elif cid not in by_id:
                raise McapError(f"a message on channel {cid}, which the summary lacks")
        elif op == chunk and top_level:
            _chunk_messages(records, o, ids, by_id, times)
        o += 9 + length
    return o


def read_mcap(path: str | Path, topics: Iterable[str] | None = None) -> McapContents:
    """Read a complete MCAP file: every message of ``topics`` (all if None) and all metadata.

    Every read checks the file: its framing, the summary and data-section CRCs and the CRC of
    every chunk read. A truncated or corrupt file is an ``InputError`` naming the byte where
    it goes wrong and pointing to ``demoreel recover``. The file is mapped, not read into
    memory: what a read costs is the chunks it decompresses, whatever the file's size.
    """
    path = Path(path)
    check_magic(path)
    wanted = None if topics is None else set(topics)
    try:
        with open(path, "rb") as f:
            buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
            try:
                return _read_mapped(path, f, buf, wanted)
            finally:
                with contextlib.suppress(BufferError):  # a view a traceback still holds: freed with it
                    buf.close()
    except OSError as err:
        raise InputError(path, "", f"cannot be read ({err.strerror or err})") from None


def _read_mapped(path: Path, f: BinaryIO, buf: mmap.mmap, wanted: set[str] | None) -> McapContents:
    """:func:`read_mcap` of the open file ``f`` mapped as ``buf``."""
    data_end = _check_crcs(path, buf)
    where = len(buf)
    try:
        # make_reader's choice for a seekable stream, on the open file (the map is only for
        # the CRCs); a corrupt length cannot ask for more than the file
        reader = SeekingReader(f, record_size_limit=len(buf))
        summary = reader.get_summary()
        if summary is None:
            raise McapError("no summary section")
        channels: dict[str, ChannelData] = {}
        by_id: dict[int, ChannelData] = {}
        for cid, ch in summary.channels.items():
            sc = summary.schemas.get(ch.schema_id)
            cd = ChannelData(
                ch.topic,
                sc.name if sc else "",
                sc.data.decode() if sc else "",
                message_encoding=ch.message_encoding,
                schema_encoding=sc.encoding if sc else "",
            )
            channels[ch.topic] = by_id[cid] = cd
        times: dict[int, list[int]] = defaultdict(list)
        ids = {cid for cid, cd in by_id.items() if wanted is None or cd.topic in wanted}
        if ids and not summary.chunk_indexes:  # an unindexed file: its data section in order, chunks checked
            where = len(MAGIC)
            if _records_messages(buf, where, data_end, ids, by_id, times, top_level=True) != data_end:
                raise McapError("a record runs past the data section")
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset) if ids else ():
            if index.message_index_offsets and not ids & set(index.message_index_offsets):
                continue
            where = index.chunk_start_offset
            _chunk_messages(buf, where, ids, by_id, times)
        where = len(buf)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except InputError:
        raise
    except Exception as err:  # mcap and zstd raise many types for broken files
        what = str(err) if isinstance(err, McapError) else err.__class__.__name__
        raise _corrupt(path, where, what) from None
    for cid, cd in by_id.items():
        t = np.asarray(times.get(cid, []), np.int64)
        if len(t) > 1 and np.any(np.diff(t) < 0):  # chunks can overlap: restore log-time order
            order = np.argsort(t, kind="stable")
            t, cd.payloads = t[order], [cd.payloads[i] for i in order]
        cd.log_time_ns = t
    return McapContents(path, channels, metadata)


def read_metadata(path: str | Path, name: str) -> dict[str, str] | None:
    """The metadata record ``name`` of a complete MCAP file (None when it has none), read
    through the summary's metadata index: the footer, the summary section (its CRC checked)
    and that one record, not the data section. A derived file's provenance costs a few
    kilobytes of reading instead of the whole file.

    What is read is checked as :func:`read_mcap` checks it (framing, the summary CRC, every
    offset and length within the file); the data section's CRC is left to a full read. A
    file whose summary has no metadata index (other writers may leave it out) is read whole.
    """
    path = Path(path)
    check_magic(path)
    where = 0
    try:
        with open(path, "rb") as f:
            size = f.seek(0, io.SEEK_END)
            if size < 2 * len(MAGIC) + _FOOTER_SIZE + _DATA_END_SIZE:
                raise _corrupt(path, size, "it ends without a footer (its writer did not finish)")
            footer = where = size - len(MAGIC) - _FOOTER_SIZE
            f.seek(footer)
            tail = f.read(_FOOTER_SIZE + len(MAGIC))
            if tail[-len(MAGIC) :] != MAGIC:
                raise _corrupt(path, size, "it ends without a footer (its writer did not finish)")
            if tail[0] != Opcode.FOOTER:
                raise _corrupt(path, footer, "no footer record before the closing magic")
            summary_start, _, summary_crc = struct.unpack_from("<QQI", tail, 9)
            if not summary_start:
                return read_mcap(path, topics=[]).metadata.get(name)
            if not len(MAGIC) + _DATA_END_SIZE <= summary_start <= footer:
                raise _corrupt(path, footer, f"the footer's summary offset {summary_start} lies outside the file")
            f.seek(summary_start)
            summary = f.read(footer - summary_start)
            if summary_crc and zlib.crc32(summary + tail[: 1 + 8 + 8 + 8]) != summary_crc:
                raise _corrupt(path, summary_start, "the summary section fails its CRC")
            index, indexed, pos = None, False, 0
            while pos < len(summary):
                where = summary_start + pos
                if pos + 9 > len(summary):
                    raise _corrupt(path, where, "a summary record runs past the summary section")
                opcode, (length,) = summary[pos], struct.unpack_from("<Q", summary, pos + 1)
                if pos + 9 + length > len(summary):
                    raise _corrupt(path, where, "a summary record runs past the summary section")
                if opcode == Opcode.METADATA_INDEX:
                    indexed = True
                    entry = MetadataIndex.read(ReadDataStream(io.BytesIO(summary[pos + 9 : pos + 9 + length])))
                    index = entry if entry.name == name else index
                pos += 9 + length
            if not indexed:
                return read_mcap(path, topics=[]).metadata.get(name)
            if index is None:
                return None
            where = index.offset
            data_end = summary_start - _DATA_END_SIZE
            if not (len(MAGIC) <= index.offset and index.length >= 9 and index.offset + index.length <= data_end):
                raise _corrupt(path, footer, "the metadata index points outside the data section")
            f.seek(index.offset)
            record = f.read(index.length)
            if record[0] != Opcode.METADATA or struct.unpack_from("<Q", record, 1)[0] != index.length - 9:
                raise _corrupt(path, index.offset, "the metadata index points at no metadata record")
            meta = Metadata.read(ReadDataStream(io.BytesIO(record[9:])))
            if meta.name != name:
                raise _corrupt(path, index.offset, "the metadata index names another record")
            return dict(meta.metadata)
    except InputError:
        raise
    except OSError as err:
        raise InputError(path, "", f"cannot be read ({err.strerror or err})") from None
    except Exception as err:  # mcap's record readers raise many types for broken bytes
        what = str(err) if isinstance(err, McapError) else err.__class__.__name__
        raise _corrupt(path, where, what) from None


@dataclass
class StreamedRecords:
    """What a streaming read of a possibly truncated or damaged file recovered.

    Attributes
    ----------
    schemas, channels, messages, metadata : every complete record whose CRC holds, file order,
        and the messages salvaged from damaged or cut chunks (:attr:`salvaged`)
    error : why the stream stopped early, None when it reached the end
    valid_bytes : where the last complete record read ends: the rest was cut off
    bad_chunks : offsets of chunks that failed their CRC or did not decode
    salvaged : per chunk kept in part (its offset), the messages kept from it: those that
        still decompress, parse and fit the file's channels and the chunk's times. The chunk
        a cut runs through gives its complete records (exact: a cut damages nothing before
        it); a complete chunk failing its CRC only when asked (its bytes cannot be vouched
        for: a flipped bit in compressed data changes values that still parse)
    cut_chunk : the offset of the chunk the cut runs through, None when none does
    data_crc_ok : whether the data section's CRC held (None: the file has none, or no end)
    """

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    metadata: list[Metadata]
    error: str | None
    valid_bytes: int = 0
    bad_chunks: list[int] = field(default_factory=list)
    salvaged: dict[int, int] = field(default_factory=dict)
    cut_chunk: int | None = None
    data_crc_ok: bool | None = None

    @property
    def complete(self) -> bool:
        """The whole file read back intact."""
        return self.error is None and not self.bad_chunks and self.data_crc_ok is not False

    def _take(self, records: Iterable) -> None:
        for r in records:
            if isinstance(r, Schema):
                self.schemas[r.id] = r
            elif isinstance(r, Channel):
                self.channels[r.id] = r
            elif isinstance(r, Message):
                self.messages.append(r)
            elif isinstance(r, Metadata):
                self.metadata.append(r)


def stream_records(path: str | Path, *, keep_damaged: bool = False) -> StreamedRecords:
    """Read every complete record of ``path`` in file order, stopping quietly at a broken tail:
    the chunk the cut runs through gives what still decompresses and parses
    (:func:`salvage_chunk`); a chunk whose CRC fails is dropped and counted, or with
    ``keep_damaged`` salvaged like it."""
    path = Path(path)
    check_magic(path)
    out = StreamedRecords({}, {}, [], [], None)
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=True, record_size_limit=_size(path)).records:
                start, out.valid_bytes = out.valid_bytes or len(MAGIC), f.tell()
                if isinstance(record, Chunk):
                    try:
                        records = _chunk_records(record)
                    except Exception:
                        out.bad_chunks.append(start)
                        if keep_damaged:
                            _salvaged(out, start, record.compression, record.data, record)
                        continue
                else:
                    records = [record]
                out._take(records)
                if isinstance(record, DataEnd) and record.data_section_crc:
                    out.data_crc_ok = _data_crc_holds(path, start, record.data_section_crc)
        except Exception as err:  # the tail of a killed writer: keep what was complete
            out.error = f"{err.__class__.__name__}: {err}"
            _salvage_cut(out, f, out.valid_bytes or len(MAGIC))
    return out


_CHUNK_HEAD = struct.Struct("<QQQI")  # message start and end time, uncompressed size and crc


def _salvage_cut(out: StreamedRecords, f: BinaryIO, at: int) -> None:
    """The messages of the chunk a cut runs through, at byte ``at`` of the open file ``f``: its
    compressed prefix decompresses to exact records (a cut damages nothing before it)."""
    f.seek(at)
    head = f.read(9 + _CHUNK_HEAD.size + 4)
    if len(head) < 9 + _CHUNK_HEAD.size + 4 or head[0] != Opcode.CHUNK:
        return
    start_ns, end_ns, size, _ = _CHUNK_HEAD.unpack_from(head, 9)
    (name_len,) = struct.unpack_from("<I", head, 9 + _CHUNK_HEAD.size)
    if name_len > 64:
        return
    name = f.read(name_len).decode("utf-8", "replace")
    if len(f.read(8)) < 8:  # the records' length: what follows is the cut-off data
        return
    data = f.read(_MAX_CHUNK_BYTES)
    bounds = Chunk(
        compression=name,
        data=data,
        message_end_time=end_ns,
        message_start_time=start_ns,
        uncompressed_crc=0,
        uncompressed_size=size,
    )
    out.bad_chunks.append(at)
    out.cut_chunk = at
    _salvaged(out, at, name, data, bounds)


def _salvaged(out: StreamedRecords, at: int, compression: str, data: bytes, chunk: Chunk) -> None:
    """Add what :func:`salvage_chunk` keeps of the chunk at byte ``at`` to ``out``."""
    records = salvage_chunk(compression, data, chunk, out.channels)
    kept = [r for r in records if isinstance(r, Message)]
    if kept:
        out.salvaged[at] = len(kept)
    out._take(records)


def salvage_chunk(compression: str, data: bytes, chunk: Chunk, channels: dict[int, Channel]) -> list:
    """The records of a damaged or cut chunk's ``data`` that still decompress and parse, in
    order, up to the first that does not: schemas, channels, and messages on a channel known
    (from before or from the chunk) whose log time lies within the chunk's and follows the
    one before it. Bounded like every chunk (:data:`_MAX_INFLATION`)."""
    limit = min(_MAX_CHUNK_BYTES, _MAX_INFLATION * max(len(data), 1), max(chunk.uncompressed_size, 0))
    raw = _decompress_prefix(compression, data, limit)
    known = set(channels)
    records: list = []
    pos, last_time = 0, chunk.message_start_time
    while pos + 9 <= len(raw):
        opcode, (length,) = raw[pos], _U64.unpack_from(raw, pos + 1)
        if pos + 9 + length > len(raw):
            break
        stream = ReadDataStream(io.BytesIO(raw[pos + 9 : pos + 9 + length]))
        try:
            record: Schema | Channel | Message
            if opcode == Opcode.SCHEMA:
                record = Schema.read(stream)
            elif opcode == Opcode.CHANNEL:
                record = channel = Channel.read(stream)
                known.add(channel.id)
            elif opcode == Opcode.MESSAGE:
                record = message = Message.read(stream, length)
                if message.channel_id not in known or not last_time <= message.log_time <= chunk.message_end_time:
                    break
                last_time = message.log_time
            else:
                break  # nothing else lives in a chunk: the bytes are no longer records
        except Exception:
            break
        records.append(record)
        pos += 9 + length
    return records


def _decompress_prefix(compression: str, data: bytes, limit: int) -> bytes:
    """As much of ``data`` as decompresses, at most ``limit`` bytes: all of a cut stream's
    complete blocks, a damaged stream's up to where its decoder gives up."""
    if compression == "":
        return bytes(data[:limit])
    parts: list[bytes] = []
    got = 0
    try:
        if compression == "zstd":
            import zstandard

            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data))
            while got < limit:
                part = reader.read(min(1 << 16, limit - got))
                if not part:
                    break
                parts.append(part)
                got += len(part)
        elif compression == "lz4":
            import lz4.frame

            parts.append(lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=limit))
    except Exception:  # the decoder gave up: what came before is kept
        pass
    return b"".join(parts)[:limit]


def _data_crc_holds(path: Path, data_end: int, crc: int) -> bool:
    h, left = 0, data_end
    with open(path, "rb") as f:
        while left > 0:
            block = f.read(min(left, 1 << 20))
            if not block:
                return False
            h, left = zlib.crc32(block, h), left - len(block)
    return h == crc


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def iter_topics(contents: McapContents) -> Iterator[tuple[str, ChannelData]]:
    yield from sorted(contents.channels.items())
