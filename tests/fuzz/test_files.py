"""Fuzzing every reader with broken MCAP files: single-bit flips, truncations at every record
and chunk boundary, random bytes, and random MCAP files of random records (with and without
CRCs, chunked or not, any compression).

Each case is a take or a derived file someone else wrote. Every reader of
:func:`helpers.untrusted_readers` either reads it or raises one ``InputError`` line; the
inputs keep their bytes (sha256), nothing is left beside them, and what ``recover`` keeps of a
damaged take is the take's own frames, unchanged. The CLI over the same kinds of files is
``test_fuzz_cli.py``."""

from __future__ import annotations

import io
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers.fuzz import (
    JSON_VALUES,
    fuzz_settings,
    mutated,
    read_or_refused,
    record_offsets,
    rewrite_mcap,
    untrusted_readers,
)
from helpers.takes import digests
from hypothesis import given
from hypothesis import strategies as hs
from mcap.writer import CompressionType, Writer

from demoreel.pipeline import derived as dv
from demoreel.recorder.recover import recover
from demoreel.schemas import registry
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import GROUND_TRUTH_TOPIC, SKELETON_TOPIC, read_take, sha256_file

SMALL_CHUNKS = 4096  # a 6 s take in ~20 chunks: many boundaries to cut at


@pytest.fixture(scope="module")
def pair(processed, tmp_path_factory) -> tuple[Path, Path]:
    """The processed take and derived file written again in small chunks (the provenance
    naming the rewritten take's bytes, so the derived file is still its own)."""
    take, derived = processed
    folder = tmp_path_factory.mktemp("small-chunks")
    small = rewrite_mcap(read_mcap(take), folder / "pick.mcap", chunk_size=SMALL_CHUNKS)
    contents = read_mcap(derived)
    meta = {**contents.metadata, "provenance": {**contents.metadata["provenance"], "input_sha256": sha256_file(small)}}
    return small, rewrite_mcap(contents, folder / "pick.derived.mcap", metadata=meta, chunk_size=SMALL_CHUNKS)


def _check(take_bytes: bytes, derived_bytes: bytes, broken: str, *, refused: bool = True) -> dict[str, str | None]:
    """Write the two files into a fresh folder and run every reader of the ``broken`` one
    (``take``/``derived``) on them; ``refused``: no full read of it may accept it."""
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        take, derived = Path(a, "t.mcap"), Path(a, "t.derived.mcap")
        take.write_bytes(take_bytes)
        derived.write_bytes(derived_bytes)
        before = digests(Path(a))
        errors = read_or_refused(untrusted_readers(take, derived, Path(b), [broken]))
        assert digests(Path(a)) == before  # inputs unchanged, nothing left beside them
        assert not [p for p in Path(b).iterdir() if ".tmp-" in p.name]
        if refused and broken == "take":
            assert errors["read_mcap"] and errors["read_take"], errors
        elif refused:
            assert errors["read_mcap metadata"] and errors["read_derived"], errors
        return errors


def _recovered_frames_are_the_takes(broken: bytes, good: Path) -> None:
    """``recover`` of a damaged take keeps nothing but the take's own frames, unchanged."""
    with tempfile.TemporaryDirectory() as d:
        src, out = Path(d, "t.mcap"), Path(d, "fixed.mcap")
        src.write_bytes(broken)
        try:
            recover(src, out)
            back = read_take(out)
        except InputError:
            return
        orig = read_take(good).skeleton
        idx = np.searchsorted(orig.stamp_ns, back.skeleton.stamp_ns)
        assert (idx < len(orig)).all()
        np.testing.assert_array_equal(orig.stamp_ns[idx], back.skeleton.stamp_ns)
        np.testing.assert_array_equal(orig.positions[idx], back.skeleton.positions)
        np.testing.assert_array_equal(orig.tracking_state[idx], back.skeleton.tracking_state)


# --- bit flips ------------------------------------------------------------------------------


