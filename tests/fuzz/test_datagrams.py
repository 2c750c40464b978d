"""Fuzzing the live recorder with random datagrams (``LiveTake.receive``): frames with random
fields (times, ticks, bodies, layouts, joints, states of every JSON type, huge and non-finite
numbers), hellos with random metadata, JSON of any shape, random bytes, between real frames.

No datagram ends a recording: every one is taken or counted as dropped, the take closes, and
it reads back with exactly the frames the recorder counted, in time order."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from helpers.fuzz import JSON_VALUES, fuzz_settings
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.recorder import live
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import read_take

_NUMBER = hs.integers() | hs.floats() | hs.sampled_from([1e39, -1e300, 2**64, 2**63 - 1, 3e9, 1e-320])
# what a sender may put in a hello field: numbers out of any range, text a file cannot hold
_HOSTILE = hs.sampled_from([0, -1, 1e9, 1e39, 2**63, float("nan"), "\ud800", "a\udcffb", "x" * 300, "", [], {}])
_ANY = JSON_VALUES | _NUMBER | _HOSTILE
_JOINT = hs.none() | hs.lists(hs.floats(-3, 3), min_size=3, max_size=3) | hs.lists(_ANY, max_size=4)


def _good(t: float) -> dict:
    return {"t": t, "joints": [[0.1, 0.2, 2.0]] * 25}


@hs.composite
def datagram(draw, t: float) -> bytes:
    """One datagram: a real frame at ``t`` with some fields made random, a hello, any JSON or
    random bytes."""
    kind = draw(hs.sampled_from(["frame", "frame", "frame", "hello", "json", "bytes"]))
    if kind == "bytes":
        return draw(hs.binary(max_size=200))
    if kind == "json":
        obj = draw(_ANY)
    elif kind == "hello":
        keys = hs.sampled_from(["type", "subject", "label", "take", "notes", "device", "frame_rate", "x"])
        obj = {"type": "hello", **draw(hs.dictionaries(keys, _HOSTILE | _ANY, max_size=4))}
    else:
        obj = _good(t)
        for key in draw(
            hs.lists(hs.sampled_from(["t", "ticks", "body", "layout", "joints", "states", "type"]), max_size=3)
        ):
            if key == "joints" and draw(hs.booleans()):
                obj["joints"] = draw(hs.lists(_JOINT, min_size=25, max_size=25) | hs.lists(_JOINT, max_size=30))
            elif key == "states":
                obj["states"] = draw(hs.lists(hs.integers(-1, 3) | _ANY, min_size=25, max_size=25) | _ANY)
            else:
                obj[key] = draw(_ANY)
    try:
        return json.dumps(obj).encode("utf-8", "surrogatepass")
    except (TypeError, ValueError):
        return b"{"


@fuzz_settings(150)
@given(data=hs.data(), n=hs.integers(1, 12))
def test_no_datagram_ends_a_recording_and_the_take_holds_every_frame_counted(data, n):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.mcap"
        lt = live.LiveTake(path, {"subject": "fuzz"})
        t = 1.0
        # receive times of a wall clock that may step back (NTP): the frames keep arrival order
        clock = iter(data.draw(hs.lists(hs.integers(0, 10**18), min_size=2 * n + 3, max_size=2 * n + 3)))
        for _ in range(data.draw(hs.integers(0, 3))):  # hellos count only before the first frame
            lt.receive(data.draw(datagram(t)), next(clock))
            t += 0.033
        for _ in range(n):
            lt.receive(json.dumps(_good(t)).encode(), next(clock))  # a real frame between the others
            t += 0.033
            lt.receive(data.draw(datagram(t)), next(clock))
            t += 0.033
        stats = lt.close()
        assert path.exists() and not (Path(d) / "t.mcap.part").exists()
        # every real frame is kept, unless random frames of another body came three times
        # before the real body's third (the take's body: the first to send three)
        kept_all = stats.frames >= n or (stats.body_id != 0 and stats.other_body >= n - 2)
        assert kept_all and stats.frames + stats.malformed + stats.out_of_order <= 2 * n + 3
        assert "\n" not in stats.summary()
        try:
            take = read_take(path)
        except InputError as err:  # only a take without frames may be refused, and none is
            raise AssertionError(f"the recording does not read back: {err}") from None
        assert len(take.skeleton) == stats.frames
        assert take.meta.subject == "fuzz"


@hs.composite
def session(draw) -> tuple[list[tuple[float, int]], int, int]:
    """A sender's session: runs of 30 Hz frames whose device time starts anew (a restart,
    backwards or far ahead), single stray frames at random times inside the runs, and frames
    of a bystander (another body) once the recording has its body. Returns the datagrams as
    (time, body) in arrival order, the real frames among them and the strays."""
    grams: list[tuple[float, int]] = []
    real = strays = 0
    last = None
    for _ in range(draw(hs.integers(1, 4))):
        n = draw(hs.integers(8, 30))
        if last is None:
            start = draw(hs.floats(0, 1e6))
        else:  # a new time base: well before the last frame, or far past the longest gap
            start = draw(hs.floats(0, max(last - 1.0, 0.0)) | hs.floats(last + 61.0, last + 1e7))
            if not (start < last - 1.0 or start > last + 61.0):
                start = last + 61.0
        for i in range(n):
            t = start + i / 30
            grams.append((t, 0))
            real += 1
            middle = 3 <= i < n - 3 and i % 3 == 0
            if middle and draw(hs.integers(0, 4)) == 0:
                grams.append((draw(hs.floats(0, 2e9)), 0))  # one bad clock reading
                strays += 1
            if (len(grams) > 6 or last is not None) and draw(hs.integers(0, 6)) == 0:
                grams.append((t + 0.001, 5))  # a bystander
        last = start + (n - 1) / 30
    return grams, real, strays


@fuzz_settings(100)
@given(s=session())
def test_strays_restarts_and_bystanders_cost_only_themselves(s):
    grams, real, strays = s
    with tempfile.TemporaryDirectory() as d:
        lt = live.LiveTake(Path(d) / "t.mcap", {})
        for i, (t, body) in enumerate(grams):
            lt.receive(json.dumps({**_good(t), "body": body}).encode(), 10**9 + i * 33_000_000)
        stats = lt.close()
        take = read_take(Path(d) / "t.mcap")
    # every real frame is kept (a stray that happens to fit between two real frames may be too)
    assert real <= stats.frames <= real + strays and stats.body_id == 0
    assert stats.other_body == sum(b == 5 for _, b in grams)
    assert len(take.skeleton) == stats.frames and np.all(np.diff(take.skeleton.stamp_ns) > 0)
    assert "\n" not in stats.summary()
