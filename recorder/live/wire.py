"""Live recording: body-tracker frames over UDP, one JSON object per datagram, into a take.

Wire format (README, "record"), UTF-8 JSON, one object per datagram:

- frame: ``{"t": 12.345, "body": 7, "layout": "kinect_v2", "joints": [[x, y, z], ...],
  "states": [2, ...]}`` — device time as ``"t"`` (seconds, float) or ``"ticks"`` (Kinect 100 ns
  ticks, integer); ``joints`` one ``[x, y, z]`` per joint of the layout in metres, camera frame,
  ``null`` for a joint without a position (its state must then be 0); ``states`` optional
  (default all 2 Tracked); ``body`` optional (default 0); ``layout`` optional (default
  ``kinect_v2``).
- hello (optional, before the first frame): ``{"type": "hello", "subject": ..., "label": ...,
  "take": 3, "notes": ..., "device": ..., "frame_rate": 30}`` — take metadata; the recorder's
  own options win over it.

Frames are written as they arrive: log time = receive wall-clock ns (never less than the
previous frame's, should the clock step back), header stamp = device time. The file is ``TAKE.mcap.part`` until a clean close renames it; its open chunk is flushed
every ``FLUSH_INTERVAL_S`` (also while no frame arrives), so a killed recorder loses at most
that much and ``demoreel recover`` restores the rest. A malformed datagram or a frame whose
device time does not increase is counted and dropped, never fatal.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import socket
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import MAX_POSITION_M, MAX_STAMP_NS, NS, SkeletonFrames, within_position_bound
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2, KINECT_V2_CAMERA_FRAME, LAYOUTS, NOT_TRACKED, TRACKED
from demoreel.schemas.reader import McapWriter
from demoreel.schemas.take import SKELETON_TOPIC, TakeMeta

FLUSH_INTERVAL_S = 0.5  # half the 1 s budget, so a kill -9 never costs a frame older than 1 s
POLL_S = 0.2  # socket timeout: the flush timer fires even when no datagram arrives
MAX_DATAGRAM = 65_507
# A frame stamped further than this after the previous one is a sender's error, not a pause.
MAX_JUMP_S = 60.0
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
        if not isinstance(ticks, int) or isinstance(ticks, bool) or not abs(ticks * 100) <= MAX_STAMP_NS:
            raise Malformed(f'"ticks" must be an integer within +-{MAX_STAMP_NS // 100}')
        stamp_ns = ticks * 100
    else:
        t = obj["t"]
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not abs(t) <= MAX_STAMP_NS / NS:
            raise Malformed(f'"t" must be a number of seconds within +-{MAX_STAMP_NS // NS}')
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


@dataclass
class RecordStats:
    """What a recording took in."""

    path: Path
    frames: int = 0
    malformed: int = 0
    out_of_order: int = 0
    time_jump: int = 0
    late_hello: int = 0
    reasons: Counter = field(default_factory=Counter)
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None

    def summary(self) -> str:
        span = 0.0 if self.first_stamp_ns is None else (self.last_stamp_ns - self.first_stamp_ns) / 1e9
        text = f"{self.path}: {self.frames} frames, {span:.2f} s"
        dropped = [f"{self.malformed} malformed datagrams"] if self.malformed else []
        if self.out_of_order:
            dropped.append(f"{self.out_of_order} frames whose device time did not increase")
        if self.time_jump:
            dropped.append(f"{self.time_jump} frames whose device time jumped implausibly far ahead")
        if self.late_hello:
            dropped.append(f"{self.late_hello} hello after the first frame")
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
    """

    def __init__(
        self, path: str | Path, meta: dict | None = None, *, source: str = "udp", max_jump_s: float = MAX_JUMP_S
    ) -> None:
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + ".part")
        self._meta_cli, bad = TakeMeta.coerce({k: v for k, v in (meta or {}).items() if v is not None})
        if bad:  # checked now: a value the file cannot hold would stop the recording at its first frame
            raise InputError("command line", f"--{bad[0]}", f"must be {TakeMeta.expected(bad[0])}")
        self._writer = McapWriter(self.path, temp_path=self.part_path, flush_interval_s=FLUSH_INTERVAL_S)
        self._meta_hello: dict = {}
        self._source = source
        self._layout: str | None = None
        self._last_log_ns = 0
        self.max_jump_ns = round(max_jump_s * NS)
        self.stats = RecordStats(self.path)

    def _start(self, layout: str) -> None:
        """Write the take and layout records and the channel: before the first frame."""
        fields = {
            "source": self._source,
            "device": "kinect_v2",
            "frame_rate": 30.0,
            "recorded_at": datetime.now(UTC).isoformat(timespec="milliseconds"),
            **self._meta_hello,
            **self._meta_cli,
        }
        meta = TakeMeta(**{k: v for k, v in fields.items() if k in _META_KEYS | {"source", "recorded_at"}})
        self._writer.add_metadata("take", meta.to_record())
        self._writer.add_metadata(f"layout.{layout}", {"joints": json.dumps(list(LAYOUTS[layout]))})
        self._writer.add_channel(SKELETON_TOPIC, registry.SKELETON)
        self._layout = layout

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
                self._meta_hello.update(TakeMeta.coerce(item.meta)[0])  # a wrong value is dropped, not fatal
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
        self.stats.last_stamp_ns = item.stamp_ns
        if self.stats.first_stamp_ns is None:
            self.stats.first_stamp_ns = item.stamp_ns

    def tick(self) -> None:
        """Flush the open chunk if it is due; call it when no datagram arrived."""
        self._writer.tick()

    def flush(self) -> None:
        """Write out the open chunk now (before giving up on a failed recording)."""
        self._writer.flush()

    def close(self) -> RecordStats:
        """Finish the file and rename ``.part`` to the take's name."""
        if self._layout is None:
            self._start(KINECT_V2)  # an empty take, still self-describing
        self._writer.close()
        return self.stats


