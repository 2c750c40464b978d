"""The fuzz suite's pieces: its profiles' sizes, hypothesis strategies for broken payloads and
JSON, MCAP files rewritten record by record, and every reader of untrusted files."""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as hs
from mcap.opcode import Opcode

from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import McapContents
from demoreel.schemas.take import read_take
from demoreel.schemas.writer import CHUNK_SIZE, McapWriter

# The hypothesis profile (tests/conftest.py): "ci" (fixed seeds) or "long" (random, 40x as many).
FUZZ_PROFILE = os.environ.get("DEMOREEL_FUZZ", "ci")


LONG_FACTOR = 40


def fuzz_settings(examples: int) -> settings:
    """A fuzz test's settings: ``examples`` cases in CI, ``LONG_FACTOR`` times as many in the
    long run (the rest comes from the loaded profile)."""
    return settings(max_examples=examples * (LONG_FACTOR if FUZZ_PROFILE == "long" else 1))


# Values a float field can be made to hold that a stage may not expect.
INTERESTING_FLOATS = [math.nan, math.inf, -math.inf, 1e300, -1e39, 0.0, -0.0, 5e-324, 1e9, 4.0, -3.5]


@hs.composite
def mutated(draw, payloads: list[bytes]) -> bytes:
    """A real payload with a few typed changes: a bit, a float64, a uint32 length or count, a
    cut, an extension; or random bytes."""
    if not payloads or draw(hs.integers(0, 9)) == 0:
        return draw(hs.binary(max_size=300))
    data = bytearray(draw(hs.sampled_from(payloads)))
    for _ in range(draw(hs.integers(0, 3))):
        kind = draw(hs.sampled_from(["bit", "f64", "u32", "cut", "grow"]))
        at = draw(hs.integers(0, max(len(data) - 1, 0)))
        if kind == "bit" and data:
            data[at] ^= 1 << draw(hs.integers(0, 7))
        elif kind == "f64" and len(data) >= 12:
            o = 4 + 8 * (at // 8 % ((len(data) - 4) // 8))
            data[o : o + 8] = struct.pack("<d", draw(hs.sampled_from(INTERESTING_FLOATS)))
        elif kind == "u32" and len(data) >= 8:
            o = 4 + 4 * (at // 4 % ((len(data) - 4) // 4))
            data[o : o + 4] = struct.pack("<I", draw(hs.sampled_from([0, 1, 3, 7, 25, 1000, 2**31, 2**32 - 1])))
        elif kind == "cut":
            del data[at:]
        elif kind == "grow":
            data += draw(hs.binary(min_size=1, max_size=40))
    return bytes(data)


# JSON documents of every kind, small: metadata values and config files are made of them
JSON_VALUES = hs.recursive(
    hs.none() | hs.booleans() | hs.integers() | hs.floats() | hs.text(max_size=8),
    lambda inner: hs.lists(inner, max_size=4) | hs.dictionaries(hs.text(max_size=6), inner, max_size=4),
    max_leaves=12,
)


def rewrite_mcap(
    contents: McapContents,
    out: Path,
    *,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    payloads: Mapping[str, Sequence[bytes]] | None = None,
    chunk_size: int = CHUNK_SIZE,
) -> Path:
    """``contents`` (a file as read) written again to ``out`` by demoreel's own writer, so every
    CRC holds, with its metadata records replaced by ``metadata`` and the messages of the
    topics in ``payloads`` by those payloads (log times reused, the last repeated)."""
    with McapWriter(out, chunk_size=chunk_size) as w:
        for name, record in (contents.metadata if metadata is None else metadata).items():
            w.add_metadata(name, dict(record))
        for topic, ch in contents.channels.items():
            w.add_channel(topic, ch.typename, ch.definition)
            data = list((payloads or {}).get(topic, ch.payloads))
            last = int(ch.log_time_ns[-1]) if len(ch.log_time_ns) else 0
            times = list(ch.log_time_ns[: len(data)]) + [last] * max(len(data) - len(ch.log_time_ns), 0)
            w.write_many(topic, data, times)
    return out


def record_offsets(path: Path) -> tuple[list[int], list[int]]:
    """(where every top-level record starts, where every chunk starts) in an MCAP file, found
    by walking the records' own framing (opcode, length) from the magic to the footer."""
    buf = Path(path).read_bytes()
    pos, starts, chunks = 8, [], []
    while pos + 9 <= len(buf):
        op, (length,) = buf[pos], struct.unpack_from("<Q", buf, pos + 1)
        starts.append(pos)
        if op == Opcode.CHUNK:
            chunks.append(pos)
        if op == Opcode.FOOTER:
            break
        pos += 9 + length
    return starts, chunks


def untrusted_readers(
    take: Path, derived: Path, work: Path, broken: Sequence[str] = ("take", "derived")
) -> dict[str, Callable[[], object]]:
    """Every library function that reads a take or a derived file someone else may have
    written, each as a call on ``take`` and ``derived``; what they write goes into ``work``.
    Only those that read a file named in ``broken`` (``"take"``, ``"derived"``): the others
    would only read the intact one again."""
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.derived.file import read_derived, read_plan_status, read_provenance
    from demoreel.pipeline.derived.provenance import is_up_to_date
    from demoreel.pipeline.dmp.export import export_baxter_csv
    from demoreel.pipeline.dmp.stage import derived_config, require_models
    from demoreel.pipeline.summary import summarize
    from demoreel.recorder.info import format_info, take_info
    from demoreel.recorder.recover import recover
    from demoreel.replay.frame import format_report, frame_report
    from demoreel.replay.report.write import write_report
    from demoreel.replay.take_view import load_view
    from demoreel.schemas.outputs import file_kind
    from demoreel.schemas.reader import read_mcap, read_metadata, stream_records

    config = load_config(preset="pick-place")
    n = iter(range(10**9))  # a new output name for each call

    def recovered() -> None:
        out = work / f"recovered-{next(n)}.mcap"
        recover(take, out)
        format_info(take_info(out))

    def exported() -> None:
        for name in sorted(read_derived(derived).dmp_plans or {})[:1]:  # one: each reads the file again
            export_baxter_csv(derived, name, work / f"{name}-{next(n)}.csv")

    def inspected() -> None:
        view = load_view(take, derived)
        for at_s in (0.0, 0.7, float(view.time_s[-1])):
            format_report(frame_report(view, at_s))

    def planned() -> None:
        d = read_derived(derived)
        require_models(d)
        derived_config(d)

    t, d, both = {"take"}, {"derived"}, {"take", "derived"}
    readers = {
        "read_mcap": (t, lambda: read_mcap(take)),
        "read_mcap metadata": (d, lambda: read_mcap(derived, topics=[])),
        "read_metadata": (both, lambda: (read_metadata(take, "take"), read_metadata(derived, "provenance"))),
        "read_take": (t, lambda: read_take(take)),
        "info take": (t, lambda: format_info(take_info(take))),
        "info derived": (d, lambda: format_info(take_info(derived))),
        "file_kind": (both, lambda: (file_kind(take), file_kind(derived))),
        "stream_records": (t, lambda: stream_records(take)),
        "recover": (t, recovered),
        "read_derived": (d, lambda: read_derived(derived)),
        "read_plan_status": (d, lambda: read_plan_status(derived)),
        "provenance": (d, lambda: (read_provenance(derived), is_up_to_date(take, derived, config))),
        "inspect": (both, inspected),
        "plan": (d, planned),
        "summarize": (both, lambda: summarize(read_take(take), read_derived(derived), config)),
        "export": (d, exported),
        "report": (both, lambda: write_report(work / f"report-{next(n)}.html", [(take, derived)], config.report)),
    }
    return {name: read for name, (reads, read) in readers.items() if reads & set(broken)}


def read_or_refused(readers: Mapping[str, Callable[[], object]]) -> dict[str, str | None]:
    """Call every reader: each returns, or raises an ``InputError`` of one short line that
    names a file; any other exception propagates (the fuzz test fails on it). Returns each
    reader's error line, None where it read the file."""
    out: dict[str, str | None] = {}
    for name, read in readers.items():
        try:
            read()
            out[name] = None
        except InputError as err:
            line = str(err)
            assert "\n" not in line and len(line) < 600 and err.path, (name, line)
            out[name] = line
    return out
