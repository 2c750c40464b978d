"""A take written as its frames arrive: the live recorder's file.

Frames are written as they arrive: log time = receive wall-clock ns (never less than the
previous frame's, should the clock step back), header stamp = device time. The file is
``TAKE.mcap.part`` until a clean close renames it; its open chunk is flushed every
``FLUSH_INTERVAL_S`` (also while no frame arrives), so a killed recorder loses at most that
much and ``demoreel recover`` restores the rest. A malformed datagram is counted and dropped,
never fatal.

**One body.** A take holds one person: the first body to send ``LOOKAHEAD + 1`` frames (3:
a single stray frame of another id does not decide it), or the one asked for; frames of other
bodies are counted and dropped.

**Device times decided with the frames around them.** A frame is written once the
``LOOKAHEAD`` frames after it have arrived (or ``FLUSH_INTERVAL_S`` has passed), so a frame
whose device time does not fit is told from one after which the times changed:

- a frame that does not follow the last one written (its time goes back, or jumps more than
  ``max_jump_s`` ahead) while the next frame does is a stray: dropped;
- a frame that follows the last one written but runs ahead of the next frames, which follow
  that last one too, is a stray as well (the issue's "first datagram at 2e9 s, then 88 good
  frames": the one frame goes, not the 88);
- when the next ``LOOKAHEAD`` frames agree with the frame and none of them follows the last
  one written, the sender's clock changed (a restart): the frames from here on are shifted
  to go on after the last one written, by their receive times, and the stop line says so.

Whoever wants to watch (the live view, a test) passes ``on_frame``: it is called with each
frame once it is written (:class:`Received`), and knows nothing of how the take is stored; it
must return at once (the live view puts the frame on a bounded queue). An observer that raises
is counted and detached: the recording goes on, written exactly as without one.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from demoreel.recorder.live.wire import Frame, Hello, Malformed, parse_datagram
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import MAX_GAP_S, NS, SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_CAMERA_FRAME, LAYOUTS, TRACKED
from demoreel.schemas.outputs import part_path_for
from demoreel.schemas.take import SKELETON_TOPIC, TakeMeta
from demoreel.schemas.writer import McapWriter

FLUSH_INTERVAL_S = 0.5  # half the 1 s budget, so a kill -9 never costs a frame older than 1 s
# A frame stamped further than this after the previous one is a sender's error, not a pause;
# the longest gap a take may hold (`demoreel.schemas.take.MAX_GAP_S`).
MAX_JUMP_S = MAX_GAP_S
# Frames after a frame that decide whether its device time fits (66 ms at 30 Hz).
LOOKAHEAD = 2
_META_KEYS = {f.name for f in dataclasses.fields(TakeMeta)} - {"source", "recorded_at"}
# A frame's right hand is tracked when these joints all are (the joints the cleaning reads).
HAND_JOINTS = ("WristRight", "HandRight", "ThumbRight")
_SHOWN_BODIES = 5  # other bodies' ids the stop line names
_CANDIDATES = 6  # bodies a tracker follows at once (Kinect v2): frames of more, before the choice, are others'


@dataclass(frozen=True)
class Received:
    """A frame as the take recorded it: ``frame``, its receive wall-clock ``recv_ns`` (the
    log time written) and ``index``, its position among the take's frames."""

    frame: Frame
    recv_ns: int
    index: int


@dataclass
class RecordStats:
    """What a recording took in.

    Attributes
    ----------
    path : the take
    frames : frames written
    malformed, late_hello : datagrams dropped as unreadable, and hellos after the first frame
    out_of_order, time_jump : frames dropped because their device time went back, or jumped
        far ahead, against the frames around them
    other_body, other_body_ids : frames of bodies other than the recorded one, and (the
        first few of) their ids
    body_id : the body recorded (None before the first frame)
    restarts : times the sender's clock changed under a run of frames; ``shift_ns`` the
        total shift then added to the later frames' device times
    reasons : why datagrams and frames were dropped, counted
    first_stamp_ns, last_stamp_ns : device times of the first and last frame written
    """

    path: Path
    frames: int = 0
    malformed: int = 0
    out_of_order: int = 0
    time_jump: int = 0
    other_body: int = 0
    other_body_ids: list[int] = field(default_factory=list)
    body_id: int | None = None
    restarts: int = 0
    shift_ns: int = 0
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
        return self.malformed + self.out_of_order + self.time_jump + self.late_hello + self.other_body

    @property
    def tracked_fraction(self) -> float | None:
        """The share of frames whose right hand is Tracked (None before the first frame)."""
        return self.tracked / self.frames if self.frames else None

    @property
    def span_s(self) -> float:
        """Device time from the first frame to the last, seconds."""
        first, last = self.first_stamp_ns, self.last_stamp_ns  # set together, by the first frame
        return 0.0 if first is None or last is None else (last - first) / 1e9

    def dropped_text(self) -> str:
        """What was dropped, and why, in words ("" when nothing)."""
        dropped = [f"{self.malformed} malformed datagrams"] if self.malformed else []
        if self.out_of_order:
            dropped.append(f"{self.out_of_order} frames whose device time went back against the frames around them")
        if self.time_jump:
            dropped.append(
                f"{self.time_jump} frames whose device time jumped implausibly far ahead of the frames around them"
            )
        if self.other_body:
            ids = ", ".join(map(str, self.other_body_ids)) + (
                " ..." if len(self.other_body_ids) >= _SHOWN_BODIES else ""
            )
            dropped.append(f"{self.other_body} frames of other bodies than body {self.body_id} (ids {ids})")
        if self.late_hello:
            dropped.append(f"{self.late_hello} hello after the first frame")
        if not dropped:
            return ""
        why = "; ".join(f"{n}x {r}" for r, n in self.reasons.most_common(3))
        return "dropped " + ", ".join(dropped) + (f" ({why})" if why else "")

    def summary(self) -> str:
        text = f"{self.path}: {self.frames} frames, {self.span_s:.2f} s"
        if self.frames:
            text += f", the right hand tracked in {100 * self.tracked / self.frames:.0f}% of them"
        if self.restarts:
            text += (
                f"; the sender's clock changed {self.restarts} time(s) under a run of frames (a restart): the frames "
                f"after it are shifted by {self.shift_ns / NS:+.3f} s in all, to follow on by their receive times"
            )
        if self.observer_errors:
            text += f"; the frame observer failed and was detached ({self.observer_error})"
        dropped = self.dropped_text()
        return text + (f"; {dropped}" if dropped else "")


