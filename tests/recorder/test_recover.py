"""``recover`` keeps what it can: every complete chunk, the records a cut chunk still holds,
and with ``--keep-damaged`` what of a chunk failing its CRC still parses; batch-written takes
come in small chunks, so one bad byte costs a few seconds, not the take."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers.fuzz import record_offsets

from demoreel.recorder.recover import RECOVERED, recover
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import TAKE_CHUNK_SIZE, read_take
from demoreel.schemas.writer import McapWriter


@pytest.fixture(scope="module")
def take(tmp_path_factory) -> Path:
    """About 120 KB: the issue's take, once a single chunk."""
    return write_synthetic(tmp_path_factory.mktemp("t") / "t.mcap", "pour", seed=1, duration_s=10)


def _own_frames(back: Path, take: Path) -> int:
    """The frames of ``back``, each one of ``take``'s, unchanged; returns how many."""
    orig, got = read_take(take).skeleton, read_take(back).skeleton
    idx = np.searchsorted(orig.stamp_ns, got.stamp_ns)
    np.testing.assert_array_equal(orig.stamp_ns[idx], got.stamp_ns)
    np.testing.assert_array_equal(orig.positions[idx], got.positions)
    return len(got)


def test_a_take_comes_in_chunks_of_about_five_seconds(take):
    _, chunks = record_offsets(take)
    assert TAKE_CHUNK_SIZE == 64 << 10 and len(chunks) >= 3


def test_a_cut_take_keeps_the_chunks_before_the_cut(take, tmp_path):
    # cut at 60%: 0 frames came back ("the last complete record ends at byte 2972") when the
    # take was one chunk
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(take.read_bytes()[: int(0.6 * take.stat().st_size)])
    result = recover(cut, tmp_path / "back.mcap")
    kept = _own_frames(tmp_path / "back.mcap", take)
    assert 0.3 * len(read_take(take).skeleton) < kept and not result.complete
    assert "messages of the chunk it cuts are kept" in result.summary()
    assert read_mcap(tmp_path / "back.mcap", topics=[]).metadata[RECOVERED]["source"] == "cut.mcap"


def test_a_flipped_bit_costs_one_chunk_not_the_take(take, tmp_path):
    buf = bytearray(take.read_bytes())
    _, chunks = record_offsets(take)
    buf[chunks[1] + 300] ^= 0x04  # inside the second chunk's compressed records
    bad = tmp_path / "flip.mcap"
    bad.write_bytes(bytes(buf))
    result = recover(bad, tmp_path / "back.mcap")
    kept = _own_frames(tmp_path / "back.mcap", take)
    assert 0.5 * len(read_take(take).skeleton) < kept < len(read_take(take).skeleton)
    assert result.bad_chunks == (chunks[1],) and not result.unverified
    assert "were dropped (--keep-damaged keeps what of them still parses, unverified)" in result.summary()


def test_keep_damaged_keeps_what_still_parses_and_says_it_is_unverified(take, tmp_path):
    buf = bytearray(take.read_bytes())
    _, chunks = record_offsets(take)
    buf[chunks[1] + 300] ^= 0x04
    bad = tmp_path / "flip.mcap"
    bad.write_bytes(bytes(buf))
    result = recover(bad, tmp_path / "back.mcap", keep_damaged=True)
    assert result.unverified > 0 and "kept, unverified" in result.summary()
    record = read_mcap(tmp_path / "back.mcap", topics=[]).metadata[RECOVERED]
    assert int(record["unverified_messages"]) == result.unverified


def test_the_chunk_a_cut_runs_through_gives_its_complete_records(tmp_path):
    # a 1 MiB chunk (another writer's, or a derived file's): zstd blocks of it decompress
    # up to the cut, and the records they hold are the file's own, exact
    src = write_synthetic(tmp_path / "src.mcap", "pour", seed=2, duration_s=60)
    contents = read_mcap(src)
    big = tmp_path / "big.mcap"
    with McapWriter(big, chunk_size=1 << 20) as w:
        for name, record in contents.metadata.items():
            w.add_metadata(name, dict(record))
        for topic, ch in contents.channels.items():
            w.add_channel(topic, ch.typename, ch.definition)
        w.write_interleaved([(t, ch.payloads, ch.log_time_ns) for t, ch in contents.channels.items()])
    _, chunks = record_offsets(big)
    assert len(chunks) == 1
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(big.read_bytes()[: int(0.6 * big.stat().st_size)])
    result = recover(cut, tmp_path / "back.mcap")
    assert result.cut_chunk == chunks[0] and result.salvaged[chunks[0]] > 1000
    assert _own_frames(tmp_path / "back.mcap", src) > 0.4 * len(read_take(src).skeleton)
