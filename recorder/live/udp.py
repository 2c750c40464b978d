"""UDP at both ends: the recorder's socket loop into a :class:`~demoreel.recorder.live.take.LiveTake`,
and a sender that plays frames in real time."""

from __future__ import annotations

import collections
import contextlib
import json
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from demoreel.recorder.live.take import MAX_JUMP_S, LiveTake, Received, RecordStats
from demoreel.recorder.live.wire import frame_datagrams
from demoreel.schemas.arrays import NS, SkeletonFrames
from demoreel.schemas.errors import InputError

POLL_S = 0.2  # socket timeout: the flush timer fires even when no datagram arrives
MAX_DATAGRAM = 65_507
STATUS_S = 0.5  # how often a recording's live status is given, seconds (also while nothing arrives)
RATE_WINDOW_S = 2.0  # the frame rate is measured over about this much of the last wall time


@dataclass(frozen=True)
class LiveStatus:
    """A recording so far, for a live display: frames received, the frame rate over the last
    :data:`RATE_WINDOW_S` (Hz, by receive time), the share of frames whose right hand is
    Tracked (None before the first frame), datagrams and frames dropped, and the seconds
    since it started listening."""

    frames: int
    frame_rate_hz: float
    tracked_fraction: float | None
    dropped: int
    elapsed_s: float

    def line(self) -> str:
        tracked = "-" if self.tracked_fraction is None else f"{100 * self.tracked_fraction:.0f}%"
        return (
            f"{self.frames} frames, {self.frame_rate_hz:.1f} frames/s, right hand tracked {tracked}, "
            f"{self.dropped} dropped"
        )


class _Status:
    """:class:`LiveStatus` every :data:`STATUS_S` from the stats a take keeps."""

    def __init__(self, stats: RecordStats, on_status: Callable[[LiveStatus], None]) -> None:
        self.stats, self.on_status = stats, on_status
        self.start = self.last = time.monotonic()
        self.samples: collections.deque[tuple[float, int]] = collections.deque([(self.start, 0)])

    def tick(self) -> None:
        now = time.monotonic()
        if now - self.last < STATUS_S:
            return
        self.last = now
        self.samples.append((now, self.stats.frames))
        while len(self.samples) > 2 and now - self.samples[1][0] >= RATE_WINDOW_S:
            self.samples.popleft()
        (t0, n0), s = self.samples[0], self.stats
        rate = (s.frames - n0) / (now - t0) if now > t0 else 0.0
        self.on_status(LiveStatus(s.frames, rate, s.tracked_fraction, s.dropped, now - self.start))


def bind_udp(host: str, port: int) -> tuple[socket.socket, tuple[str, int]]:
    """A UDP socket bound to ``host:port`` (port 0: any free one) with a large receive buffer
    and the poll timeout, and the address it got; ``InputError`` when it cannot listen there."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise InputError(f"{host}:{port}", "", f"cannot listen: {err.strerror or err}") from None
    sock.settimeout(POLL_S)
    return sock, sock.getsockname()[:2]


def record_udp(
    host: str,
    port: int,
    path: str | Path,
    meta: dict | None = None,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    on_listening: Callable[[tuple[str, int]], None] | None = None,
    max_jump_s: float = MAX_JUMP_S,
    body: int | None = None,
    on_frame: Callable[[Received], None] | None = None,
    on_status: Callable[[LiveStatus], None] | None = None,
) -> RecordStats:
    """Receive frames on ``host:port`` into the take ``path`` until ``should_stop()``.

    ``on_listening`` gets the bound address (port 0 asks the OS for one); a frame stamped more
    than ``max_jump_s`` away from the frames around it is dropped; ``body``: the tracker body
    to record (default the first frame's); ``on_frame`` sees each frame written
    (:class:`~demoreel.recorder.live.take.LiveTake`); ``on_status`` a :class:`LiveStatus`
    every :data:`STATUS_S`, whether frames arrive or not (a live display). Returns the stats
    once the take is closed and renamed; ``InputError`` when no frame came (no take is
    written).
    """
    sock, bound = bind_udp(host, port)
    try:
        take = LiveTake(
            path, meta, source=f"udp {bound[0]}:{bound[1]}", max_jump_s=max_jump_s, body=body, on_frame=on_frame
        )
        status = _Status(take.stats, on_status) if on_status is not None else None
        try:
            if on_listening is not None:
                on_listening(bound)
            while not should_stop():
                if status is not None:
                    status.tick()
                try:
                    data = sock.recv(MAX_DATAGRAM)
                except TimeoutError:
                    take.tick()
                    continue
                except InterruptedError:
                    continue
                take.receive(data, time.time_ns())
            _drain(sock, take)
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


def _drain(sock: socket.socket, take: LiveTake) -> None:
    """Take in the datagrams already received when the recording is told to stop: a stop
    that comes while the recorder is behind (a slow disk, a live view starting) must not cost
    the frames the sender has already sent."""
    sock.settimeout(0.0)
    while True:
        try:
            data = sock.recv(MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return
        take.receive(data, time.time_ns())


def send_frames(
    frames: SkeletonFrames,
    host: str,
    port: int,
    *,
    speed: float = 1.0,
    hello: dict | None = None,
    on_sent: Callable[[int, int], object] | None = None,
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


def _send(sock: socket.socket, data: bytes, address: tuple[object, ...], host: str, port: int) -> None:
    try:
        sock.sendto(data, address)
    except OSError as err:
        raise InputError(f"{host}:{port}", "", f"cannot send there: {err.strerror or err}") from None
