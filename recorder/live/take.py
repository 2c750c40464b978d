"""A take written as its frames arrive: the live recorder's file.

Frames are written as they arrive: log time = receive wall-clock ns (never less than the
previous frame's, should the clock step back), header stamp = device time. The file is
``TAKE.mcap.part`` until a clean close renames it; its open chunk is flushed every
``FLUSH_INTERVAL_S`` (also while no frame arrives), so a killed recorder loses at most that
much and ``demoreel recover`` restores the rest. A malformed datagram or a frame whose device
time does not increase is counted and dropped, never fatal.

Whoever wants to watch (the live view, a test) passes ``on_frame``: it is called with each
frame once it is written (:class:`Received`), and knows nothing of how the take is stored; it
must return at once (the live view puts the frame on a bounded queue). An observer that raises
is counted and detached: the recording goes on, written exactly as without one.
"""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from demoreel.recorder.live.wire import Frame, Hello, Malformed, parse_datagram
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import NS, SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2, KINECT_V2_CAMERA_FRAME, LAYOUTS, TRACKED
from demoreel.schemas.take import SKELETON_TOPIC, TakeMeta
from demoreel.schemas.writer import McapWriter

FLUSH_INTERVAL_S = 0.5  # half the 1 s budget, so a kill -9 never costs a frame older than 1 s
# A frame stamped further than this after the previous one is a sender's error, not a pause.
MAX_JUMP_S = 60.0
_META_KEYS = {f.name for f in dataclasses.fields(TakeMeta)} - {"source", "recorded_at"}
# A frame's right hand is tracked when these joints all are (the joints the cleaning reads).
HAND_JOINTS = ("WristRight", "HandRight", "ThumbRight")


@dataclass(frozen=True)
class Received:
    """A frame as the take recorded it: ``frame``, its receive wall-clock ``recv_ns`` (the
    log time written) and ``index``, its position among the take's frames."""

    frame: Frame
    recv_ns: int
    index: int


@dataclass
class RecordStats:
    """What a recording took in."""

    path: Path
    frames: int = 0
    malformed: int = 0
    out_of_order: int = 0
    time_jump: int = 0
    late_hello: int = 0
    observer_errors: int = 0
    observer_error: str = ""
    reasons: Counter = field(default_factory=Counter)
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    tracked: int = 0  # frames whose right hand (HAND_JOINTS) is Tracked

    @property
    def dropped(self) -> int:
        """Datagrams and frames dropped, for every reason."""
        return self.malformed + self.out_of_order + self.time_jump + self.late_hello

    @property
    def tracked_fraction(self) -> float | None:
        """The share of frames whose right hand is Tracked (None before the first frame)."""
        return self.tracked / self.frames if self.frames else None

    @property
    def span_s(self) -> float:
        """Device time from the first frame to the last, seconds."""
        first, last = self.first_stamp_ns, self.last_stamp_ns  # set together, by the first frame
        return 0.0 if first is None or last is None else (last - first) / 1e9

    def summary(self) -> str:
        text = f"{self.path}: {self.frames} frames, {self.span_s:.2f} s"
        if self.frames:
            text += f", the right hand tracked in {100 * self.tracked / self.frames:.0f}% of them"
        dropped = [f"{self.malformed} malformed datagrams"] if self.malformed else []
        if self.out_of_order:
            dropped.append(f"{self.out_of_order} frames whose device time did not increase")
        if self.time_jump:
            dropped.append(f"{self.time_jump} frames whose device time jumped implausibly far ahead")
        if self.late_hello:
            dropped.append(f"{self.late_hello} hello after the first frame")
        if self.observer_errors:
            text += f"; the frame observer failed and was detached ({self.observer_error})"
        if dropped:
            why = "; ".join(f"{n}x {r}" for r, n in self.reasons.most_common(3))
            text += "; dropped " + ", ".join(dropped) + (f" ({why})" if why else "")
        return text


