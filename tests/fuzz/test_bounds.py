"""Fuzzing what a file's numbers can ask for (issue 18): takes of random device times (gaps of
any length, spans of years, bursts of records in one window, several bodies), derived files
whose DMP model and histograms hold random numbers, Kinect CSVs whose times jump and whose
rows belong to several people, command-line addresses of every shape, and paths that are not
files.

What a case costs is bounded by its records, never by the numbers inside it: the cleaning
refuses the take with one located line or makes at most ``MAX_GAP_S / window_s + 1`` windows
per record; a DMP model is read only within the config's ranges and ``MAX_PLAN_STEPS``; an
import keeps one body, increasing, with no step past ``--max-jump``; an address is a host and
an ASCII port or a usage error; a FIFO is refused without being opened."""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import threading
import tracemalloc
from pathlib import Path

import click
import numpy as np
import pytest
from helpers.fuzz import fuzz_settings, rewrite_mcap, untrusted_readers
from helpers.takes import make_frames, write_csv
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.cli.options import Address
from demoreel.pipeline.clean import TakeError, clean_take
from demoreel.pipeline.config import load_config
from demoreel.pipeline.contents import MAX_PLAN_STEPS
from demoreel.pipeline.derived.codec import decode_model, encode_model
from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.dmp.stage import derived_config
from demoreel.recorder.importers.formats import import_take
from demoreel.schemas import registry
from demoreel.schemas.arrays import MAX_GAP_S, NS
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import TakeMeta, read_take, sha256_file, write_take

CLEAN = load_config(preset="pick-place").clean


# --- device times of every shape ----------------------------------------------------------


