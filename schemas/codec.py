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


def _align(offset: int, n: int) -> int:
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
    o = _align(o + 4 + frame_id_len, 8)
    fields["body_id"] = ("<u8", 4 + o)
    o += 8
    fields["layout_len"] = ("<u4", 4 + o)
    fields["layout"] = (f"S{layout_len}", 4 + o + 4)
    o = _align(o + 4 + layout_len, 4)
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
        o = _align(12 + fid_len, 8) + 8
        lay_len = int(np.frombuffer(buf, "<u4", 1, o)[0])
        o = _align(o + 4 + lay_len, 4)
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
    o = _align(12 + frame_id_len, 8)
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
