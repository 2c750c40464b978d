"""Episodes: one recording session on one socket, one take per episode.

:func:`record_episodes` records ``count`` takes ``DIR/LABEL-001.mcap``, ``LABEL-002.mcap``, …
Each episode is its own :class:`~demoreel.recorder.live.take.LiveTake`, finished and renamed
the moment the episode ends, so every finished take is safe on disk whatever happens to the
next one. An episode lasts ``episode_s`` seconds of wall-clock time, or until a command ends
it; between episodes, ``reset_s`` seconds in which frames are not recorded (the demonstrator
goes back to the start), counted and dropped.

Commands (:data:`END`, :data:`RERECORD`, :data:`STOP`) come from ``command()``, polled
between datagrams (the CLI maps keys of a terminal to them):

- END: end the episode now (during a reset: start the next episode now);
- RERECORD: record the last episode again. Its take, the one in progress or the one just
  finished, is finished as usual and moved to ``DIR/.rejected/`` (never deleted: a take is
  never thrown away by a keystroke; the hidden folder keeps it out of ``demoreel reprocess``);
- STOP: finish the episode in progress and stop the session.

An episode in which no frame arrived leaves no file, and its number is recorded again.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from demoreel.recorder.live.take import MAX_JUMP_S, LiveTake, Received, RecordStats
from demoreel.recorder.live.udp import MAX_DATAGRAM, POLL_S, bind_udp
from demoreel.schemas.outputs import TAKE, check_output

END, RERECORD, STOP = "end", "rerecord", "stop"
REJECTED_DIR = ".rejected"


def episode_path(out_dir: Path, label: str, number: int) -> Path:
    """``DIR/LABEL-NNN.mcap`` (three digits, more past 999)."""
    return Path(out_dir) / f"{label}-{number:03d}.mcap"


@dataclass(frozen=True)
class EpisodeEvent:
    """Something the session did: ``kind`` is ``listening``, ``start``, ``end``, ``empty``
    (stopped or sent back before its first frame: no file), ``rejected``, ``reset`` or
    ``stop``; ``number`` the episode; ``path`` its take (for ``rejected``, where it went);
    ``stats`` the take's (``end``)."""

    kind: str
    number: int = 0
    path: Path | None = None
    stats: RecordStats | None = None
    address: tuple[str, int] | None = None


@dataclass
class SessionStats:
    """The session: takes kept, takes moved to ``.rejected/``, frames dropped between episodes."""

    takes: list[Path] = field(default_factory=list)
    rejected: list[Path] = field(default_factory=list)
    between_episodes: int = 0


def _reject(path: Path) -> Path:
    """Move a finished take into ``DIR/.rejected/`` under a name not yet there."""
    folder = path.parent / REJECTED_DIR
    folder.mkdir(exist_ok=True)
    stem = path.name.removesuffix(".mcap")
    n = 1
    while (folder / f"{stem}.{n}.mcap").exists():
        n += 1
    target = folder / f"{stem}.{n}.mcap"
    os.rename(path, target)  # same folder tree: never a copy, never over a file
    return target


def record_episodes(
    host: str,
    port: int,
    out_dir: str | Path,
    label: str,
    count: int,
    meta: dict | None = None,
    *,
    episode_s: float,
    reset_s: float,
    command: Callable[[], str | None] = lambda: None,
    should_stop: Callable[[], bool] = lambda: False,
    on_event: Callable[[EpisodeEvent], None] = lambda e: None,
    observer: Callable[[Path, int], Callable[[Received], None] | None] = lambda p, n: None,
    max_jump_s: float = MAX_JUMP_S,
    first: int = 1,
    body: int | None = None,
) -> SessionStats:
    """Record episodes ``first .. first + count - 1`` into ``out_dir`` (see the module).

    ``observer(path, number)`` gives each episode's ``on_frame`` hook (the live view), called
    before the episode starts; ``on_event`` hears what happens. Every take's name is checked
    before anything is recorded (never over a take or another run's ``.part``). ``body``: the
    tracker body every episode records (default each episode's first, :class:`LiveTake`).
    """
    out_dir = Path(out_dir)
    last = first + count - 1
    for n in range(first, last + 1):
        path = episode_path(out_dir, label, n)
        check_output(path, TAKE)  # and its .part: another run's, or what a killed one left
    stats = SessionStats()
    sock, bound = bind_udp(host, port)
    stopped = False
    hello: dict = {}

    def drain(into: LiveTake) -> None:
        """The datagrams already waiting on the socket, into the take."""
        sock.setblocking(False)
        try:
            while True:
                try:
                    into.receive(sock.recv(MAX_DATAGRAM), time.time_ns())
                except (BlockingIOError, InterruptedError):
                    return
        finally:
            sock.settimeout(POLL_S)

    def receive(until: float, into: LiveTake | None) -> str | None:
        """Datagrams into ``into`` (or dropped) until ``until`` or a command."""
        nonlocal stopped
        while True:
            cmd = command()
            if should_stop():
                stopped = True
                if into is not None:  # what the sender sent before the stop belongs to the episode
                    drain(into)
                return STOP
            if cmd is not None:
                if into is not None:  # what arrived before the key belongs to the episode
                    drain(into)
                return cmd
            left = until - time.monotonic()
            if left <= 0:
                return None
            sock.settimeout(min(POLL_S, left))
            try:
                data = sock.recv(MAX_DATAGRAM)
            except TimeoutError:
                if into is not None:
                    into.tick()
                continue
            except InterruptedError:
                continue
            if into is None:
                stats.between_episodes += 1
            else:
                into.receive(data, time.time_ns())

    try:
        on_event(EpisodeEvent("listening", address=bound))
        n = first
        while n <= last and not stopped:
            path = episode_path(out_dir, label, n)
            take = LiveTake(
                path,
                {**(meta or {}), "label": label, "take": n},
                source=f"udp {bound[0]}:{bound[1]}",
                max_jump_s=max_jump_s,
                body=body,
                on_frame=observer(path, n),
                hello=hello,
            )
            on_event(EpisodeEvent("start", n, path))
            try:
                cmd = receive(time.monotonic() + episode_s, take)
            except BaseException:
                take.flush()  # keep the .part for `demoreel recover`
                raise
            hello = take.hello
            if not take.settle():  # the frames still waiting for the ones after them decided
                # no frame came (or it was ended first): no take; the number is recorded again
                take.discard()
                on_event(EpisodeEvent("empty", n, path))
                if cmd == STOP:
                    stopped = True
                    break
                continue
            result = take.close()
            on_event(EpisodeEvent("end", n, path, result))
            if cmd == RERECORD:
                stats.rejected.append(_reject(path))
                on_event(EpisodeEvent("rejected", n, stats.rejected[-1]))
                continue
            stats.takes.append(path)
            if cmd == STOP:
                stopped = True
                break
            n += 1
            rejectable = True  # the reset right after an episode may send it back
            while n <= last and reset_s > 0:
                on_event(EpisodeEvent("reset", n))
                cmd = receive(time.monotonic() + reset_s, None)
                if cmd == STOP:
                    stopped = True
                elif cmd == RERECORD:
                    if rejectable:  # the episode just finished, again
                        n -= 1
                        stats.rejected.append(_reject(stats.takes.pop()))
                        on_event(EpisodeEvent("rejected", n, stats.rejected[-1]))
                        rejectable = False
                    continue  # a fresh reset before it
                break
        on_event(EpisodeEvent("stop", n))
        return stats
    finally:
        sock.close()
