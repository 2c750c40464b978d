"""Fuzzing the config reader with random TOML: every key of every section (``[clean]``,
``[ik]``, ``[dmp]``, ``[[dmp.plan]]``, ``[report]``) given a value of its type, in range, at
its bounds, past them, non-finite (TOML's ``inf`` and ``nan``), of another type or shape, and
unknown keys; and files that are not TOML at all.

Each file either loads into a config whose every number is finite and within the range its
annotation documents, or is one ``InputError`` naming the file (and the key); a config that
loads runs the cleaning stage on a real take, or refuses it with an ``InputError``."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import tempfile
import types
import typing
from pathlib import Path
from typing import Annotated, Literal

import pytest
from helpers.fuzz import fuzz_settings
from hypothesis import event, given
from hypothesis import strategies as hs

from demoreel.pipeline.config import CleanConfig, DmpConfig, IkConfig, PipelineConfig, Range, ReportConfig, load_config
from demoreel.pipeline.steps import run_steps
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import read_take

SECTIONS = {"clean": CleanConfig, "ik": IkConfig, "dmp": DmpConfig, "report": ReportConfig}
_WRONG = hs.sampled_from([True, "1", "", [], {}, [1, 2], {"a": 1}, math.inf, -math.inf, math.nan, 2**63 - 1, -(2**63)])


def _ranged(base: type, bound: Range):
    """Mostly values inside the range (so that whole files load and run), then its edges and
    just past them, then anything of the type."""
    lo, hi = bound.lo, bound.hi
    if base is int:
        inside, past = hs.integers(int(lo), int(hi)), hs.sampled_from([int(lo) - 1, int(hi) + 1, int(hi) * 1000])
        return hs.one_of(*[inside] * 8, past, hs.integers())
    edges = hs.sampled_from([lo, hi, math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf), hi * 1e6 + 1, -1e300])
    return hs.one_of(*[hs.floats(lo, hi)] * 8, edges, hs.floats(), hs.integers(-10, 10))


def values_for(tp):
    """A strategy of TOML values for a key annotated ``tp``: right ones and wrong ones."""
    origin = typing.get_origin(tp)
    if origin is Annotated:
        base, *extras = typing.get_args(tp)
        bound = next(b for b in extras if isinstance(b, Range))
        return hs.one_of(_ranged(base, bound), _ranged(base, bound), _WRONG)
    if origin is Literal:
        return hs.one_of(*[hs.sampled_from(typing.get_args(tp))] * 8, hs.text(max_size=10), _WRONG)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # [[dmp.plan]]: tables of a dataclass
            return hs.lists(table_for(args[0]), max_size=3) | _WRONG
        right = hs.tuples(*(values_for(a) for a in args)).map(list)
        return hs.one_of(*[right] * 8, hs.lists(values_for(args[0]), max_size=len(args) + 2), _WRONG)
    if origin in (typing.Union, types.UnionType):
        return hs.one_of(*(values_for(a) for a in typing.get_args(tp)))
    if tp is bool:
        return hs.one_of(*[hs.booleans()] * 8, _WRONG)
    if tp is str:
        return hs.text(alphabet="abcxyz_-./", max_size=8) | _WRONG
    return _WRONG


def table_for(cls):
    """A TOML table of some of ``cls``'s keys (random values) and now and then an unknown one."""
    hints = typing.get_type_hints(cls, include_extras=True)
    keys = [f.name for f in dataclasses.fields(cls)]

    @hs.composite
    def table(draw):
        chosen = draw(hs.lists(hs.sampled_from(keys), unique=True, max_size=4))
        out = {k: draw(values_for(hints[k])) for k in chosen}
        if "name" in keys and draw(hs.integers(0, 4)):  # a plan needs one
            out["name"] = draw(hs.sampled_from(["p1", "p2", "reproduce", "a/b", ""]))
        if draw(hs.integers(0, 29)) == 0:
            out["no_such_key"] = 1
        return out

    return table()


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value) if -(2**63) <= value < 2**63 else json.dumps(str(value))  # TOML ints are 64-bit
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"


