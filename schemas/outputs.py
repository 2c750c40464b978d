"""Where a command may write: one policy for every output path.

1. An output never lands on an input of the same command, nor on anything but a regular file
   (a folder, a FIFO, a device).
2. An output never replaces a file of another kind: a take is never replaced by anything,
   and no take is written while its ``.part`` (a recording, or what a killed one left) is
   there. A derived file is replaced only by one made from the same take (``made_from``).
3. Two outputs of one run never share a path (checked before any work).
4. An existing output of the same kind is replaced only where the command says so
   (``replace=True``; docs/errors.md lists which commands do).
5. What is checked before the work holds at its end: the final rename of an output that may
   not replace anything refuses an existing file (:func:`demoreel.schemas.atomic.publish`),
   and a file rewritten in place (``plan``'s derived file, an archive's summary) is
   rewritten under its lock (:func:`locked`), so commands running at once never lose each
   other's work.

Kinds are told from a file's content, never from its name alone (:func:`file_kind`).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import errno
import fcntl
import os
import shlex
import socket
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

from demoreel.schemas.errors import InputError, not_a_file
from demoreel.schemas.reader import MAGIC, read_mcap

TAKE, DERIVED, TASK, RRD, REPORT, SUMMARY = "take", "derived", "task", "rrd", "report", "summary"
# The channel that makes an MCAP file a task file (``demoreel learn``).
TASK_MODEL_TOPIC = "/task/model"
# How an archive summary (``demoreel reprocess``) is told from its content: the key its Parquet
# footer's metadata carries, and the start of its CSV header.
SUMMARY_PARQUET_KEY = b"demoreel.summary"
SUMMARY_CSV_HEADER = "take,derived,status,error,"
# The mark in the head of every HTML report ``demoreel report`` writes: what makes a file a report.
REPORT_MARK = '<meta name="generator" content="demoreel report">'
_RRD_MAGIC = b"RRF2"  # a Rerun recording's first bytes


def check_parent(path: str | Path) -> Path:
    """``path`` if its folder exists (an ``InputError`` when it is missing or is a file)."""
    path = Path(path)
    parent = path.parent
    if parent.is_dir():
        return path
    what = "is not a directory" if parent.exists() else "does not exist"
    raise InputError(parent, "", f"{what} (the folder of {path.name})")


def output_folder(path: str | Path) -> Path:
    """An output folder: made when missing (its own parent must exist); ``InputError`` when
    something else is there."""
    path = Path(path)
    if path.is_dir():
        return path
    if path.exists():
        raise InputError(path, "", "is not a directory")
    check_parent(path)
    try:
        path.mkdir()
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from None
    return path


@contextlib.contextmanager
def made_output_folder(path: str | Path | None) -> Iterator[Path | None]:
    """:func:`output_folder` for the block (nothing for None): when the block fails and the
    folder was made here, the folders the block left empty in it, and the folder itself when
    empty, are removed again; a command that fails leaves no folder of its own behind
    (whatever it wrote stays)."""
    if path is None:
        yield None
        return
    path = Path(path)
    new = not path.exists()
    folder = output_folder(path)
    try:
        yield folder
    except BaseException:
        if new and path.is_dir():
            for below, _, _ in os.walk(path, topdown=False):  # the deepest first
                with contextlib.suppress(OSError):  # not empty: kept
                    os.rmdir(below)
        raise


def check_writable(folder: str | Path) -> None:
    """Fail now, not after long work, when nothing can be written into ``folder`` (read-only,
    full, not ours): a probe file is written, synced and removed. The OSError names it."""
    probe = Path(folder) / f".demoreel-probe-{os.getpid()}"
    try:
        with open(probe, "wb") as f:
            f.write(b"\0" * 4096)
            f.flush()
            os.fsync(f.fileno())
    except OSError as err:
        raise OSError(err.errno or errno.EIO, err.strerror, str(folder)) from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name the same file (links and ``..`` resolved), existing or not."""
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def file_kind(path: str | Path) -> str | None:
    """What an existing file is: ``"take"`` (an MCAP file with ``/skeleton``), ``"task"`` (one
    with ``/task/model``), ``"derived"`` (another with a ``provenance`` record), ``"mcap"`` (another or unreadable MCAP file),
    ``"rrd"`` (a Rerun recording), ``"report"`` (an HTML file with :data:`REPORT_MARK` in its
    first kilobyte), ``"summary"`` (an archive summary, Parquet or CSV), ``"other"`` (anything
    else); None when nothing is there."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return None
    if not_a_file(path) is not None:  # never opened: a FIFO would block, a device never end
        return "other"
    try:
        with open(path, "rb") as f:
            head = f.read(1024)
    except OSError:
        return "other"
    if head[: len(_RRD_MAGIC)] == _RRD_MAGIC:
        return RRD
    if not head.startswith(MAGIC):
        if head.startswith(b"<!DOCTYPE html>") and REPORT_MARK.encode() in head:
            return REPORT
        return SUMMARY if _is_summary(path, head) else "other"
    try:
        contents = read_mcap(path, topics=[])
    except InputError:
        return "mcap"
    if "/skeleton" in contents.channels:
        return TAKE
    if TASK_MODEL_TOPIC in contents.channels:
        return TASK
    if "provenance" in contents.metadata:
        return DERIVED
    return "mcap"


def _is_summary(path: Path, head: bytes) -> bool:
    """Whether ``path``, which starts with ``head``, is an archive summary: a Parquet file
    whose footer metadata names it, or a CSV file that starts with its header (no Parquet
    reader needed to tell)."""
    try:
        with open(path, "rb") as f:
            size = f.seek(0, os.SEEK_END)
            if size >= 12:
                f.seek(size - 8)
                footer_len, magic = int.from_bytes(f.read(4), "little"), f.read(4)
                if magic == b"PAR1" and footer_len <= size - 12:
                    f.seek(size - 8 - footer_len)
                    return SUMMARY_PARQUET_KEY in f.read(footer_len)
            return head.startswith(SUMMARY_CSV_HEADER.encode())
    except OSError:
        return False


PART_SUFFIX = ".part"  # a live recording's file until it stops: TAKE.mcap.part


def part_path_for(take: str | Path) -> Path:
    """Where a live recording of ``take`` writes until it stops: ``TAKE.mcap.part``."""
    take = Path(take)
    return take.with_name(take.name + PART_SUFFIX)


def check_output(
    path: str | Path,
    kind: str,
    *,
    inputs: Iterable[str | Path] = (),
    replace: bool = False,
    made_from: str | None = None,
    take: str | Path | None = None,
    hint: str = "remove it or choose another -o",
) -> Path:
    """``path`` if a command may write a ``kind`` file there, else an ``InputError`` saying why.

    ``inputs``: the files the command reads (never written over); ``replace``: whether an
    existing file of the same kind may be replaced; ``made_from``: for a derived file, the
    sha256 of the take it is made from (an existing derived file of another take is never
    replaced), and ``take`` its path: a derived file beside its take, under the take's name,
    is that take's even when its bytes changed (recorded again), and is replaced; ``hint``:
    what the user can do instead.
    """
    path = Path(path)
    if any(same_file(path, i) for i in inputs):
        raise InputError(path, "", "the output would overwrite the input")
    if path.is_dir():
        raise InputError(path, "", f"is a directory, not a {kind} file")
    what = not_a_file(path)
    if what is not None:
        raise InputError(path, "", f"{what}, not a file; it is never written over ({hint})")
    check_parent(path)
    part = part_path_for(path)
    if kind == TAKE and part.exists() and not any(same_file(part, i) for i in inputs):
        raise InputError(
            path,
            "",
            f"{part.name} is there: a recording writes it, or a killed one left it "
            f"(`demoreel recover {part} -o {path}` makes it a take)",
        )
    existing = file_kind(path)
    if existing is None:
        return path
    if existing == TAKE:
        raise InputError(path, "", f"exists; a take is never overwritten ({hint})")
    if not replace or existing != kind:
        what = "" if existing == kind else f" and is not a {kind} file"
        raise InputError(path, "", f"exists{what}; it is never overwritten ({hint})")
    beside = take is not None and Path(take).parent.resolve() == path.parent.resolve()
    if kind == DERIVED and made_from is not None and not beside:
        _check_same_take(path, made_from, hint)
    return path


def _check_same_take(path: Path, sha256: str, hint: str) -> None:
    """``InputError`` when the derived file ``path`` records that it was made from a take other
    than the one whose sha256 is given (its ``plan`` queries belong to that take too)."""
    try:
        prov = read_mcap(path, topics=[]).metadata.get("provenance", {})
    except InputError:
        return  # unreadable: replaced like any broken derived file
    theirs = prov.get("input_sha256")
    if theirs and theirs != sha256:
        made = prov.get("input", "another take")
        raise InputError(
            path,
            "",
            f"is the derived file of another take ({made}, sha256 {theirs[:12]}...); it is never overwritten ({hint})",
        )


def lock_path_for(path: str | Path) -> Path:
    """The lock file of ``path``: the hidden sibling ``.NAME.lock``."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


