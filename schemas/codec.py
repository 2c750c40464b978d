"""Encode and decode CDR payloads: any registered type one at a time, fixed-layout types in bulk.

Bulk decoding is what makes a 1-hour take (108,000 frames) load in about the time it takes to
iterate its raw messages: when every payload of a channel has the same size (same frame id,
layout and joint count), all of them are one ``numpy`` structured array over the joined bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from demoreel.schemas import registry
from demoreel.schemas.arrays import NS, PoseSeries, SkeletonFrames

# CDR encapsulation header for little-endian plain CDR.
CDR_LE = b"\x00\x01\x00\x00"


def encode(typename: str, msg: Any) -> bytes:
    """Serialise one message object of ``typename`` to CDR bytes."""
    return bytes(registry.typestore().serialize_cdr(msg, typename))


def decode(typename: str, data: bytes) -> Any:
    """Deserialise CDR bytes to a message object of ``typename``."""
    return registry.typestore().deserialize_cdr(data, typename)


def msg_class(typename: str) -> type:
    """The message dataclass of ``typename`` (e.g. to build messages)."""
    return registry.typestore().types[typename]


def stamp_msg(stamp_ns: int) -> Any:
    """``builtin_interfaces/Time`` of an integer nanosecond stamp (floor division, ROS style)."""
    sec, nanosec = divmod(int(stamp_ns), NS)
    return msg_class("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)


def header_msg(stamp_ns: int, frame_id: str) -> Any:
    """``std_msgs/Header`` with an integer nanosecond stamp."""
    return msg_class("std_msgs/msg/Header")(stamp=stamp_msg(stamp_ns), frame_id=frame_id)


def stamp_ns_of(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time`` object."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def align(offset: int, n: int) -> int:
    """``offset`` rounded up to a multiple of ``n``: where CDR puts a field of that size."""
    return (offset + n - 1) // n * n


def _cdr_string_len(text: str) -> int:
    return len(text.encode()) + 1  # CDR strings carry their NUL


def _skeleton_dtype(frame_id_len: int, layout_len: int, n_joints: int) -> np.dtype:
    """Structured dtype of one SkeletonFrame payload. Offsets follow CDR alignment, which is
    counted from the end of the 4-byte encapsulation header."""
    fields: dict[str, tuple[np.dtype | str | tuple, int]] = {}
    o = 0
    fields["sec"] = ("<i4", 4 + o)
    fields["nanosec"] = ("<u4", 4 + o + 4)
    o = 8
    fields["frame_id_len"] = ("<u4", 4 + o)
    fields["frame_id"] = (f"S{frame_id_len}", 4 + o + 4)
    o = align(o + 4 + frame_id_len, 8)
    fields["body_id"] = ("<u8", 4 + o)
    o += 8
    fields["layout_len"] = ("<u4", 4 + o)
    fields["layout"] = (f"S{layout_len}", 4 + o + 4)
    o = align(o + 4 + layout_len, 4)
    fields["n_positions"] = ("<u4", 4 + o)
    fields["positions"] = (("<f4", (n_joints, 3)), 4 + o + 4)
    o += 4 + 12 * n_joints
    fields["n_states"] = ("<u4", 4 + o)
    fields["tracking_state"] = (("u1", (n_joints,)), 4 + o + 4)
    o += 4 + n_joints
    return np.dtype(
        {
            "names": ["cdr", *fields],
            "formats": ["<u4", *(f for f, _ in fields.values())],
            "offsets": [0, *(off for _, off in fields.values())],
            "itemsize": 4 + o,
        }
    )


def encode_skeleton_frames(frames: SkeletonFrames) -> list[bytes]:
    """CDR payloads of every frame, built as one structured array (no per-frame serialiser)."""
    n, j = frames.tracking_state.shape
    fid, lay = frames.frame_id.encode() + b"\0", frames.layout.encode() + b"\0"
    dtype = _skeleton_dtype(len(fid), len(lay), j)
    rec = np.zeros(n, dtype)
    rec["cdr"] = np.frombuffer(CDR_LE, "<u4")[0]
    sec, nanosec = np.divmod(np.asarray(frames.stamp_ns, np.int64), NS)
    rec["sec"], rec["nanosec"] = sec, nanosec
    rec["frame_id_len"], rec["frame_id"] = len(fid), fid
    rec["body_id"] = frames.body_id
    rec["layout_len"], rec["layout"] = len(lay), lay
    rec["n_positions"], rec["positions"] = 3 * j, frames.positions
    rec["n_states"], rec["tracking_state"] = j, frames.tracking_state
    raw = rec.tobytes()
    size = dtype.itemsize
    return [raw[i * size : (i + 1) * size] for i in range(n)]


def _skeleton_layout_of(payload: bytes) -> tuple[int, int, int]:
    """(frame id length, layout length, joint count) read from one payload's prefix."""
    buf = memoryview(payload)[4:]
    try:
        fid_len = int(np.frombuffer(buf, "<u4", 1, 8)[0])
        o = align(12 + fid_len, 8) + 8
        lay_len = int(np.frombuffer(buf, "<u4", 1, o)[0])
        o = align(o + 4 + lay_len, 4)
        n_pos = int(np.frombuffer(buf, "<u4", 1, o)[0])
    except ValueError:  # a length field pointing past the payload
        raise ValueError("frame 0 is not a SkeletonFrame payload (a length runs past its end)") from None
    if o + 4 + 12 * (n_pos // 3) > len(buf) or n_pos % 3:
        raise ValueError("frame 0 is not a SkeletonFrame payload (its joint count does not fit)")
    return fid_len, lay_len, n_pos // 3


def decode_skeleton_frames(payloads: Sequence[bytes]) -> SkeletonFrames:
    """Decode SkeletonFrame payloads to arrays in one pass.

    All payloads must share one layout, frame id and joint count (one take, one tracker);
    otherwise ``ValueError`` names the first frame that differs.
    """
    if not payloads:
        raise ValueError("no frames")
    dtype = _skeleton_dtype(*_skeleton_layout_of(payloads[0]))
    buf = b"".join(payloads)
    if len(buf) != dtype.itemsize * len(payloads):
        sizes = np.fromiter(map(len, payloads), np.int64, len(payloads))
        bad = int(np.flatnonzero(sizes != dtype.itemsize)[0])
        raise ValueError(f"frame {bad} has a different layout, joint count or frame id")
    rec = np.frombuffer(buf, dtype)
    j = dtype["tracking_state"].shape[0]
    consistent = (
        (rec["n_positions"] == 3 * j)
        & (rec["n_states"] == j)
        & (rec["layout"] == rec["layout"][0])
        & (rec["frame_id"] == rec["frame_id"][0])
    )
    if not consistent.all():
        bad = int(np.flatnonzero(~consistent)[0])
        raise ValueError(f"frame {bad} has a different layout, joint count or frame id")
    if (rec["nanosec"] >= NS).any():
        bad = int(np.flatnonzero(rec["nanosec"] >= NS)[0])
        raise ValueError(f"frame {bad} has a stamp whose nanoseconds are a second or more")
    return SkeletonFrames(
        stamp_ns=rec["sec"].astype(np.int64) * NS + rec["nanosec"],
        body_id=rec["body_id"].copy(),
        positions=rec["positions"].copy(),
        tracking_state=rec["tracking_state"].copy(),
        layout=rec["layout"][0].decode(),
        frame_id=rec["frame_id"][0].decode(),
    )


def _pose_stamped_dtype(frame_id_len: int) -> np.dtype:
    o = align(12 + frame_id_len, 8)
    return np.dtype(
        {
            "names": ["cdr", "sec", "nanosec", "frame_id_len", "frame_id", "pose"],
            "formats": ["<u4", "<i4", "<u4", "<u4", f"S{frame_id_len}", ("<f8", (7,))],
            "offsets": [0, 4, 8, 12, 16, 4 + o],
            "itemsize": 4 + o + 56,
        }
    )


def encode_pose_series(poses: PoseSeries) -> list[bytes]:
    """CDR payloads of ``geometry_msgs/PoseStamped``, one per pose."""
    fid = poses.frame_id.encode() + b"\0"
    dtype = _pose_stamped_dtype(len(fid))
    rec = np.zeros(len(poses), dtype)
    rec["cdr"] = np.frombuffer(CDR_LE, "<u4")[0]
    rec["sec"], rec["nanosec"] = np.divmod(np.asarray(poses.stamp_ns, np.int64), NS)
    rec["frame_id_len"], rec["frame_id"] = len(fid), fid
    rec["pose"] = np.concatenate([poses.position, poses.quat_xyzw], axis=1)
    raw, size = rec.tobytes(), dtype.itemsize
    return [raw[i * size : (i + 1) * size] for i in range(len(poses))]


def decode_pose_series(payloads: Sequence[bytes]) -> PoseSeries:
    """Decode ``geometry_msgs/PoseStamped`` payloads that share one frame id."""
    if not payloads:
        return PoseSeries(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 4)), "")
    if len(payloads[0]) < 16:
        raise ValueError("pose 0 is not a PoseStamped payload (shorter than its header)")
    fid_len = int(np.frombuffer(payloads[0], "<u4", 1, 12)[0])
    if 16 + fid_len > len(payloads[0]):  # checked before a dtype of that many bytes is made
        raise ValueError("pose 0 is not a PoseStamped payload (its frame id runs past its end)")
    dtype = _pose_stamped_dtype(fid_len)
    buf = b"".join(payloads)
    if len(buf) != dtype.itemsize * len(payloads):
        raise ValueError("poses with different frame ids")
    rec = np.frombuffer(buf, dtype)
    return PoseSeries(
        stamp_ns=rec["sec"].astype(np.int64) * NS + rec["nanosec"],
        position=rec["pose"][:, :3].copy(),
        quat_xyzw=rec["pose"][:, 3:].copy(),
        frame_id=rec["frame_id"][0].decode(),
    )