@fuzz_settings(40)
@given(
    which=hs.sampled_from(["take", "derived"]),
    where=hs.lists(hs.floats(0, 1, exclude_max=True), min_size=1, max_size=3),
    bit=hs.integers(0, 7),
)
def test_bit_flips_are_refused_with_every_input_unchanged(pair, which, where, bit):
    take, derived = pair
    good = {"take": take.read_bytes(), "derived": derived.read_bytes()}
    buf = bytearray(good[which])
    for w in where:
        buf[int(w * len(buf))] ^= 1 << bit
    if bytes(buf) == good[which]:  # two flips of one bit undo each other
        return
    files = {**good, which: bytes(buf)}
    # demoreel writes every CRC (chunks, data section, summary): no flip reads as a valid file
    _check(files["take"], files["derived"], which)
    if which == "take":
        _recovered_frames_are_the_takes(bytes(buf), take)


@fuzz_settings(40)
@given(where=hs.floats(0, 1, exclude_max=True), bit=hs.integers(0, 7))
def test_the_metadata_alone_is_the_full_reads_or_refused(pair, where, bit):
    """read_metadata reads the footer, the summary and one record: a flip there is refused (or
    read as the record it now is); a flip anywhere else leaves what it reads as it was."""
    from demoreel.schemas.reader import read_metadata

    _, derived = pair
    good = derived.read_bytes()
    want = read_mcap(derived, topics=[]).metadata["provenance"]
    assert read_metadata(derived, "provenance") == want and read_metadata(derived, "nope") is None
    starts, _ = record_offsets(derived)
    meta = next(o for o in starts if good[o] == 0x0C)  # the metadata record
    meta_end = meta + 9 + int.from_bytes(good[meta + 1 : meta + 9], "little")
    summary = int.from_bytes(good[-8 - 29 + 9 : -8 - 29 + 17], "little")
    at = int(where * len(good))
    buf = bytearray(good)
    buf[at] ^= 1 << bit
    with tempfile.TemporaryDirectory() as d:
        broken = Path(d, "t.derived.mcap")
        broken.write_bytes(bytes(buf))
        try:
            got = read_metadata(broken, "provenance")
        except InputError as err:
            assert "\n" not in str(err) and str(broken) in str(err)
            return
    if not (meta <= at < meta_end or at >= summary):
        assert got == want


# --- truncations ----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("which", ["take", "derived"])
def test_a_truncation_at_every_record_and_chunk_boundary_is_refused(pair, which):
    take, derived = pair
    path = take if which == "take" else derived
    buf = path.read_bytes()
    starts, chunks = record_offsets(path)
    assert len(chunks) >= 3, "the fixture should have several chunks"
    # every record boundary, and inside every chunk (its header, its middle)
    cuts = sorted({*starts, *(c + 5 for c in chunks), *(c + 200 for c in chunks), 0, 4, len(buf) - 1})
    good = {"take": take.read_bytes(), "derived": derived.read_bytes()}
    for cut in cuts:
        files = {**good, which: buf[:cut]}
        _check(files["take"], files["derived"], which)
        if which == "take":
            _recovered_frames_are_the_takes(buf[:cut], take)


def test_recover_keeps_every_chunk_before_a_cut(pair, tmp_path):
    """A cut after chunk k: recover keeps the frames of chunks 0..k-1 exactly (its purpose)."""
    take, _ = pair
    buf = take.read_bytes()
    _, chunks = record_offsets(take)
    orig = read_take(take).skeleton
    kept = []
    for k, start in enumerate(chunks[1:], 1):
        src, out = tmp_path / f"cut{k}.mcap", tmp_path / f"fixed{k}.mcap"
        src.write_bytes(buf[:start])
        recover(src, out)
        kept.append(len(read_take(out).skeleton))
    assert kept == sorted(kept) and 0 < kept[0] < kept[-1] <= len(orig)


# --- random bytes and random MCAP files -----------------------------------------------------


@fuzz_settings(30)
@given(body=hs.binary(max_size=2000), magic=hs.booleans(), tail=hs.booleans())
def test_random_bytes_are_refused(pair, body, magic, tail):
    head = b"\x89MCAP0\r\n" if magic else b""
    data = head + body + (b"\x89MCAP0\r\n" if tail else b"")
    _check(data, pair[1].read_bytes(), "take")
    _check(pair[0].read_bytes(), data, "derived")


