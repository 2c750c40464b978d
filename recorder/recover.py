"""Recover a take whose writer died: keep every complete record, write a proper file.

A killed ``demoreel record`` leaves ``TAKE.mcap.part``: a valid start, chunks flushed at least
every half second, then a torn tail. A streaming read keeps every complete chunk, and of the
chunk the cut runs through (or a chunk whose CRC fails) every message that still
decompresses and parses; the schemas (with their own definition texts), channels, messages
(log and publish times unchanged) and metadata are rewritten into a complete file with a
summary, so every reader opens it. A source that was not whole gets a ``recovered`` metadata
record in the new file saying what was kept and what was not.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import TAKE, check_output, part_path_for
from demoreel.schemas.reader import check_magic, stream_records
from demoreel.schemas.take import TAKE_CHUNK_SIZE
from demoreel.schemas.writer import McapWriter

RECOVERED = "recovered"  # the metadata record a recovered take of a damaged source gets


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` found and wrote.

    Attributes
    ----------
    source : the file read (the ``.part`` when only that existed)
    out : the file written
    note : how the source was chosen, empty when it was the path given
    messages : messages written, per topic in ``per_topic``
    metadata : metadata records written
    size : bytes in the source
    valid_bytes : where its last complete record ends
    cut : why the read stopped early, None when the read reached the end of the file
    bad_chunks : byte offsets of chunks that failed their CRC or that the cut runs through
    salvaged : per such chunk, the messages of it kept (they still decompress and parse): the
        cut one's always, those of a chunk failing its CRC with ``keep_damaged``
    cut_chunk : the chunk the cut runs through, None if none
    data_crc_ok : whether the source's data-section CRC held (None: it has none, or no end)
    first_log_ns, last_log_ns : log-time span of the recovered messages (None if none)
    """

    source: Path
    out: Path
    note: str
    messages: int
    per_topic: dict[str, int]
    metadata: int
    size: int
    valid_bytes: int
    cut: str | None
    bad_chunks: tuple[int, ...]
    salvaged: dict[int, int]
    cut_chunk: int | None
    data_crc_ok: bool | None
    first_log_ns: int | None
    last_log_ns: int | None

    @property
    def complete(self) -> bool:
        """The source read back whole and intact: nothing was cut, dropped or failed a CRC."""
        return self.cut is None and not self.bad_chunks and self.data_crc_ok is not False

    def summary(self) -> str:
        topics = ", ".join(f"{t} {n}" for t, n in sorted(self.per_topic.items())) or "none"
        if self.complete:
            where = f"{self.source} was complete ({self.size} bytes)"
        elif self.cut is not None:
            where = (
                f"{self.source} was cut at byte {self.size}; the last complete record ends "
                f"at byte {self.valid_bytes}, {self.size - self.valid_bytes} bytes after it are cut or damaged"
            )
        else:
            where = f"{self.source} is damaged ({self.size} bytes)"
        if self.cut_chunk is not None:
            where += f"; {self.salvaged.get(self.cut_chunk, 0)} messages of the chunk it cuts are kept (byte {self.cut_chunk})"
        failed = [b for b in self.bad_chunks if b != self.cut_chunk]
        if failed:
            at = ", ".join(f"byte {b}" for b in failed[:5]) + (" ..." if len(failed) > 5 else "")
            where += f"; {len(failed)} chunk(s) failed their CRC ({at})"
            if self.unverified:
                where += f": {self.unverified} of their messages still decompress and parse and are kept, unverified"
            else:
                where += " and were dropped (--keep-damaged keeps what of them still parses, unverified)"
        if self.data_crc_ok is False and not self.bad_chunks:
            where += "; its data section fails its CRC though every chunk holds (a metadata record may be damaged)"
        span = ""
        if self.first_log_ns is not None and self.last_log_ns is not None:  # both or neither
            span = f" spanning {(self.last_log_ns - self.first_log_ns) / 1e9:.2f} s"
        lead = f"{self.note}; " if self.note else ""
        return (
            f"{lead}{where}. Recovered {self.messages} messages ({topics}){span} and "
            f"{self.metadata} metadata records into {self.out}"
        )

    @property
    def unverified(self) -> int:
        """Messages kept from complete chunks whose CRC fails (``keep_damaged``): nothing
        vouches for their bytes (a cut chunk's prefix is exact)."""
        return sum(n for b, n in self.salvaged.items() if b != self.cut_chunk)

    def record(self) -> dict[str, str]:
        """The ``recovered`` metadata record of the new take (its source was not whole)."""
        return {
            "source": self.source.name,
            "source_bytes": str(self.size),
            "valid_bytes": str(self.valid_bytes),
            "cut": self.cut or "",
            "bad_chunks": ",".join(map(str, self.bad_chunks)),
            "salvaged_messages": str(sum(self.salvaged.values())),
            "unverified_messages": str(self.unverified),
        }