@hs.composite
def stamps(draw) -> np.ndarray:
    """Strictly increasing device times from 0: frame steps from a nanosecond to years, in
    runs (a burst of records in one window, a 30 Hz stretch, gaps)."""
    n = draw(hs.integers(2, 200))
    step = hs.one_of(
        hs.integers(1, 1000),  # bursts: many records in one window
        hs.just(33_333_333),  # a Kinect's 30 Hz
        hs.integers(1, round(MAX_GAP_S * NS)),  # any gap a take may hold
        hs.sampled_from([round(MAX_GAP_S * NS) + 1, 3 * 3600 * NS, 10**8 * NS, 2**31 * NS // 300]),
    )
    steps = draw(hs.lists(step, min_size=n - 1, max_size=n - 1))
    t = np.cumsum([draw(hs.integers(0, 10**12)), *steps])
    return t[t <= (2**31 - 1) * NS]


@fuzz_settings(60)
@given(st=stamps(), bodies=hs.lists(hs.integers(0, 3), min_size=1, max_size=1) | hs.lists(hs.integers(0, 3)))
def test_what_a_take_of_any_times_costs_is_bounded_by_its_records(st, bodies):
    if len(st) < 2:
        return
    frames = make_frames(len(st), seed=len(st))
    body = np.resize(np.asarray(bodies or [0], np.uint64), len(st))
    frames = dataclasses.replace(frames, stamp_ns=st, body_id=body)
    with tempfile.TemporaryDirectory() as d:
        take = read_take(write_take(Path(d, "t.mcap"), frames, KINECT_V2_JOINTS, TakeMeta()))
    tracemalloc.start()
    try:
        out, stats = clean_take(take.skeleton, take.joint_names, CLEAN)
    except TakeError as err:
        assert "\n" not in str(err) and err.where
        return
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    kept = int((body == body[0]).sum())
    assert stats.frames.other_body == len(st) - kept and stats.frames.records == kept
    assert len(out.windows) <= kept * (MAX_GAP_S / CLEAN.window_s + 1) + 1
    assert peak < 64 << 20 + 20_000 * len(st)


# --- a derived file's DMP model ---------------------------------------------------------------

_NUMBER = hs.one_of(
    hs.floats(allow_nan=False, allow_infinity=False),
    hs.sampled_from([1e9, 1e-9, 1e300, -1.0, 0.0, 5e-324, math.inf, math.nan, 100.0, 0.01, 4.6]),
)


@pytest.fixture(scope="module")
def derived_contents(processed):
    return read_mcap(processed[1])


@fuzz_settings(60)
@given(data=hs.data())
def test_a_dmp_model_of_random_numbers_is_read_only_within_bounds(derived_contents, data):
    (payload,) = derived_contents.channels["/dmp/model"].payloads
    model = decode_model(payload)
    keys = data.draw(hs.lists(hs.sampled_from(["tau_s", "dt_s", "k_gain", "d_gain", "alpha"]), min_size=1, max_size=3))
    changed = dataclasses.replace(model, **{k: data.draw(_NUMBER) for k in keys})
    if data.draw(hs.booleans()):
        b = data.draw(hs.integers(1, 300))
        changed = dataclasses.replace(
            changed,
            centres=np.linspace(1.0, 0.01, b),
            widths=np.full(b, 5.0),
            weights=np.zeros((len(model.names), b)),
        )
    try:
        new = encode_model(changed)
    except (ValueError, OverflowError):  # not even a message
        return
    with tempfile.TemporaryDirectory() as d:
        path = rewrite_mcap(derived_contents, Path(d, "t.derived.mcap"), payloads={"/dmp/model": [new]})
        try:
            got = read_derived(path)
        except InputError as err:
            assert "\n" not in str(err) and err.where == "/dmp/model", err
            return
    m = got.dmp_model
    config = derived_config(got)  # a file it reads plans within the stage's own bounds
    assert 0 < m.tau_s / m.dt_s <= MAX_PLAN_STEPS and 1 <= len(m.centres) <= 100
    assert 1 <= m.k_gain <= 1e4 and 0 <= m.d_gain <= 1e3 and config is not None


# --- CSVs of several people and times that jump ----------------------------------------------


@fuzz_settings(40)
@given(st=stamps(), bodies=hs.lists(hs.integers(0, 2**64 + 5), min_size=1, max_size=4), body=hs.integers(0, 4))
def test_an_imported_csv_holds_one_body_increasing_by_at_most_the_jump(st, bodies, body):
    if len(st) < 2:
        return
    ids = np.resize(np.array(bodies, object), len(st))
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    pos = np.random.default_rng(len(st)).normal([0, 0, 2], 0.2, (len(st), 4, 3))
    with tempfile.TemporaryDirectory() as d:
        csv = write_csv(Path(d, "in.csv"), (st / 1e9).tolist(), pos, np.full((len(st), 4), 2), joints)
        lines = csv.read_text().splitlines()
        rows = [f"{r},{i}" for r, i in zip(lines[1:], ids, strict=True)]
        csv.write_text("\n".join([lines[0] + ",body_id", *rows]) + "\n")
        try:
            _, imported = import_take(csv, Path(d, "t.mcap"), body=body)
        except InputError as err:
            assert "\n" not in str(err) and err.path, err
            assert not Path(d, "t.mcap").exists()
            return
        got = read_take(Path(d, "t.mcap")).skeleton
    assert len(set(got.body_id.tolist())) == 1 and imported.other_body_frames == len(st) - len(got)
    assert np.all(np.diff(got.stamp_ns) > 0) and np.all(np.diff(got.stamp_ns) <= MAX_GAP_S * NS)


# --- addresses --------------------------------------------------------------------------------

_ADDRESS_PARTS = hs.sampled_from(
    ["", "[", "]", ":", "::1", "127.0.0.1", "localhost", "0", "5005", "\uff11", "65536", " "]
)


@fuzz_settings(200)
@given(text=hs.lists(_ADDRESS_PARTS, max_size=6).map("".join) | hs.text(max_size=20))
def test_an_address_is_a_host_and_an_ascii_port_or_a_usage_error(text):
    try:
        host, port = Address(any_port=True).convert(text, None, None)
    except click.BadParameter:
        return
    digits = text.rpartition(":")[2]
    assert host and 0 <= port <= 65535 and digits.isascii() and int(digits) == port  # "00" is port 0


# --- paths that are not files ------------------------------------------------------------------


@pytest.mark.parametrize("which", ["take", "derived"])
def test_every_reader_refuses_a_fifo_without_opening_it(processed, tmp_path, which):
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    take, derived = (fifo, processed[1]) if which == "take" else (processed[0], fifo)
    for name, read in untrusted_readers(take, derived, tmp_path, [which]).items():
        done: dict = {}

        def run(read=read, done=done) -> None:
            try:
                read()
            except InputError as err:
                done["error"] = err

        t = threading.Thread(target=run, daemon=True)
        t.start()
        t.join(30)
        assert not t.is_alive(), f"{name} opened a FIFO"
        # refused naming it, or (file_kind, a report's row) told apart without reading it
        assert "error" not in done or "FIFO" in str(done["error"]), (name, done)
    assert sha256_file(processed[0]) and registry.SKELETON