def _command_line() -> str:
    """This process's command, as a user typed it (``demoreel plan ...``), for a lock's holder."""
    argv = list(sys.argv)
    if argv and Path(argv[0]).name in ("demoreel", "__main__.py", "-m", "-c"):
        argv[0] = "demoreel"
    return shlex.join(argv)[:200]


@contextlib.contextmanager
def locked(path: str | Path, doing: str = "being rewritten") -> Iterator[None]:
    """Hold ``path``'s lock (an ``fcntl.flock`` on :func:`lock_path_for`) for the block: one
    command at a time rewrites a file in place. Another holder is an ``InputError`` naming it
    (its PID, host, command and since when); the lock goes with the process, however it ends,
    and its file is removed when the block ends."""
    path = Path(path)
    lock = lock_path_for(path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(lock)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 1000, 0).decode("utf-8", "replace").strip() or "another command (starting)"
            os.close(fd)
            raise InputError(path, "", f"is {doing} by {holder}; try again when it ends") from None
        except BaseException:
            os.close(fd)
            raise
        # the holder before removes the file as it lets go: locked an unlinked file, try again
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        since = dt.datetime.now().astimezone().isoformat(timespec="seconds")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"PID {os.getpid()} on {socket.gethostname()} (`{_command_line()}`, since {since})".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)  # still holding it: a waiting command then finds the file gone
        os.close(fd)


def file_identity(path: Path) -> tuple:
    """What :func:`same_file` compares, as a key (one look per path, where comparing pairs
    costs two): the inode of an existing file, else the resolved path."""
    try:
        st = path.stat()
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("path", path.resolve())


def check_distinct(paths: Iterable[str | Path]) -> None:
    """``InputError`` naming the first path two outputs of one run would share (one look per
    path: archives have thousands)."""
    seen: set[tuple] = set()
    for p in map(Path, paths):
        key = file_identity(p)
        if key in seen:
            raise InputError(p, "", "two outputs of this run would share this path")
        seen.add(key)