class LiveTake:
    """A take being written as frames arrive.

    Parameters
    ----------
    path : the final take; bytes go to ``path + ".part"`` until :meth:`close`
    meta : take metadata that wins over a sender's hello (None values are left to it)
    source : what the frames come from, for the ``take`` record
    max_jump_s : a frame stamped more than this after the previous one is dropped
    on_frame : called with each frame written (:class:`Received`); must return at once
    hello : a sender's hello already received (the episodes of a session share the first)
    """

    def __init__(
        self,
        path: str | Path,
        meta: dict | None = None,
        *,
        source: str = "udp",
        max_jump_s: float = MAX_JUMP_S,
        on_frame: Callable[[Received], None] | None = None,
        hello: dict | None = None,
    ) -> None:
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + ".part")
        self._meta_cli, bad = TakeMeta.coerce({k: v for k, v in (meta or {}).items() if v is not None})
        if bad:  # checked now: a value the file cannot hold would stop the recording at its first frame
            raise InputError("command line", f"--{bad[0]}", f"must be {TakeMeta.expected(bad[0])}")
        self._writer = McapWriter(self.path, temp_path=self.part_path, flush_interval_s=FLUSH_INTERVAL_S)
        self.hello: dict = dict(hello or {})  # what the sender's hello said, coerced
        self._source = source
        self._layout: str | None = None
        self._hand: list[int] = []
        self._last_log_ns = 0
        self.max_jump_ns = round(max_jump_s * NS)
        self.stats = RecordStats(self.path)
        self.on_frame = on_frame

    def _start(self, layout: str) -> None:
        """Write the take and layout records and the channel: before the first frame."""
        fields = {
            "source": self._source,
            "device": "kinect_v2",
            "frame_rate": 30.0,
            "recorded_at": datetime.now(UTC).isoformat(timespec="milliseconds"),
            **self.hello,
            **self._meta_cli,
        }
        meta = TakeMeta(**{k: v for k, v in fields.items() if k in _META_KEYS | {"source", "recorded_at"}})
        self._writer.add_metadata("take", meta.to_record())
        self._writer.add_metadata(f"layout.{layout}", {"joints": json.dumps(list(LAYOUTS[layout]))})
        self._writer.add_channel(SKELETON_TOPIC, registry.SKELETON)
        self._layout = layout
        self._hand = [i for i, name in enumerate(LAYOUTS[layout]) if name in HAND_JOINTS]

    def _drop(self, kind: str, reason: str) -> None:
        setattr(self.stats, kind, getattr(self.stats, kind) + 1)
        self.stats.reasons[reason] += 1

    def receive(self, data: bytes, recv_ns: int) -> None:
        """Handle one datagram received at wall-clock ``recv_ns``."""
        try:
            item = parse_datagram(data)
        except Malformed as err:
            self._drop("malformed", str(err))
            return
        if isinstance(item, Hello):
            if self._layout is None:
                self.hello.update(TakeMeta.coerce(item.meta)[0])  # a wrong value is dropped, not fatal
            else:
                self._drop("late_hello", "hello after the first frame")
            return
        if self._layout is None:
            self._start(item.layout)
        elif item.layout != self._layout:
            self._drop("malformed", f"layout {item.layout} in a {self._layout} take")
            return
        last = self.stats.last_stamp_ns
        if last is not None and item.stamp_ns <= last:
            self._drop("out_of_order", "device time did not increase")
            return
        if last is not None and item.stamp_ns - last > self.max_jump_ns:
            # adopting it would make every later real frame "go back": drop it instead
            self._drop("time_jump", f"device time jumped more than {self.max_jump_ns / NS:g} s ahead")
            return
        frames = SkeletonFrames(
            stamp_ns=np.array([item.stamp_ns], np.int64),
            body_id=np.array([item.body_id], np.uint64),
            positions=item.positions[None],
            tracking_state=item.states[None],
            layout=item.layout,
            frame_id=KINECT_V2_CAMERA_FRAME,
        )
        # readers order messages by log time: a wall clock stepped back (NTP) must not reorder frames
        self._last_log_ns = max(int(recv_ns), self._last_log_ns)
        self._writer.write(SKELETON_TOPIC, codec.encode_skeleton_frames(frames)[0], self._last_log_ns)
        self.stats.frames += 1
        self.stats.tracked += bool(self._hand) and bool((item.states[self._hand] == TRACKED).all())
        self.stats.last_stamp_ns = item.stamp_ns
        if self.stats.first_stamp_ns is None:
            self.stats.first_stamp_ns = item.stamp_ns
        if self.on_frame is not None:
            try:
                self.on_frame(Received(item, self._last_log_ns, self.stats.frames - 1))
            except Exception as err:  # a watcher's failure must never cost the take a frame
                self.stats.observer_errors += 1
                self.stats.observer_error = f"{err.__class__.__name__}: {err}"
                self.on_frame = None

    def tick(self) -> None:
        """Flush the open chunk if it is due; call it when no datagram arrived."""
        self._writer.tick()

    def flush(self) -> None:
        """Write out the open chunk now (before giving up on a failed recording)."""
        self._writer.flush()

    def discard(self) -> RecordStats:
        """Drop a take that received no frame (an episode stopped before it began): nothing is
        left under either name. A take with frames is never discarded: ``ValueError``."""
        if self.stats.frames:
            raise ValueError(f"{self.path} has {self.stats.frames} frames: close it, never discard it")
        self._writer.abort()
        return self.stats

    def close(self) -> RecordStats:
        """Finish the file and rename ``.part`` to the take's name."""
        if self._layout is None:
            self._start(KINECT_V2)  # an empty take, still self-describing
        self._writer.close()
        return self.stats