# ------------------------------------------------------- one message holding thousands of structs

# A ``nav_msgs/Path`` or a ``trajectory_msgs/JointTrajectory`` is one message with a struct per
# pose or waypoint (a DMP plan: one per 10 ms, 6,001 for a minute). rosbags builds a Python
# object per struct (about 0.2 s for 6,000 of them). When every struct has the same layout (the
# same frame id length, the same array lengths), the offsets of their fields repeat with the
# CDR alignment, and numpy gathers every field at once.

# A struct's fields: (name, kind, count); kinds "u1" (a bool or byte), "i4", "u4", "f4",
# "str" (a string of `count` bytes with its NUL), "f8" (`count` float64, fixed) and "f8seq"
# (a float64 sequence of `count`).
_Spec = tuple[tuple[str, str, int], ...]


def _struct_layout(pos: int, spec: _Spec) -> tuple[dict[str, int], int]:
    """Offsets (from the CDR body's start) of each field of a struct starting at ``pos``, the
    offset of each string's or sequence's length as ``NAME#``, and where the struct ends."""
    out: dict[str, int] = {}
    for name, kind, n in spec:
        if kind == "u1":
            out[name], pos = pos, pos + 1
        elif kind in ("i4", "u4", "f4"):
            pos = align(pos, 4)
            out[name], pos = pos, pos + 4
        elif kind == "str":
            pos = align(pos, 4)
            out[name + "#"], out[name], pos = pos, pos + 4, pos + 4 + n
        elif kind == "f8":
            pos = align(pos, 8)
            out[name], pos = pos, pos + 8 * n
        else:  # f8seq: rosbags aligns the data only when there is some
            pos = align(pos, 4)
            out[name + "#"], pos = pos, pos + 4
            pos = align(pos, 8) if n else pos
            out[name], pos = pos, pos + 8 * n
    return out, pos