def resolve_source(path: str | Path) -> tuple[Path, str]:
    """The file to read for ``path``: itself, or ``path + ".part"`` when only that exists."""
    path = Path(path)
    if path.exists():
        return path, ""
    part = part_path_for(path)
    if part.exists():
        return part, f"{path} does not exist, using {part}"
    raise InputError(path, "", f"no such file (nor {part.name})")


def recover(path: str | Path, out: str | Path, *, keep_damaged: bool = False) -> Recovery:
    """Rewrite the complete records of ``path`` (a take or its ``.part``) into ``out``, and
    the messages of the chunk a cut runs through that still decompress and parse; with
    ``keep_damaged`` those of chunks failing their CRC too (unverified).

    Raises
    ------
    InputError : not an MCAP file, nothing complete in it, or ``out`` exists
    """
    source, note = resolve_source(path)
    out = check_output(out, TAKE, inputs=[source])
    check_magic(source)
    rec = stream_records(source, keep_damaged=keep_damaged)
    size = source.stat().st_size
    channels = {}
    for ch in rec.channels.values():
        schema = rec.schemas.get(ch.schema_id)
        if schema is None or schema.encoding != "ros2msg" or ch.message_encoding != "cdr":
            raise InputError(
                source, f"channel {ch.topic}", "not a ros2/cdr channel with a ros2msg schema: not a demoreel file"
            )
        try:
            channels[ch.id] = (ch.topic, schema.name, schema.data.decode())
        except UnicodeDecodeError:
            raise InputError(
                source, f"channel {ch.topic}", "its schema text is not UTF-8: not a demoreel file"
            ) from None
    kept = [m for m in rec.messages if m.channel_id in channels]
    if not kept and not rec.metadata:
        raise InputError(
            source, f"byte {rec.valid_bytes}", "nothing to recover: no complete chunk or metadata record before the cut"
        )
    per_topic: Counter = Counter()
    times = [m.log_time for m in kept]
    result = Recovery(
        source=source,
        out=out,
        note=note,
        messages=len(kept),
        per_topic={},
        metadata=len(rec.metadata),
        size=size,
        valid_bytes=rec.valid_bytes,
        cut=rec.error,
        bad_chunks=tuple(rec.bad_chunks),
        salvaged=dict(rec.salvaged),
        cut_chunk=rec.cut_chunk,
        data_crc_ok=rec.data_crc_ok,
        first_log_ns=min(times) if times else None,
        last_log_ns=max(times) if times else None,
    )
    with McapWriter(out, chunk_size=TAKE_CHUNK_SIZE) as w:
        for name, values in ((m.name, m.metadata) for m in rec.metadata if m.name != RECOVERED):
            w.add_metadata(name, dict(values))
        if not result.complete:
            w.add_metadata(RECOVERED, result.record())
        for topic, typename, definition in channels.values():
            w.add_channel(topic, typename, definition)
        for m in kept:
            topic = channels[m.channel_id][0]
            w.write(topic, m.data, m.log_time, m.publish_time)
            per_topic[topic] += 1
    return dataclasses.replace(result, per_topic=dict(per_topic))