def record_udp(
    host: str,
    port: int,
    path: str | Path,
    meta: dict | None = None,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    on_listening: Callable[[tuple[str, int]], None] | None = None,
    max_jump_s: float = MAX_JUMP_S,
) -> RecordStats:
    """Receive frames on ``host:port`` into the take ``path`` until ``should_stop()``.

    ``on_listening`` gets the bound address (port 0 asks the OS for one); a frame stamped more
    than ``max_jump_s`` after the previous one is dropped. Returns the stats once the take is
    closed and renamed.
    """
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        try:
            sock.bind((host, port))
        except OSError as err:
            raise InputError(f"{host}:{port}", "", f"cannot listen: {err.strerror or err}") from None
        sock.settimeout(POLL_S)
        bound = sock.getsockname()[:2]
        take = LiveTake(path, meta, source=f"udp {bound[0]}:{bound[1]}", max_jump_s=max_jump_s)
        try:
            if on_listening is not None:
                on_listening(bound)
            while not should_stop():
                try:
                    data = sock.recv(MAX_DATAGRAM)
                except TimeoutError:
                    take.tick()
                    continue
                except InterruptedError:
                    continue
                take.receive(data, time.time_ns())
        except KeyboardInterrupt:
            pass  # Ctrl-C in a library caller: a clean close, like the CLI's signal handlers
        except BaseException:
            # a failure of the recorder itself (a full disk): keep the .part for `demoreel recover`
            with contextlib.suppress(OSError):
                take.flush()
            raise
        return take.close()
    finally:
        sock.close()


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


def send_frames(
    frames: SkeletonFrames,
    host: str,
    port: int,
    *,
    speed: float = 1.0,
    hello: dict | None = None,
    on_sent: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> int:
    """Send frames in real time (device time / ``speed``) to ``host:port``; returns frames sent.

    ``on_sent(stamp_ns, sent_wall_ns)`` is called after each frame: the sender's log.
    """
    datagrams = frame_datagrams(frames)
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    except (OSError, UnicodeError) as err:
        raise InputError(f"{host}:{port}", "", f"cannot send there: {getattr(err, 'strerror', None) or err}") from None
    sock = socket.socket(family, kind, proto)
    try:
        if hello is not None:
            _send(sock, json.dumps({"type": "hello", **hello}).encode(), address, host, port)
        offset_s = (frames.stamp_ns - frames.stamp_ns[0]) / NS / speed
        start = time.monotonic()
        sent = 0
        for i, data in enumerate(datagrams):
            if should_stop():
                break
            delay = start + offset_s[i] - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            _send(sock, data, address, host, port)
            sent += 1
            if on_sent is not None:
                on_sent(int(frames.stamp_ns[i]), time.time_ns())
        return sent
    finally:
        sock.close()


def _send(sock: socket.socket, data: bytes, address, host: str, port: int) -> None:
    try:
        sock.sendto(data, address)
    except OSError as err:
        raise InputError(f"{host}:{port}", "", f"cannot send there: {err.strerror or err}") from None
