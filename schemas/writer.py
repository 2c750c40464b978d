"""Writing MCAP files as demoreel does: profile ``ros2``, CDR messages, zstd chunks.

:class:`McapWriter` is crash-safe: it writes to a temporary name, renames on a clean close, and
flushes the open chunk at least every ``flush_interval_s`` so a killed process loses at most
that much. Whatever stops it (an error, Ctrl-C, a SIGTERM raised as an exception), while it
opens, writes or closes, the temporary file goes with it.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
from mcap.writer import CompressionType, Writer

from demoreel.schemas import registry
from demoreel.schemas.atomic import publish, remove_stale_temps, temp_path_for
from demoreel.schemas.errors import InputError
from demoreel.schemas.version import __version__

CHUNK_SIZE = 1 << 20


class McapWriter:
    """Write one ``ros2``-profile MCAP file.

    Parameters
    ----------
    path : final name; nothing appears there until :meth:`close` succeeds
    temp_path : where the bytes go meanwhile (default: a hidden sibling); a live recording uses
        a visible ``NAME.mcap.part`` so ``demoreel recover`` can find it after a crash. It is
        created exclusively: a second writer of the same ``.part`` is refused
    flush_interval_s : the open chunk is closed and written at least this often
    replace : whether the final rename may replace an existing file at ``path`` (derived
        files); by default it refuses one (a take is never replaced), and a file that appeared
        there while writing is an ``InputError``: the hidden temporary file is removed, a
        given ``temp_path`` is kept, complete, for the user to rename or recover

    Use as a context manager: an exception inside removes the temporary file.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        temp_path: str | Path | None = None,
        chunk_size: int = CHUNK_SIZE,
        flush_interval_s: float = 1.0,
        replace: bool = False,
    ) -> None:
        self.path = Path(path)
        self.replace = replace
        self._own_temp = temp_path is None
        if self._own_temp:
            remove_stale_temps(self.path)
        self.temp_path = Path(temp_path) if temp_path else temp_path_for(self.path)
        self.closed = False
        try:
            self._file = open(self.temp_path, "xb")  # noqa: SIM115 (the writer owns it until close/abort)
        except FileExistsError:
            raise InputError(
                self.temp_path, "", "exists: another command is writing it, or a killed one left it"
            ) from None
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(self.path)) from None
        try:
            # data CRCs too: a damaged metadata, schema or channel record is then caught on reading
            self._writer = Writer(
                self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD, enable_data_crcs=True
            )
            self._writer.start(profile="ros2", library=f"demoreel {__version__}")
        except BaseException:  # a signal raised as an exception here too: nothing may stay behind
            self.abort()
            raise
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = defaultdict(int)
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()

    def add_channel(self, topic: str, typename: str, definition: str | None = None) -> int:
        """Register ``topic`` with message type ``typename`` (once) and return its id.

        ``definition`` overrides the registry's text (recovery copies a file's own schemas).
        """
        if topic in self._channels:
            return self._channels[topic]
        if typename not in self._schemas:
            text = registry.definition(typename) if definition is None else definition
            self._schemas[typename] = self._writer.register_schema(
                name=typename, encoding="ros2msg", data=text.encode()
            )
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=self._schemas[typename])
        self._channels[topic] = cid
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one CDR payload to a registered topic."""
        cid = self._channels[topic]
        seq = self._sequence[cid]
        self._sequence[cid] = seq + 1
        try:  # a full chunk is written out here: a full disk shows up first in this call
            self._writer.add_message(
                channel_id=cid,
                log_time=int(log_time_ns),
                data=data,
                publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                sequence=seq,
            )
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(self._shown)) from None
        self.tick()

    def write_many(self, topic: str, payloads: Sequence[bytes], log_time_ns: Iterable[int]) -> None:
        """Append payloads in order, one per log time."""
        self.write_interleaved([(topic, payloads, log_time_ns)])

    def write_interleaved(self, streams: Sequence[tuple[str, Sequence[bytes], Iterable[int]]]) -> None:
        """Append several topics' payloads merged by log time, so that a reader streaming the
        file meets the channels together. Equal times keep the order of ``streams``, then of
        the payloads within a stream; one stream is written in its own order."""
        times = [np.asarray(t, np.int64) for _, _, t in streams]
        for (_, payloads, _), t in zip(streams, times, strict=True):
            if len(payloads) != len(t):
                raise ValueError(f"{len(payloads)} payloads but {len(t)} log times")
        which = np.concatenate([np.full(len(t), k) for k, t in enumerate(times)])
        within = np.concatenate([np.arange(len(t)) for t in times])
        all_times = np.concatenate(times)
        order = np.lexsort((within, which, all_times)) if len(streams) > 1 else slice(None)
        for k, i, t in zip(*(a[order].tolist() for a in (which, within, all_times)), strict=True):
            topic, payloads, _ = streams[k]
            self.write(topic, payloads[i], t)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record; values must be strings (JSON-encode structured ones)."""
        self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})

    def tick(self) -> None:
        """Close the open chunk if the flush interval has passed (call it from idle loops too)."""
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval_s:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        try:
            self._writer.flush()
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(self._shown)) from None

    def close(self) -> Path:
        """Finish the file (summary, index) and rename it to its final name. A file that
        appeared at ``path`` meanwhile is never replaced (unless ``replace``): an
        ``InputError``. On any failure (that one, a full disk, Ctrl-C) the hidden temporary
        file is removed; a given ``temp_path`` (a live recording's ``.part``) is kept for
        ``demoreel recover``, and an OSError names it."""
        if not self.closed:
            try:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
                self._file.close()
                publish(self.temp_path, self.path, replace=self.replace)
            except InputError as err:  # another command wrote `path` while this one ran
                self._give_up()
                if self._own_temp:
                    raise
                raise InputError(
                    err.path, "", f"{err.what}; what was written is kept, whole, in {self.temp_path}"
                ) from None
            except OSError as err:
                self._give_up()
                raise OSError(err.errno, err.strerror, str(self._shown)) from None
            except BaseException:  # Ctrl-C, or a worker's SIGTERM, during the fsync or the rename
                self._give_up()
                raise
            self.closed = True
        return self.path

    @property
    def _shown(self) -> Path:
        """The file an error names: the output (its hidden temporary name means nothing to a
        user), or a given ``temp_path`` (a ``.part`` the user may recover)."""
        return self.path if self._own_temp else self.temp_path

    def _give_up(self) -> None:
        """After a failed close: the hidden temporary file goes; a given one is kept."""
        if self._own_temp:
            self.abort()
            return
        self.closed = True
        with contextlib.suppress(OSError):
            self._file.close()

    def abort(self) -> None:
        """Drop the file: nothing is left under either name."""
        if not self.closed:
            self.closed = True
            with contextlib.suppress(OSError):  # closing flushes, which fails on a full disk
                self._file.close()
            with contextlib.suppress(OSError):
                self.temp_path.unlink()

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
