"""Fuzzing every reader with well-formed files of bad contents: every CRC holds (demoreel's own
writer wrote them), but metadata records hold random values (the take record, the layout's
joint list, the generator's params, the provenance) and messages hold changed payloads
(a flipped bit, a float set to NaN, inf or 1e300, a length or count changed, a cut, bytes
added; messages reordered or repeated).

Every reader of :func:`helpers.untrusted_readers` either reads the file or raises one
``InputError`` line naming it; the inputs keep their bytes and nothing is left beside them."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
from helpers.fuzz import JSON_VALUES, fuzz_settings, mutated, read_or_refused, rewrite_mcap, untrusted_readers
from helpers.takes import digests
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.schemas.reader import McapContents, read_mcap
from demoreel.schemas.take import TakeMeta, sha256_file


class _Pair(tuple):
    """(take, derived) as read; a short repr, for hypothesis's report of a failing case."""

    def __repr__(self) -> str:
        return "(the processed take, its derived file)"


@pytest.fixture(scope="module")
def files(processed) -> tuple[McapContents, McapContents]:
    take, derived = processed
    return _Pair((read_mcap(take), read_mcap(derived)))


def _check(files: tuple[McapContents, McapContents], broken: str, metadata=None, payloads=None) -> dict:
    """Write the ``broken`` file (``take``/``derived``) again with ``metadata`` and
    ``payloads`` replaced, the other as it is, and run every reader of the broken one. A
    rewritten take's derived file names its bytes in the provenance, so the pair still
    belongs together unless the provenance itself is what is broken."""
    take_c, derived_c = files
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        take, derived = Path(a, "t.mcap"), Path(a, "t.derived.mcap")
        rewrite_mcap(take_c, take, **({"metadata": metadata, "payloads": payloads} if broken == "take" else {}))
        meta = derived_c.metadata
        if broken == "take" or metadata is None:
            meta = {**meta, "provenance": {**meta["provenance"], "input_sha256": sha256_file(take)}}
        else:
            meta = metadata
        rewrite_mcap(derived_c, derived, metadata=meta, payloads=payloads if broken == "derived" else None)
        before = digests(Path(a))
        errors = read_or_refused(untrusted_readers(take, derived, Path(b), [broken]))
        assert digests(Path(a)) == before
        assert not [p for p in Path(b).iterdir() if ".tmp-" in p.name]
        return errors


# Values no writer of demoreel's makes: JSON nested past any parser's depth, huge numbers,
# lists where objects belong, text that is not JSON.
_HOSTILE_TEXT = ["[" * 5000 + "]" * 5000, '{"a":' * 3000 + "1" + "}" * 3000, "9" * 5000, "1e400", "-0", "NaN", ""]
_TEXT = hs.sampled_from(_HOSTILE_TEXT) | hs.text(max_size=20) | JSON_VALUES.map(json.dumps)


def _changed(record: dict[str, str], draw, keys) -> dict[str, str]:
    record = dict(record)
    for _ in range(draw(hs.integers(1, 3))):
        key = draw(hs.sampled_from(sorted(set(record) | set(keys))))
        if draw(hs.integers(0, 5)) == 0:
            record.pop(key, None)
        else:
            record[key] = draw(_TEXT)
    return record


@pytest.mark.slow
@fuzz_settings(25)
@given(data=hs.data())
def test_random_take_metadata_is_read_or_refused(files, data):
    meta = {k: dict(v) for k, v in files[0].metadata.items()}
    name = data.draw(hs.sampled_from(["take", "layout.kinect_v2", "generator", "layout.other", "extra"]))
    if name in ("take", "layout.kinect_v2", "generator") and data.draw(hs.booleans()):
        # a plausible value of the right kind: a joint list edited, numbers out of range
        if name == "layout.kinect_v2":
            joints = json.loads(meta[name]["joints"])
            joints[data.draw(hs.integers(0, len(joints) - 1))] = data.draw(JSON_VALUES)
            meta[name]["joints"] = json.dumps(joints)
        elif name == "take":
            key = data.draw(hs.sampled_from(["take", "frame_rate"]))
            meta[name][key] = repr(data.draw(hs.floats() | hs.integers()))
        else:
            meta[name]["params"] = json.dumps(data.draw(JSON_VALUES))
    else:
        keys = {"take": list(TakeMeta.__dataclass_fields__), "generator": ["params"]}.get(name, ["joints"])
        meta[name] = _changed(meta.get(name, {}), data.draw, keys)
    _check(files, "take", metadata=meta)


@pytest.mark.slow
@fuzz_settings(25)
@given(data=hs.data())
def test_random_provenance_is_read_or_refused(files, data):
    meta = {k: dict(v) for k, v in files[1].metadata.items()}
    prov = meta["provenance"]
    if data.draw(hs.booleans()):
        # the real config with one value changed: a wrong type, a number out of its range
        config = json.loads(prov["config"])
        section = data.draw(hs.sampled_from(sorted(config)))
        key = data.draw(hs.sampled_from(sorted(config[section])))
        config[section][key] = data.draw(JSON_VALUES)
        prov["config"] = json.dumps(config)
    else:
        keys = ["config", "config_sha256", "code_version", "input", "input_sha256", "made_at"]
        meta["provenance"] = _changed(prov, data.draw, keys)
    _check(files, "derived", metadata=meta)


@pytest.mark.slow
@fuzz_settings(40)
@given(data=hs.data(), which=hs.sampled_from(["take", "derived"]))
def test_changed_messages_are_read_or_refused(files, data, which):
    contents = files[0] if which == "take" else files[1]
    topic = data.draw(hs.sampled_from(sorted(contents.channels)))
    payloads = list(contents.channels[topic].payloads)
    for _ in range(data.draw(hs.integers(1, 3))):
        i = data.draw(hs.integers(0, len(payloads) - 1))
        payloads[i] = data.draw(mutated(payloads))
    order = data.draw(hs.sampled_from(["as is", "reversed", "repeated", "dropped"]))
    if order == "reversed":  # log times stay: each message's stamp no longer follows the last
        payloads = payloads[::-1]
    elif order == "repeated":
        payloads.insert(data.draw(hs.integers(0, len(payloads))), payloads[0])
    elif order == "dropped":
        payloads = payloads[: data.draw(hs.integers(0, len(payloads) - 1))]
    _check(files, which, payloads={topic: payloads})