@dataclass(frozen=True)
class _Pending:
    """A frame received and not yet decided: its device time (as received), receive time
    (wall clock, ns), when it arrived (monotonic s) and the frame."""

    stamp_ns: int
    recv_ns: int
    arrived_s: float
    frame: Frame


class LiveTake:
    """A take being written as frames arrive.

    Parameters
    ----------
    path : the final take; bytes go to ``path + ".part"`` until :meth:`close`
    meta : take metadata that wins over a sender's hello (None values are left to it)
    source : what the frames come from, for the ``take`` record
    max_jump_s : a frame further than this ahead of the frames around it does not fit
    body : the tracker body id to record; None: the first to send ``LOOKAHEAD + 1`` frames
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
        body: int | None = None,
        on_frame: Callable[[Received], None] | None = None,
        hello: dict | None = None,
    ) -> None:
        self.path = Path(path)
        self.part_path = part_path_for(self.path)
        # checked now: a value the file cannot hold would stop the recording at its first frame
        self._meta_cli = TakeMeta.options(meta or {})
        self._writer = McapWriter(self.path, temp_path=self.part_path, flush_interval_s=FLUSH_INTERVAL_S)
        self.hello: dict = dict(hello or {})  # what the sender's hello said, coerced
        self._source = source
        self._layout: str | None = None
        self._hand: list[int] = []
        self._last_log_ns = 0
        self._last_recv_ns = 0
        self._pending: deque[_Pending] = deque()
        self._candidates: dict[int, list[_Pending]] = {}  # per body, its frames before one is chosen
        self.max_jump_ns = round(max_jump_s * NS)
        self.stats = RecordStats(self.path, body_id=body)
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
        frame = _Pending(item.stamp_ns, int(recv_ns), time.monotonic(), item)
        if self.stats.body_id is None:
            if item.body_id in self._candidates or len(self._candidates) < _CANDIDATES:
                mine = self._candidates.setdefault(item.body_id, [])
                mine.append(frame)
                if len(mine) > LOOKAHEAD:
                    self._choose(item.body_id)
            else:
                self._other_body(item.body_id)
            return
        if item.body_id != self.stats.body_id:
            self._other_body(item.body_id)
            return
        self._pending.append(frame)
        while len(self._pending) > LOOKAHEAD:
            self._decide()

    def _other_body(self, body_id: int, frames: int = 1) -> None:
        self.stats.other_body += frames
        if body_id not in self.stats.other_body_ids and len(self.stats.other_body_ids) < _SHOWN_BODIES:
            self.stats.other_body_ids.append(body_id)

    def _choose(self, body_id: int | None = None) -> None:
        """The take's body: ``body_id``, or the one with the most frames so far (the first to
        appear of those with as many); the others' frames are dropped."""
        if not self._candidates:
            return
        if body_id is None:
            body_id = max(self._candidates, key=lambda b: len(self._candidates[b]))  # the first of the largest
        self.stats.body_id = body_id
        for other, frames in self._candidates.items():
            if other != body_id:
                self._other_body(other, len(frames))
        self._pending.extend(self._candidates[body_id])
        self._candidates = {}
        while len(self._pending) > LOOKAHEAD:
            self._decide()

    def _fits(self, a: int, b: int) -> bool:
        """Device time ``b`` can follow ``a`` in one take."""
        return a < b <= a + self.max_jump_ns

    def _decide(self) -> None:
        """Write or drop the oldest pending frame, by the last frame written and the pending
        frames after it (the rules of the module's docstring)."""
        first = self._pending.popleft()
        shift, last = self.stats.shift_ns, self.stats.last_stamp_ns
        t = first.stamp_ns + shift
        nxt = [p.stamp_ns + shift for p in self._pending]
        if last is None:
            # the first frame: a stray unless it fits what follows, or the frame after that
            if len(nxt) >= 2 and not self._fits(t, nxt[0]) and not self._fits(t, nxt[1]) and self._fits(nxt[0], nxt[1]):
                self._drop(
                    "time_jump" if t > nxt[0] else "out_of_order", "device time does not fit the frames after it"
                )
                return
        elif self._fits(last, t):
            ran_ahead = bool(nxt) and not self._fits(t, nxt[0]) and self._fits(last, nxt[0]) and nxt[0] < t
            if ran_ahead and (len(nxt) < 2 or not self._fits(t, nxt[1])):
                self._drop("time_jump", "device time ran ahead of the frames after it")
                return
        elif nxt and self._fits(last, nxt[0]):
            self._drop("out_of_order" if t <= last else "time_jump", self._why(t, last))
            return
        elif (
            len(nxt) >= LOOKAHEAD
            and self._fits(t, nxt[0])
            and self._fits(nxt[0], nxt[1])
            and not self._fits(last, nxt[1])
        ):
            # the frames after it agree with it and not with the take so far: a new time base
            gap = min(max(first.recv_ns - self._last_recv_ns, 1_000_000), self.max_jump_ns)
            self.stats.shift_ns += last + gap - t
            self.stats.restarts += 1
            t = last + gap
        else:
            self._drop("out_of_order" if t <= last else "time_jump", self._why(t, last))
            return
        self._write(first, t)

    def _write(self, p: _Pending, stamp_ns: int) -> None:
        item = p.frame
        frames = SkeletonFrames(
            stamp_ns=np.array([stamp_ns], np.int64),
            body_id=np.array([item.body_id], np.uint64),
            positions=item.positions[None],
            tracking_state=item.states[None],
            layout=item.layout,
            frame_id=KINECT_V2_CAMERA_FRAME,
        )
        # readers order messages by log time: a wall clock stepped back (NTP) must not reorder frames
        self._last_log_ns = max(p.recv_ns, self._last_log_ns)
        self._last_recv_ns = p.recv_ns
        self._writer.write(SKELETON_TOPIC, codec.encode_skeleton_frames(frames)[0], self._last_log_ns)
        self.stats.frames += 1
        self.stats.tracked += bool(self._hand) and bool((item.states[self._hand] == TRACKED).all())
        self.stats.last_stamp_ns = stamp_ns
        if self.stats.first_stamp_ns is None:
            self.stats.first_stamp_ns = stamp_ns
        if self.on_frame is not None:
            try:
                # as written: a restart's shift is in the device time the observer sees too
                written = item if stamp_ns == item.stamp_ns else dataclasses.replace(item, stamp_ns=stamp_ns)
                self.on_frame(Received(written, self._last_log_ns, self.stats.frames - 1))
            except Exception as err:  # a watcher's failure must never cost the take a frame
                self.stats.observer_errors += 1
                self.stats.observer_error = f"{err.__class__.__name__}: {err}"
                self.on_frame = None

    def tick(self) -> None:
        """Decide frames that have waited ``FLUSH_INTERVAL_S`` for the frames after them (a
        slow sender's), and flush the open chunk if it is due; call it when no datagram
        arrived."""
        waited = [f[0].arrived_s for f in self._candidates.values()]
        if waited and time.monotonic() - min(waited) >= FLUSH_INTERVAL_S:
            self._choose()
        while self._pending and time.monotonic() - self._pending[0].arrived_s >= FLUSH_INTERVAL_S:
            self._decide()
        self._writer.tick()

    def settle(self) -> int:
        """Decide every frame still waiting for the frames after it (the sender stopped);
        returns the frames written."""
        self._choose()
        while self._pending:
            self._decide()
        return self.stats.frames

    def flush(self) -> None:
        """Write out the pending frames and the open chunk now (before giving up on a failed
        recording)."""
        self.settle()
        self._writer.flush()

    def discard(self) -> RecordStats:
        """Drop a take that received no frame (an episode stopped before it began): nothing is
        left under either name. A take with frames (pending ones decided first) is never
        discarded: ``ValueError``."""
        if self.settle():
            raise ValueError(f"{self.path} has {self.stats.frames} frames: close it, never discard it")
        self._writer.abort()
        return self.stats

    def close(self) -> RecordStats:
        """Finish the file and rename ``.part`` to the take's name. ``InputError`` when no
        frame was written (the ``.part`` is removed: nothing was received to keep) or when a
        file appeared at the take's name meanwhile (the ``.part`` is kept, whole)."""
        if not self.settle():
            self._writer.abort()
            dropped = self.stats.dropped_text()
            raise InputError(
                self.path, "", f"no frame was received{f' ({dropped})' if dropped else ''}; no take written"
            )
        self._writer.close()
        return self.stats

    def _why(self, t: int, last: int) -> str:
        if t <= last:
            return "device time did not increase"
        return f"device time jumped more than {self.max_jump_ns / NS:g} s ahead"