def _struct_offsets(first: int, n: int, spec: _Spec) -> tuple[dict[str, np.ndarray], int]:
    """Field offsets (n,) of ``n`` consecutive structs of one layout from ``first`` (each
    4-aligned), and where the last ends. A struct's padding depends only on where it starts
    modulo 8, so the starts follow at most two strides."""
    rel, stride = {}, {}
    if not n:
        return {name: np.zeros(0, np.int64) for name in _struct_layout(0, spec)[0]}, first
    for phase in (0, 4):
        fields, end = _struct_layout(phase, spec)
        rel[phase] = {k: v - phase for k, v in fields.items()}
        stride[phase] = align(end, 4) - phase
    p0 = first % 8
    p1 = (p0 + stride[p0]) % 8
    p2 = (p1 + stride[p1]) % 8
    phases = np.full(n, p1, np.int64)
    phases[0] = p0
    if p2 != p1:  # the two phases alternate
        phases[0::2] = p0
    steps = np.where(phases == 0, stride[0], stride[4])
    starts = first + np.concatenate([[0], np.cumsum(steps[:-1])])
    offsets = {k: starts + np.where(phases == 0, rel[0][k], rel[4][k]) for k in rel[0]}
    end = int(starts[-1]) + _struct_layout(int(phases[-1]), spec)[1] - int(phases[-1])
    return offsets, end


