"""Where a command may write: one policy for every output path.

1. An output never lands on an input of the same command.
2. An output never replaces a file of another kind: a take is never replaced by anything.
3. Two outputs of one run never share a path (checked before any work).
4. An existing output of the same kind is replaced only where the command says so
   (``replace=True``; the README lists which commands do).

Kinds are told from a file's content, never from its name alone (:func:`file_kind`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from demoreel.schemas.errors import InputError

TAKE, DERIVED, SUMMARY = "take", "derived", "summary"

# How an archive summary (``demoreel reprocess``) is told from its content: the key its Parquet
# footer's metadata carries, and the start of its CSV header.
SUMMARY_PARQUET_KEY = b"demoreel.summary"
SUMMARY_CSV_HEADER = "take,derived,status,error,"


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
    """What an existing file is: ``"take"`` (an MCAP file with ``/skeleton``), ``"derived"``
    (an MCAP file with a ``provenance`` record), ``"mcap"`` (another or unreadable MCAP file),
    ``"summary"`` (an archive summary, Parquet or CSV), ``"other"`` (anything else); None when
    nothing is there."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return None
    from demoreel.schemas.mcapfile import MAGIC, read_mcap

    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except OSError:
        return "other"
    if head != MAGIC:
        return SUMMARY if _is_summary(path) else "other"
    try:
        contents = read_mcap(path, topics=[])
    except InputError:
        return "mcap"
    if "/skeleton" in contents.channels:
        return TAKE
    if "provenance" in contents.metadata:
        return DERIVED
    return "mcap"


def _is_summary(path: Path) -> bool:
    """Whether ``path`` is an archive summary: a Parquet file whose footer metadata names it,
    or a CSV file that starts with its header (no Parquet reader needed to tell)."""
    try:
        with open(path, "rb") as f:
            size = f.seek(0, os.SEEK_END)
            if size >= 12:
                f.seek(size - 8)
                footer_len, magic = int.from_bytes(f.read(4), "little"), f.read(4)
                if magic == b"PAR1" and footer_len <= size - 12:
                    f.seek(size - 8 - footer_len)
                    return SUMMARY_PARQUET_KEY in f.read(footer_len)
            f.seek(0)
            return f.read(len(SUMMARY_CSV_HEADER)) == SUMMARY_CSV_HEADER.encode()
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
    existing = file_kind(path)
    if existing is None:
        return path
    if existing == TAKE:
        raise InputError(path, "", f"exists; a take is never overwritten ({hint})")
    if not replace or existing != kind:
        what = "" if existing == kind else f" and is not a {kind} file"
        raise InputError(path, "", f"exists{what}; it is never overwritten ({hint})")
    return path


def _identity(path: Path) -> tuple:
    """What :func:`same_file` compares, as a key: the inode of an existing file, else the
    resolved path."""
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
        key = _identity(p)
        if key in seen:
            raise InputError(p, "", "two outputs of this run would share this path")
        seen.add(key)
