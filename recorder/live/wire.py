"""The live wire format: body-tracker frames as UDP datagrams, one JSON object each.

UTF-8 JSON, one object per datagram:

- frame: ``{"t": 12.345, "body": 7, "layout": "kinect_v2", "joints": [[x, y, z], ...],
  "states": [2, ...]}`` — device time as ``"t"`` (seconds, float) or ``"ticks"`` (Kinect 100 ns
  ticks, integer); ``joints`` one ``[x, y, z]`` per joint of the layout in metres, camera frame,
  ``null`` for a joint without a position (its state must then be 0); ``states`` optional
  (default all 2 Tracked); ``body`` optional (default 0); ``layout`` optional (default
  ``kinect_v2``).
- hello (optional, before the first frame): ``{"type": "hello", "subject": ..., "label": ...,
  "take": 3, "notes": ..., "device": ..., "frame_rate": 30}`` — take metadata; the recorder's
  own options win over it.

:func:`parse_datagram` reads one (a :class:`Malformed` error says why it is dropped);
:func:`frame_datagrams` writes frames in this format.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass

import numpy as np

from demoreel.schemas.arrays import MAX_POSITION_M, MAX_STAMP_NS, NS, SkeletonFrames, within_position_bound
from demoreel.schemas.layouts import KINECT_V2, LAYOUTS, NOT_TRACKED, TRACKED
from demoreel.schemas.take import TakeMeta

_META_KEYS = {f.name for f in dataclasses.fields(TakeMeta)} - {"source", "recorded_at"}


class Malformed(ValueError):
    """A datagram the recorder drops; the message says why."""


@dataclass(frozen=True)
class Hello:
    """Take metadata a sender announces."""

    meta: dict[str, str | int | float]


@dataclass(frozen=True)
class Frame:
    """One received frame of J joints.

    Attributes
    ----------
    stamp_ns : device time, ns
    body_id : tracker body id
    layout : layout name
    positions : (J, 3) float32, metres, camera frame (NaN where absent)
    states : (J,) uint8
    """

    stamp_ns: int
    body_id: int
    layout: str
    positions: np.ndarray
    states: np.ndarray


def parse_datagram(data: bytes) -> Hello | Frame:
    """Decode one datagram; ``Malformed`` says what is wrong with a bad one (whatever the
    datagram holds: no input raises anything else)."""
    try:
        return _parse(data)
    except Malformed:
        raise
    except RecursionError:
        raise Malformed("JSON nested too deeply") from None
    except Exception as err:  # a sender's bytes must never stop a recording
        raise Malformed(f"unreadable ({err.__class__.__name__})") from None


def _parse(data: bytes) -> Hello | Frame:
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise Malformed(f"not JSON ({err.__class__.__name__})") from None
    if not isinstance(obj, dict):
        raise Malformed("not a JSON object")
    if obj.get("type", "frame") == "hello":
        bad = set(obj) - _META_KEYS - {"type"}
        if bad:
            raise Malformed(f"hello with unknown keys {sorted(bad)}")
        return Hello({k: v for k, v in obj.items() if k != "type"})
    if obj.get("type", "frame") != "frame":
        raise Malformed(f"unknown type {obj.get('type')!r}")
    layout = obj.get("layout", KINECT_V2)
    names = LAYOUTS.get(layout) if isinstance(layout, str) else None
    if names is None:
        raise Malformed(f"unknown layout {layout!r}")
    if ("t" in obj) == ("ticks" in obj):
        raise Malformed('a frame needs exactly one of "t" (seconds) and "ticks" (100 ns)')
    if "ticks" in obj:
        ticks = obj["ticks"]
        if not isinstance(ticks, int) or isinstance(ticks, bool) or not 0 <= ticks * 100 <= MAX_STAMP_NS:
            raise Malformed(f'"ticks" must be an integer from 0 to {MAX_STAMP_NS // 100}')
        stamp_ns = ticks * 100
    else:
        t = obj["t"]
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not 0 <= t <= MAX_STAMP_NS / NS:
            raise Malformed(f'"t" must be a number of seconds from 0 to {MAX_STAMP_NS // NS}')
        stamp_ns = round(t * NS)
    body = obj.get("body", 0)
    if not isinstance(body, int) or isinstance(body, bool) or not 0 <= body < 2**64:
        raise Malformed('"body" must be an unsigned integer')
    joints = obj.get("joints")
    if not isinstance(joints, list) or len(joints) != len(names):
        raise Malformed(f'"joints" must list {len(names)} [x, y, z] for layout {layout}')
    try:
        positions = np.array([[math.nan] * 3 if p is None else p for p in joints], np.float64)
    except (TypeError, ValueError):
        raise Malformed('"joints" must hold [x, y, z] numbers or null') from None
    if positions.shape != (len(names), 3):
        raise Malformed('"joints" must hold [x, y, z] numbers or null')
    given = ~np.isnan(positions)
    if not within_position_bound(positions[given]).all():
        raise Malformed(f"a joint position is not a finite number within {MAX_POSITION_M:g} m")
    states_in = obj.get("states")
    if states_in is None:
        states = np.where(np.isfinite(positions).all(axis=1), TRACKED, NOT_TRACKED).astype(np.uint8)
    else:
        if (
            not isinstance(states_in, list)
            or len(states_in) != len(names)
            or any(s not in (0, 1, 2) or isinstance(s, bool) for s in states_in)
        ):
            raise Malformed(f'"states" must list {len(names)} of 0, 1, 2')
        states = np.asarray(states_in, np.uint8)
    if np.any(~np.isfinite(positions).all(axis=1) & (states != NOT_TRACKED)):
        raise Malformed("a joint without a position is marked tracked")
    return Frame(stamp_ns, body, layout, positions.astype(np.float32), states)


def frame_datagrams(frames: SkeletonFrames, *, use_ticks: bool = False) -> list[bytes]:
    """Encode frames in the wire format, one datagram each (``null`` for NaN positions)."""
    pos = frames.positions.astype(np.float64)
    out = []
    for i in range(len(frames)):
        joints = [p if all(map(math.isfinite, p)) else None for p in pos[i].tolist()]
        stamp = int(frames.stamp_ns[i])
        time_key = {"ticks": stamp // 100} if use_ticks else {"t": stamp / NS}
        obj = {
            **time_key,
            "body": int(frames.body_id[i]),
            "layout": frames.layout,
            "joints": joints,
            "states": frames.tracking_state[i].tolist(),
        }
        out.append(json.dumps(obj, separators=(",", ":"), allow_nan=False).encode())
    return out
