"""A take: one demonstration as recorded, ``NAME.mcap``, written once and never modified.

Channels: ``/skeleton`` (``demoreel_msgs/SkeletonFrame``, one per tracker frame) and, for
synthetic takes, ``/ground_truth/pose`` (``geometry_msgs/PoseStamped``, robot frame ``base``).
Metadata: ``take`` (who, what, how), ``layout.<name>`` (joint names, JSON) and, for synthetic
takes, ``generator`` (its parameters, JSON).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import (
    MAX_POSITION_M,
    MAX_STAMP_NS,
    NS,
    PoseSeries,
    SkeletonFrames,
    valid_poses,
    within_position_bound,
)
from demoreel.schemas.errors import InputError, check_input_file, untrusted_json
from demoreel.schemas.layouts import INFERRED, NOT_TRACKED, RIGHT_ARM_JOINTS, TRACKED
from demoreel.schemas.reader import ChannelData, McapContents, read_mcap
from demoreel.schemas.writer import McapWriter

SKELETON_TOPIC = "/skeleton"
ROBOT_BASE_FRAME = "base"  # the ground truth's frame: Baxter's base
# Consecutive frames further apart than this are a gap worth a warning (Kinect v2: 33 ms).
GAP_S = 0.2
GROUND_TRUTH_TOPIC = "/ground_truth/pose"
MAX_FRAME_RATE = 1000.0  # Hz: a take's ``frame_rate`` is in (0, this]
# Chunks of a take written at once (importers, synth, recover): a bit flipped on disk costs
# the frames of one chunk, about 5 s of a Kinect take, for about 1% more bytes than 1 MiB
# chunks and no slower a read (bench/bench_chunks.py).
TAKE_CHUNK_SIZE = 64 << 10


@dataclass(frozen=True)
class TakeMeta:
    """The ``take`` metadata record. ``recorded_at`` is ISO 8601 UTC."""

    subject: str = "unknown"
    label: str = ""
    take: int = 1
    source: str = ""
    device: str = "kinect_v2"
    frame_rate: float = 30.0
    recorded_at: str = ""
    notes: str = ""

    def to_record(self) -> dict[str, str]:
        return {k: str(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def coerce(cls, values: Mapping[str, object]) -> tuple[dict[str, str | int | float], list[str]]:
        """The fields of ``values`` this record knows, converted to their types (``take`` an
        int, ``frame_rate`` a float, the rest text), and the names of those that would not
        convert or are out of range (:meth:`expected`); unknown keys are ignored. The one place
        a record's values become types: the reader, the recorder's hello and its options."""
        kinds = typing.get_type_hints(cls)
        out: dict[str, str | int | float] = {}
        bad: list[str] = []
        for name, kind in kinds.items():
            if name not in values:
                continue
            try:
                value: str | int | float = kind(values[name]) if kind in (int, float) else str(values[name])
                if isinstance(value, str):
                    value.encode("utf-8")  # a lone surrogate (from JSON or a command line) cannot be written
            except (TypeError, ValueError, OverflowError):
                bad.append(name)
                continue
            if (
                (isinstance(value, float) and not math.isfinite(value))
                or (isinstance(value, int) and abs(value) >= 2**63)
                or (name == "frame_rate" and isinstance(value, float) and not 0 < value <= MAX_FRAME_RATE)
            ):
                bad.append(name)
            else:
                out[name] = value
        return out, bad

    @classmethod
    def expected(cls, name: str) -> str:
        """What field ``name`` must be, in words."""
        if name == "frame_rate":
            return f"a frame rate in (0, {MAX_FRAME_RATE:g}] Hz"
        return {int: "an integer", float: "a finite number"}.get(typing.get_type_hints(cls)[name], "UTF-8 text")

    @classmethod
    def options(cls, values: Mapping[str, object]) -> dict[str, str | int | float]:
        """The fields a command line gives (None values left out), converted; ``InputError``
        naming the option (``--subject``) whose value the record cannot hold, checked before
        anything is written (a Latin-1 byte in a UTF-8 argv arrives as a lone surrogate)."""
        fields, bad = cls.coerce({k: v for k, v in values.items() if v is not None})
        if bad:
            raise InputError("command line", f"--{bad[0]}", f"must be {cls.expected(bad[0])}")
        return fields

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> TakeMeta:
        """The record as a file stores it; ``ValueError`` naming a field that does not convert."""
        fields, bad = cls.coerce(record)
        if bad:
            raise ValueError(f"take metadata {bad[0]} = {record[bad[0]]!r} is not {cls.expected(bad[0])}")
        return cls(**typing.cast(dict[str, typing.Any], fields))  # coerce gave each field its type


@dataclass(frozen=True)
class Take:
    """A take loaded into arrays.

    Attributes
    ----------
    path : the file
    skeleton : all frames of ``/skeleton``
    joint_names : the layout's joint names, index order
    log_time_ns : (N,) int64, MCAP log time of each frame
    meta : the ``take`` record
    ground_truth : ``/ground_truth/pose`` (robot frame ``base``, spanning the frames) or None
    generator : synthetic generator parameters or None
    metadata : every metadata record, raw
    """

    path: Path
    skeleton: SkeletonFrames
    joint_names: tuple[str, ...]
    log_time_ns: np.ndarray
    meta: TakeMeta
    ground_truth: PoseSeries | None
    generator: dict | None
    metadata: dict[str, dict[str, str]]

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    @property
    def time_s(self) -> np.ndarray:
        """(N,) float64 device time in seconds since the first frame."""
        st = self.skeleton.stamp_ns
        return (st - st[0]) / 1e9 if len(st) else np.zeros(0)


def write_take(
    path: str | Path,
    frames: SkeletonFrames,
    joint_names: tuple[str, ...] | list[str],
    meta: TakeMeta,
    *,
    log_time_ns: np.ndarray | None = None,
    ground_truth: PoseSeries | None = None,
    generator: dict | None = None,
    records: Mapping[str, Mapping[str, str]] | None = None,
) -> Path:
    """Write a complete take atomically (temporary name, then rename).

    ``log_time_ns`` defaults to the device stamps; ``records`` are further metadata records
    (an importer's ``import``: the source file's sha256 and how it was read).
    """
    log_time = frames.stamp_ns if log_time_ns is None else np.asarray(log_time_ns, np.int64)
    with McapWriter(path, chunk_size=TAKE_CHUNK_SIZE) as w:
        w.add_metadata("take", meta.to_record())
        w.add_metadata(f"layout.{frames.layout}", {"joints": json.dumps(list(joint_names))})
        if generator is not None:
            w.add_metadata("generator", {"params": json.dumps(generator, sort_keys=True)})
        for name, record in (records or {}).items():
            w.add_metadata(name, dict(record))
        w.add_channel(SKELETON_TOPIC, registry.SKELETON)
        streams = [(SKELETON_TOPIC, codec.encode_skeleton_frames(frames), log_time)]
        if ground_truth is not None:
            w.add_channel(GROUND_TRUTH_TOPIC, registry.POSE_STAMPED)
            gt_log = np.asarray(ground_truth.stamp_ns, np.int64) - frames.stamp_ns[0] + log_time[0]
            streams.append((GROUND_TRUTH_TOPIC, codec.encode_pose_series(ground_truth), gt_log))
        w.write_interleaved(streams)
    return Path(path)


def take_from_contents(contents: McapContents) -> Take:
    """Build a :class:`Take` from a read file; ``InputError`` naming the record or frame when
    it is not a take, or holds what no tracker writes (a file written by others is untrusted)."""
    path = contents.path
    sk = contents.channels.get(SKELETON_TOPIC)
    if sk is None or sk.typename != registry.SKELETON:
        raise InputError(path, "", f"not a take: no {SKELETON_TOPIC} channel of {registry.SKELETON}")
    if (sk.message_encoding, sk.schema_encoding) != ("cdr", "ros2msg"):
        raise InputError(
            path,
            SKELETON_TOPIC,
            f"encoded as {sk.message_encoding!r} with a {sk.schema_encoding!r} schema, not cdr/ros2msg",
        )
    check_definition(path, SKELETON_TOPIC, sk.typename, sk.definition)
    if not sk.payloads:
        raise InputError(path, SKELETON_TOPIC, "the take has no frames")
    try:
        frames = codec.decode_skeleton_frames(sk.payloads)
    except ValueError as err:
        raise InputError(path, f"{SKELETON_TOPIC} {err}".split(" has ")[0].split(" is ")[0], str(err)) from None
    _check_frames(path, frames)
    names = _layout_names(contents, frames)
    gt = contents.channels.get(GROUND_TRUTH_TOPIC)
    ground_truth = _ground_truth(path, gt, frames.stamp_ns) if gt and gt.payloads else None
    try:
        generator = contents.json_metadata("generator", "params")
    except ValueError:
        raise InputError(path, "metadata generator", "params is not JSON") from None
    if generator is not None and not isinstance(generator, dict):
        raise InputError(path, "metadata generator", "params is not a JSON object")
    try:
        meta = TakeMeta.from_record(contents.metadata.get("take", {}))
    except ValueError as err:
        raise InputError(path, "metadata take", str(err)) from None
    return Take(
        path=path,
        skeleton=frames,
        joint_names=names,
        log_time_ns=sk.log_time_ns,
        meta=meta,
        ground_truth=ground_truth,
        generator=generator,
        metadata=contents.metadata,
    )


def check_definition(path: str | Path, topic: str, typename: str, definition: str) -> None:
    """``InputError`` unless ``definition`` is this version's text of ``typename``: the
    messages are decoded with this version's layout, and another definition's fields differ."""
    if definition != registry.definition(typename):
        raise InputError(
            path,
            topic,
            f"{typename} was written with another definition than this demoreel's: not a file it can read",
        )


def _check_increasing(path: Path, where: str, stamp_ns: np.ndarray) -> None:
    """Device times strictly increase from 0 or later: every recorder and importer writes them
    so, and the stages (windows, slerp of the ground truth, the derived file's log times)
    rely on it."""
    before = np.flatnonzero((stamp_ns < 0) | (stamp_ns > MAX_STAMP_NS))
    if len(before):
        i = int(before[0])
        raise InputError(
            path, f"{where} {i}", f"its time {stamp_ns[i] / NS:.9f} s is outside 0 to {MAX_STAMP_NS // NS} s"
        )
    back = np.flatnonzero(np.diff(stamp_ns) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise InputError(
            path, f"{where} {i}", f"its time {stamp_ns[i] / 1e9:.9f} s does not follow {stamp_ns[i - 1] / 1e9:.9f} s"
        )


def _check_frames(path: Path, frames: SkeletonFrames) -> None:
    """Every position NaN (no data) or within ``MAX_POSITION_M``, every state 0/1/2, times
    increasing."""
    _check_increasing(path, f"{SKELETON_TOPIC} frame", frames.stamp_ns)
    bad_state = frames.tracking_state > TRACKED
    bad_pos = (~np.isnan(frames.positions) & ~within_position_bound(frames.positions)).any(axis=2)
    for bad, what in (
        (bad_pos, f"a joint position that is not a position (beyond {MAX_POSITION_M:g} m, inf)"),
        (bad_state, "a tracking state other than 0, 1, 2"),
    ):
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise InputError(path, f"{SKELETON_TOPIC} frame {i}", f"joint {j}: {what}")


def _layout_names(contents: McapContents, frames: SkeletonFrames) -> tuple[str, ...]:
    """The joint names of the frames' layout, from the ``layout.<name>`` metadata record."""
    path, record = contents.path, f"metadata layout.{frames.layout}"
    layout = contents.metadata.get(f"layout.{frames.layout}")
    if layout is None:
        raise InputError(path, "metadata", f"no joint names for layout {frames.layout!r}")
    try:
        names = untrusted_json(layout.get("joints", ""))
    except ValueError:
        raise InputError(path, record, "joints is not JSON") from None
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise InputError(path, record, "joints is not a list of distinct joint names")
    if len(names) != frames.positions.shape[1]:
        raise InputError(
            path,
            "metadata",
            f"layout {frames.layout!r} names {len(names)} joints, frames have {frames.positions.shape[1]}",
        )
    return tuple(names)


def _ground_truth(path: Path, channel: ChannelData, frame_stamp_ns: np.ndarray) -> PoseSeries:
    """``/ground_truth/pose`` decoded and checked: finite positions within bound, unit
    quaternions, the robot frame ``base``, and a pose at the stamp of every frame
    (``frame_stamp_ns``) from the first to where the truth ends (a truth of another take would
    measure an "accuracy" of nothing)."""
    if channel.typename != registry.POSE_STAMPED:
        raise InputError(path, GROUND_TRUTH_TOPIC, f"has type {channel.typename}, expected {registry.POSE_STAMPED}")
    check_definition(path, GROUND_TRUTH_TOPIC, channel.typename, channel.definition)
    try:
        gt = codec.decode_pose_series(channel.payloads)
    except ValueError as err:
        raise InputError(path, GROUND_TRUTH_TOPIC, str(err)) from None
    _check_increasing(path, f"{GROUND_TRUTH_TOPIC} message", gt.stamp_ns)
    if gt.frame_id != ROBOT_BASE_FRAME:
        raise InputError(path, GROUND_TRUTH_TOPIC, f"in frame {gt.frame_id!r}, not the robot's {ROBOT_BASE_FRAME!r}")
    # the truth is sampled at the frames' own stamps (the generator's, before it drops frames):
    # another take's truth is not, whatever its span; one cut short (a recovered take) still is
    first = int(frame_stamp_ns[0])
    inside = frame_stamp_ns[(frame_stamp_ns >= gt.stamp_ns[0]) & (frame_stamp_ns <= gt.stamp_ns[-1])]
    if not gt.stamp_ns[0] <= first <= gt.stamp_ns[-1] or not np.isin(inside, gt.stamp_ns).all():
        raise InputError(
            path,
            GROUND_TRUTH_TOPIC,
            f"its poses ({gt.stamp_ns[0] / NS:.3f} to {gt.stamp_ns[-1] / NS:.3f} s) are not at the stamps of the "
            f"take's frames ({first / NS:.3f} to {frame_stamp_ns[-1] / NS:.3f} s): the ground truth of another take",
        )
    bad = ~valid_poses(gt.position, gt.quat_xyzw)
    if bad.any():
        raise InputError(
            path,
            f"{GROUND_TRUTH_TOPIC} message {int(np.flatnonzero(bad)[0])}",
            "not a pose (a position beyond bound or a quaternion not of unit length)",
        )
    return gt


def read_take(path: str | Path) -> Take:
    """Load a take into arrays (bulk CDR decode, no per-frame deserialiser)."""
    return take_from_contents(read_mcap(path, topics=[SKELETON_TOPIC, GROUND_TRUTH_TOPIC]))


def tracking_fractions(tracking_state: np.ndarray, joint_names: Sequence[str]) -> dict[str, dict[str, float]]:
    """Per right-arm joint present in ``joint_names``: fraction of (N,) frames in each state."""
    out = {}
    n = max(len(tracking_state), 1)
    for name in RIGHT_ARM_JOINTS:
        if name not in joint_names:
            continue
        counts = np.bincount(tracking_state[:, list(joint_names).index(name)], minlength=3)
        out[name] = {
            "tracked": round(counts[TRACKED] / n, 6),
            "inferred": round(counts[INFERRED] / n, 6),
            "not_tracked": round(counts[NOT_TRACKED] / n, 6),
        }
    return out


def frame_gaps(stamp_s: np.ndarray, gap_s: float = GAP_S) -> list[dict]:
    """Gaps between consecutive (N,) frame times (seconds) longer than ``gap_s``."""
    d = np.diff(stamp_s)
    idx = np.flatnonzero(d > gap_s)
    return [
        {
            "after_frame": int(i),
            "from_s": round(float(stamp_s[i]), 6),
            "to_s": round(float(stamp_s[i + 1]), 6),
            "length_s": round(float(d[i]), 6),
        }
        for i in idx
    ]


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes (provenance of derived files); ``InputError`` for anything
    but a regular file."""
    check_input_file(path)
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
