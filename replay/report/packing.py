"""How a section's figure specs travel in the page: numbers as integer steps in units of their
rounding, the specs as gzip-compressed JSON in base64 (the page's script undoes both).
"""

from __future__ import annotations

import base64
import gzip
import json
from collections.abc import Sequence

import numpy as np

from demoreel.replay.report.figures import Figure, Rounded

# Coordinates travel as the integer steps between consecutive values in units of their
# rounding (10^-e): {"e": 3, "d": [2393, 1, 1, 2, null, ...]}. A smooth series is then mostly
# small integers, which compress several times better than its decimals; the page's script
# (SCRIPT, `numbers`) turns them back into exactly the decimals the figures were built with.
_PACKED = ("x", "y")


def pack_numbers(vals: list) -> list | dict:
    """A list of numbers (None for a gap) as ``{"e": E, "d": steps}``: ``d[i]`` the value
    times 10^E minus the previous finite one's (None kept); E the fewest decimals that hold
    every value exactly (a :class:`~demoreel.replay.report.figures.Rounded` list says its own).
    Anything else (text, a list of fewer than 16, none finite, more than 6 decimals) is
    returned as it is."""
    if len(vals) < 16 or isinstance(vals[0], (str, bool)):  # a few numbers: not worth it
        return vals
    if isinstance(vals, Rounded) and 0 <= vals.decimals <= 6:  # the figures' own: rounded already
        a, decimals = vals.array, [vals.decimals]
    else:
        try:
            a, decimals = np.array(vals, np.float64), list(range(7))  # None becomes NaN
        except (TypeError, ValueError):  # text, markers' symbols
            return vals
    finite = np.isfinite(a)
    if not finite.any():
        return vals
    v = np.where(finite, a, 0.0)
    for e in decimals:
        scaled = np.round(v * 10.0**e)
        if (scaled / 10.0**e == v).all():
            break
    else:
        return vals
    if np.abs(scaled).max() >= 2**52:
        return vals
    if finite.all():
        ints = scaled.astype(np.int64)
        ints[1:] -= ints[:-1].copy()  # the steps (np.diff with prepend costs several times this)
        return {"e": e, "d": ints.tolist()}
    # a gap: each step is from the last finite value before it
    last = np.maximum.accumulate(np.where(finite, np.arange(len(a)), -1))
    before = np.concatenate([[-1], last[:-1]])
    steps = (scaled - np.where(before >= 0, scaled[np.maximum(before, 0)], 0.0)).astype(np.int64).tolist()
    for i in np.flatnonzero(~finite).tolist():
        steps[i] = None
    return {"e": e, "d": steps}


def unpack_numbers(packed: list | dict) -> list:
    """The list :func:`pack_numbers` packed (what the page's script does, in Python)."""
    if not isinstance(packed, dict):
        return packed
    out: list[float | None]
    out, acc, scale = [], 0, 10.0 ** packed["e"]
    for d in packed["d"]:
        if d is None:
            out.append(None)
        else:
            acc += d
            out.append(acc / scale)
    return out


def payload(figures: Sequence[Figure]) -> str:
    """The figure specs of one section as gzip-compressed JSON in base64 (what the page's
    script inflates), every trace's coordinates packed (:func:`pack_numbers`); the same
    figures give the same text."""
    specs = {}
    for f in figures:
        data = [
            {k: pack_numbers(v) if k in _PACKED and isinstance(v, list) else v for k, v in t.items()}
            for t in f.spec["data"]
        ]
        specs[f.key] = {**f.spec, "data": data}
    doc = json.dumps(specs, separators=(",", ":"), allow_nan=False)
    return base64.b64encode(gzip.compress(doc.encode(), compresslevel=6, mtime=0)).decode("ascii")


def payload_specs(text: str) -> dict[str, dict]:
    """The figure specs of a payload, unpacked (what the page's script draws)."""
    doc = json.loads(gzip.decompress(base64.b64decode(text)))
    for spec in doc.values():
        for t in spec["data"]:
            for k in _PACKED:
                if k in t:
                    t[k] = unpack_numbers(t[k])
    return doc