def toml_text(doc: dict) -> str:
    """A TOML document of sections of scalars, ``[[dmp.plan]]`` tables and a top-level ``preset``."""
    lines = [f"preset = {_toml(doc['preset'])}"] if "preset" in doc else []
    for section, table in doc.items():
        if section == "preset":
            continue
        plans = table.pop("plan", None) if section == "dmp" else None
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml(v)}" for k, v in table.items()]
        if isinstance(plans, list) and all(isinstance(p, dict) for p in plans):
            for plan in plans:
                lines.append("[[dmp.plan]]")
                lines += [f"{k} = {_toml(v)}" for k, v in plan.items()]
        elif plans is not None:
            lines.insert(lines.index(f"[{section}]") + 1, f"plan = {_toml(plans)}")
    return "\n".join(lines) + "\n"


@hs.composite
def config_docs(draw) -> dict:
    doc = {
        name: draw(table_for(SECTIONS[name])) for name in draw(hs.lists(hs.sampled_from(sorted(SECTIONS)), unique=True))
    }
    if draw(hs.integers(0, 5)) == 0:
        doc["preset"] = draw(hs.sampled_from(["pick-place", "pour", "nope"]))
    return doc


def _within_ranges(obj, where: str = "") -> None:
    """Every number of a loaded config is finite and within its annotated range."""
    hints = typing.get_type_hints(type(obj), include_extras=True)
    for f in dataclasses.fields(obj):
        _value_within(getattr(obj, f.name), hints[f.name], f"{where}{f.name}")


def _value_within(value, tp, key: str) -> None:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(value):
        _within_ranges(value, key + ".")
    elif origin is Annotated:
        bound = next(b for b in typing.get_args(tp)[1:] if isinstance(b, Range))
        assert math.isfinite(value) and bound.lo <= value <= bound.hi, (key, value)
    elif origin is tuple:
        args = typing.get_args(tp)
        for i, v in enumerate(value):
            _value_within(v, args[0] if args[-1] is Ellipsis else args[i], f"{key}[{i}]")
    elif origin in (typing.Union, types.UnionType) and not isinstance(value, str):
        _value_within(value, next(a for a in typing.get_args(tp) if typing.get_origin(a) is Annotated), key)


@pytest.fixture(scope="module")
def take(processed):
    return read_take(processed[0])


@fuzz_settings(120)
@given(doc=config_docs())
def test_random_toml_loads_within_every_range_or_is_one_line(take, doc):
    text = toml_text(json.loads(json.dumps(doc, allow_nan=True)))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d, "config.toml")
        path.write_text(text)
        try:
            config = load_config(path)
        except InputError as err:
            event(f"refused: {err.where.split('[')[0]}")
            assert err.path == str(path) and "\n" not in str(err), str(err)
            return
    event("loaded")
    _within_ranges(config)
    # the bounds bound the work: the cleaning stage runs (or refuses the take) with any of them
    clean_only = dataclasses.replace(config, ik=dataclasses.replace(config.ik, enabled=False))
    with contextlib.suppress(InputError):
        run_steps([take], clean_only)


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"\xff\xfe\x00 not utf-8",
        b"\xef\xbb\xbf[clean]\nwindow_s = 0.5\n",
        b"[clean\n",
        b"\x89MCAP0\r\n",
        b"a = 1\n" * 3,
        b"[clean]\nwindow_s = 1e400\n",
    ],
)
def test_a_config_file_that_is_not_toml_is_one_line(tmp_path, content):
    path = tmp_path / "c.toml"
    path.write_bytes(content)
    try:
        config = load_config(path)
    except InputError as err:
        assert err.path == str(path) and "\n" not in str(err)
        return
    assert isinstance(config, PipelineConfig)
