"""Where a command may write: one policy for every output path.

1. An output never lands on an input of the same command.
2. An output never replaces a file of another kind: a take is never replaced by anything.
3. Two outputs of one run never share a path (checked before any work).
4. An existing output of the same kind is replaced only where the command says so
   (``replace=True``; docs/errors.md lists which commands do).

Kinds are told from a file's content, never from its name alone (:func:`file_kind`).
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from demoreel.schemas.errors import InputError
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


def check_output(
    path: str | Path,
    kind: str,
    *,
    inputs: Iterable[str | Path] = (),
    replace: bool = False,
    hint: str = "remove it or choose another -o",
) -> Path:
    """``path`` if a command may write a ``kind`` file there, else an ``InputError`` saying why.

    ``inputs``: the files the command reads (never written over); ``replace``: whether an
    existing file of the same kind may be replaced; ``hint``: what the user can do instead.
    """
    path = Path(path)
    if any(same_file(path, i) for i in inputs):
        raise InputError(path, "", "the output would overwrite the input")
    if path.is_dir():
        raise InputError(path, "", f"is a directory, not a {kind} file")
    check_parent(path)
    existing = file_kind(path)
    if existing is None:
        return path
    if existing == TAKE:
        raise InputError(path, "", f"exists; a take is never overwritten ({hint})")
    if not replace or existing != kind:
        what = "" if existing == kind else f" and is not a {kind} file"
        raise InputError(path, "", f"exists{what}; it is never overwritten ({hint})")
    return path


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