class _Body:
    """A CDR payload after its encapsulation header, read as little-endian u32, i32 and f64 at
    offsets from the body's start (where CDR alignment counts from)."""

    def __init__(self, payload: bytes):
        body = bytes(payload[4:])
        self.size = len(body)
        self.raw = body + b"\0" * (-len(body) % 8)
        self.u4 = np.frombuffer(self.raw, "<u4")
        self.i4 = np.frombuffer(self.raw, "<i4")
        self.f8 = np.frombuffer(self.raw, "<f8")

    def string(self, pos: int) -> tuple[str, int]:
        """The string whose length is at ``pos`` (4-aligned first), and where it ends."""
        pos = align(pos, 4)
        n = int(self.u4[pos // 4])
        if not 1 <= n <= self.size - pos - 4:
            raise ValueError("a string runs past the payload")
        return self.raw[pos + 4 : pos + 3 + n].decode(), pos + 4 + n

    def header(self) -> tuple[int, str, int]:
        """(stamp ns, frame id, where it ends) of a leading ``std_msgs/Header``."""
        frame_id, end = self.string(8)
        return int(self.i4[0]) * NS + int(self.u4[1]), frame_id, end

    def count(self, pos: int) -> tuple[int, int]:
        pos = align(pos, 4)
        if pos + 4 > self.size:
            raise ValueError("a sequence length runs past the payload")
        return int(self.u4[pos // 4]), pos + 4

    def gather(self, offsets: np.ndarray, view: str, n: int = 1) -> np.ndarray:
        """(len(offsets), n) values of ``view`` (``u4``, ``i4``, ``f8``) from each offset."""
        size = 8 if view == "f8" else 4
        idx = offsets[:, None] // size + np.arange(n)
        return getattr(self, view)[idx]


def _structs(body: _Body, first: int, count: int, spec: _Spec) -> dict[str, np.ndarray] | None:
    """Field offsets of ``count`` structs of layout ``spec`` from ``first``, if they all have
    that layout (every length field as the spec says) and end where the payload does; else None."""
    offsets, end = _struct_offsets(first, count, spec)
    if end != body.size:
        return None
    for name, kind, n in spec:
        if kind in ("str", "f8seq") and count and not (body.gather(offsets[name + "#"], "u4")[:, 0] == n).all():
            return None
    return offsets


def decode_path_arrays(payload: bytes) -> tuple[int, str, np.ndarray, np.ndarray] | None:
    """A ``nav_msgs/Path`` as arrays: (header stamp ns, header frame id, the poses' stamps (N,)
    ns, their poses (N, 7): position x y z and quaternion x y z w). None when its poses do not
    share one layout (frame ids of different lengths) or it does not fit together: decode it
    with :func:`decode`, which says what is wrong."""
    try:
        body = _Body(payload)
        stamp_ns, frame_id, pos = body.header()
        n, first = body.count(pos)
        fid_len = int(body.u4[align(first, 4) // 4 + 2]) if n else 0
        spec = (("sec", "i4", 1), ("nanosec", "u4", 1), ("frame_id", "str", fid_len), ("pose", "f8", 7))
        at = _structs(body, first, n, spec)
        if at is None:
            return None
        sec, nanosec = body.gather(at["sec"], "i4")[:, 0], body.gather(at["nanosec"], "u4")[:, 0]
        if (nanosec >= NS).any():
            return None
        return stamp_ns, frame_id, sec.astype(np.int64) * NS + nanosec, body.gather(at["pose"], "f8", 7)
    except (ValueError, IndexError, UnicodeDecodeError):
        return None


def decode_joint_trajectory_arrays(
    payload: bytes,
) -> tuple[int, str, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray | None] | None:
    """A ``trajectory_msgs/JointTrajectory`` as arrays: (header stamp ns, header frame id, the
    joint names, each point's time from start (M,) s, positions (M, J) and velocities (M, J),
    None when the points have none). None when its points do not share one layout (array
    lengths that differ between points, or positions not one per joint): decode it with
    :func:`decode`."""
    try:
        body = _Body(payload)
        stamp_ns, frame_id, pos = body.header()
        j, pos = body.count(pos)
        if j > body.size // 5:
            return None
        names = []
        for _ in range(j):
            name, pos = body.string(pos)
            names.append(name)
        m, first = body.count(pos)
        counts, p = [j, 0, 0, 0], first
        for k in range(4 if m else 0):  # point 0's positions, velocities, accelerations and effort lengths
            counts[k], p = body.count(p)
            p = (align(p, 8) if counts[k] else p) + 8 * counts[k]
        if counts[0] != j or counts[1] not in (0, j):
            return None
        arrays = ("positions", "velocities", "accelerations", "effort")
        spec = (
            *((f, "f8seq", c) for f, c in zip(arrays, counts, strict=True)),
            ("sec", "i4", 1),
            ("nanosec", "u4", 1),
        )
        at = _structs(body, first, m, spec)
        if at is None:
            return None
        sec, nanosec = body.gather(at["sec"], "i4")[:, 0], body.gather(at["nanosec"], "u4")[:, 0]
        if (nanosec >= NS).any():
            return None
        positions = body.gather(at["positions"], "f8", j) if j else np.zeros((m, 0))
        velocities = body.gather(at["velocities"], "f8", j) if counts[1] and m else None
        return stamp_ns, frame_id, tuple(names), sec + nanosec / 1e9, positions, velocities
    except (ValueError, IndexError, UnicodeDecodeError):
        return None


_FORMATS = {"u1": "u1", "i4": "<i4", "u4": "<u4", "f4": "<f4"}


def decode_flat(payloads: Sequence[bytes], spec: _Spec) -> np.ndarray | None:
    """Messages of one fixed layout (``spec``, every string and sequence of the length it
    says) as one structured array over their joined bytes, a field per spec entry (and
    ``NAME#`` for each length); None when their sizes differ or a length is not the spec's
    (decode them one by one with :func:`decode` then)."""
    fields, end = _struct_layout(0, spec)
    names: list[str] = []
    formats: list[str | tuple[str, tuple[int]]] = []
    offsets: list[int] = []
    for name, kind, n in spec:
        if kind in ("str", "f8seq"):
            names.append(name + "#")
            formats.append("<u4")
            offsets.append(4 + fields[name + "#"])
        fmt = f"S{n}" if kind == "str" else ("<f8", (n,)) if kind in ("f8", "f8seq") else _FORMATS[kind]
        names.append(name)
        formats.append(fmt)
        offsets.append(4 + fields[name])
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 4 + end})
    buf = b"".join(payloads)
    if not payloads or len(buf) != dtype.itemsize * len(payloads):
        return None
    rec = np.frombuffer(buf, dtype)
    for name, kind, n in spec:
        if kind in ("str", "f8seq") and not (rec[name + "#"] == n).all():
            return None
    return rec


def header_spec(payload: bytes) -> _Spec:
    """The fields of a leading ``std_msgs/Header`` with the frame id ``payload`` has."""
    fid_len = int(np.frombuffer(payload, "<u4", 1, 12)[0]) if len(payload) >= 16 else 0
    return (("sec", "i4", 1), ("nanosec", "u4", 1), ("frame_id", "str", fid_len))


def stamps_ns(rec: np.ndarray, sec: str = "sec", nanosec: str = "nanosec") -> np.ndarray:
    """Integer nanosecond stamps of a structured array's ``builtin_interfaces/Time`` fields."""
    return rec[sec].astype(np.int64) * NS + rec[nanosec]


def struct_end(spec: _Spec, pos: int = 0) -> int:
    """Where a struct of layout ``spec`` starting at ``pos`` of the CDR body ends."""
    return _struct_layout(pos, spec)[1]
