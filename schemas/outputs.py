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

TAKE, DERIVED, REPORT = "take", "derived", "report"
# The mark in the head of every HTML report ``demoreel report`` writes: what makes a file a report.
REPORT_MARK = '<meta name="generator" content="demoreel report">'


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
    ``"report"`` (an HTML file with :data:`REPORT_MARK` in its first kilobyte), ``"other"``
    (anything else); None when nothing is there."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return None
    from demoreel.schemas.mcapfile import MAGIC, read_mcap

    try:
        with open(path, "rb") as f:
            head = f.read(1024)
    except OSError:
        return "other"
    if not head.startswith(MAGIC):
        return REPORT if head.startswith(b"<!DOCTYPE html>") and REPORT_MARK.encode() in head else "other"
    try:
        contents = read_mcap(path, topics=[])
    except InputError:
        return "mcap"
    if "/skeleton" in contents.channels:
        return TAKE
    if "provenance" in contents.metadata:
        return DERIVED
    return "mcap"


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


def check_distinct(paths: Iterable[str | Path]) -> None:
    """``InputError`` naming the first path two outputs of one run would share."""
    seen: list[Path] = []
    for p in map(Path, paths):
        if any(same_file(p, q) for q in seen):
            raise InputError(p, "", "two outputs of this run would share this path")
        seen.append(p)