# every channel demoreel writes or reads, the type it has, and some it does not know
_TOPICS = {
    SKELETON_TOPIC: registry.SKELETON,
    GROUND_TRUTH_TOPIC: registry.POSE_STAMPED,
    dv.WINDOWS_TOPIC: registry.WINDOW_STATS,
    dv.POSE_TOPIC: registry.POSE_STAMPED,
    dv.HISTOGRAMS_TOPIC: registry.HISTOGRAM_SET,
    dv.JOINT_STATES_TOPIC: registry.JOINT_STATE,
    dv.IK_STATUS_TOPIC: registry.IK_STATUS,
    dv.MODEL_TOPIC: registry.DMP_MODEL,
    dv.CARTESIAN_MODEL_TOPIC: registry.DMP_MODEL,
    "/dmp/plan/p": registry.JOINT_TRAJECTORY,
    "/dmp/plan/p/path": registry.PATH,
    "/dmp/plan/p/status": registry.DMP_PLAN_STATUS,
    "/dmp/plan/a/b/path": registry.PATH,
    "/other": "std_msgs/msg/String",
}


@pytest.fixture(scope="module")
def pool(processed) -> dict[str, list[bytes]]:
    """Real payloads of every type in the processed files, by type name."""
    out: dict[str, list[bytes]] = {}
    for path in processed:
        for ch in read_mcap(path).channels.values():
            out.setdefault(ch.typename, []).extend(ch.payloads[:20])
    return out


@hs.composite
def random_mcap(draw, pool: dict[str, list[bytes]]) -> bytes:
    """An MCAP file of random records that the mcap package writes: channels from
    ``_TOPICS`` (right or wrong types, right or other definitions and encodings), messages of
    mutated real payloads at random log times, random metadata records; CRCs on or off,
    chunked or not, any compression."""
    buf = io.BytesIO()
    w = Writer(
        buf,
        chunk_size=draw(hs.sampled_from([256, 4096, 1 << 20])),
        compression=draw(hs.sampled_from([CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE])),
        use_chunking=draw(hs.booleans()),
        enable_crcs=draw(hs.booleans()),
        enable_data_crcs=draw(hs.booleans()),
    )
    w.start(profile=draw(hs.sampled_from(["ros2", "", "x"])), library="fuzz")
    schemas: dict[tuple[str, str], int] = {}
    channels = []
    for topic in draw(hs.lists(hs.sampled_from(sorted(_TOPICS)), min_size=1, max_size=6, unique=True)):
        typename = draw(hs.sampled_from([_TOPICS[topic]] * 4 + sorted(set(_TOPICS.values()))))
        text = registry.definition(typename) if draw(hs.integers(0, 5)) else draw(hs.text(max_size=40))
        encoding = "ros2msg" if draw(hs.integers(0, 5)) else "jsonschema"
        key = (typename, text + encoding)
        if key not in schemas:
            schemas[key] = w.register_schema(typename, encoding, text.encode())
        message_encoding = "cdr" if draw(hs.integers(0, 5)) else "json"
        channels.append((w.register_channel(topic, message_encoding, schemas[key]), typename))
    for _ in range(draw(hs.integers(0, 3))):
        name = draw(hs.sampled_from(["take", "layout.kinect_v2", "generator", "provenance", "x"]))
        keys = hs.sampled_from(["joints", "params", "config", "input_sha256", "take", "frame_rate", "subject", "k"])
        values = hs.text(max_size=30) | JSON_VALUES.map(json.dumps)
        w.add_metadata(name, draw(hs.dictionaries(keys, values, max_size=4)))
    for _ in range(draw(hs.integers(0, 12))):
        cid, typename = draw(hs.sampled_from(channels))
        t = draw(hs.integers(0, 2**63 - 1) | hs.integers(0, 10**10))
        w.add_message(cid, log_time=t, data=draw(mutated(pool.get(typename, []))), publish_time=t)
    w.finish()
    return buf.getvalue()


@pytest.mark.slow
@fuzz_settings(60)
@given(data=hs.data())
def test_random_mcap_files_are_read_or_refused(pair, pool, data):
    take, derived = pair
    blob = data.draw(random_mcap(pool))
    _check(blob, derived.read_bytes(), "take", refused=False)
    _check(take.read_bytes(), blob, "derived", refused=False)
