"""Fuzzing the BVH reader with real files broken: tokens replaced, numbers made huge or not
numbers, lines dropped or repeated, cuts, and random text. Every case is read or refused with
one ``InputError``; the work stays bounded by the file's size. Also a user's TOML map of
random keys and values, and random keys typed at ``record --episodes``."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from helpers.fuzz import fuzz_settings
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.recorder.importers import bvh
from demoreel.schemas.arrays import MAX_POSITION_M
from demoreel.schemas.errors import InputError

DATA = Path(__file__).resolve().parents[1] / "data" / "bvh"
# a real file cut to its first frames: small cases, every part of the format in them
_TEXT = (DATA / "test_mocapbank.bvh").read_bytes().decode()
_HEAD, _MOTION = _TEXT.split("MOTION", 1)
_ROWS = _MOTION.splitlines()[3:23]
SEED = _HEAD + "MOTION\r\nFrames: 20\r\nFrame Time: 0.033333\r\n" + "\r\n".join(_ROWS) + "\r\n"
WEIRD = ["1e309", "-1e308", "nan", "inf", "0", "-0", "1e6", "999999999", "x", "{", "}", "ROOT", "JOINT", "End", "Site",
         "OFFSET", "CHANNELS", "7", "-1", "Xrotation", "Xposition", "MOTION", "Frames:", "", "1.5.2", "\x00"]  # fmt: skip


@hs.composite
def broken(draw) -> str:
    words = SEED.split(" ")
    if draw(hs.integers(0, 9)) == 0:
        return draw(hs.text(max_size=400))
    for _ in range(draw(hs.integers(1, 4))):
        kind = draw(hs.sampled_from(["word", "line-drop", "line-dup", "cut"]))
        if kind == "word":
            words[draw(hs.integers(0, len(words) - 1))] = draw(hs.sampled_from(WEIRD))
        else:
            text = " ".join(words)
            lines = text.split("\r\n")
            at = draw(hs.integers(0, len(lines) - 1))
            if kind == "line-drop":
                del lines[at]
            elif kind == "line-dup":
                lines.insert(at, lines[at])
            else:
                lines = lines[:at]
            words = "\r\n".join(lines).split(" ")
    return " ".join(words)


def test_the_seed_is_a_good_file():
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "s.bvh")
        p.write_text(SEED)
        assert len(bvh.read_bvh_take(p).frames) == 20


@fuzz_settings(150)
@given(text=broken())
def test_broken_bvh_is_read_or_refused_in_one_line(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "b.bvh")
        p.write_bytes(text.encode("utf-8", errors="surrogatepass"))
        try:
            got = bvh.read_bvh_take(p)
        except InputError as err:
            assert "\n" not in str(err)
            return
        pos = got.frames.positions
        assert np.isfinite(pos[got.frames.tracking_state > 0]).all()
        assert (np.abs(pos[np.isfinite(pos)]) <= MAX_POSITION_M).all()


_MAP_KEYS = hs.sampled_from(["name", "prefix", "unit_m", "up", "joints", "other"])
_VALUES = hs.none() | hs.booleans() | hs.integers(-(2**70), 2**70) | hs.floats() | hs.text(max_size=8)


def _toml_value(v) -> str:
    import json
    import math

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return json.dumps(v) if v is not None else '""'


@fuzz_settings(100)
@given(
    top=hs.dictionaries(_MAP_KEYS.filter(lambda k: k != "joints"), _VALUES, max_size=4),
    joints=hs.none() | hs.dictionaries(hs.sampled_from(["SpineBase", "WristRight", "Wrist", "x"]), _VALUES, max_size=4),
)
def test_a_users_map_is_read_or_refused_in_one_line(top, joints):
    lines = [f"{k} = {_toml_value(v)}" for k, v in top.items()]
    if joints is not None:
        lines.append("[joints]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in joints.items()]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "m.toml")
        p.write_text("\n".join(lines) + "\n")
        try:
            m = bvh.load_map(p)
        except InputError as err:
            assert "\n" not in str(err)
            return
        assert set(m.joints) <= {"SpineBase", "WristRight"} and m.up in ("y", "z")
        assert m.unit_m is None or 0 < m.unit_m <= 100


@fuzz_settings(200)
@given(typed=hs.text(max_size=20))
def test_any_keys_typed_give_a_command_or_none(typed):
    from demoreel.recorder.live.keys import key_command

    cmd, rest = key_command(typed)
    assert cmd in (None, "end", "rerecord", "stop") and len(rest) <= len(typed)
