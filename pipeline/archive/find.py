"""Finding an archive's takes: folders (recursively), glob patterns and take files, each take
with its derived file (beside it, or under ``out_dir`` in the same sub-folders)."""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from demoreel.pipeline.derived import derived_path_for
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import check_distinct

_GLOB = re.compile(r"[*?[]")


@dataclass(frozen=True)
class ArchiveTake:
    """A take found by :func:`find_takes`: absolute paths of the take and its derived file."""

    take: Path
    derived: Path


def _is_take_name(path: Path) -> bool:
    """A take's name: ``*.mcap`` but not a derived file's (``*.derived.mcap``), a task file's
    (``*.task.mcap``) or a hidden file's."""
    name = path.name
    return name.endswith(".mcap") and not name.endswith((".derived.mcap", ".task.mcap")) and not name.startswith(".")


def _walk(folder: Path) -> Iterable[Path]:
    """Take files under ``folder``, recursively, hidden files and folders left out."""
    for parent, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for f in sorted(files):
            if _is_take_name(Path(f)):
                yield Path(parent, f)


def _root(arg: str) -> Path:
    """The folder an argument is rooted at: itself, a glob's part before its first wildcard,
    a file's own folder."""
    p = Path(arg)
    if _GLOB.search(arg):
        fixed = next(i for i, part in enumerate(p.parts) if _GLOB.search(part))
        return Path(*p.parts[:fixed]) if fixed else Path(".")
    return p if p.is_dir() else p.parent


def _expand(arg: str) -> list[Path]:
    """The takes an argument names; ``InputError`` when none."""
    p = Path(arg)
    if _GLOB.search(arg):
        found: list[Path] = []
        for m in sorted(glob.glob(arg, recursive=True)):
            q = Path(m)
            found.extend(_walk(q) if q.is_dir() else [q] if _is_take_name(q) else [])
        if not found:
            raise InputError(arg, "", "matches no take (*.mcap that is not *.derived.mcap or *.task.mcap)")
        return found
    if p.is_dir():
        found = list(_walk(p))
        if not found:
            raise InputError(p, "", "holds no take (*.mcap that is not *.derived.mcap or *.task.mcap)")
        return found
    if not p.exists():
        raise InputError(p, "", "no such file or folder")
    if not _is_take_name(p):
        raise InputError(p, "", "not a take file name (*.mcap that is not *.derived.mcap or *.task.mcap)")
    return [p]


def find_takes(inputs: Sequence[str | Path], out_dir: str | Path | None = None) -> list[ArchiveTake]:
    """The takes named by folders (searched recursively), glob patterns (``**`` recursive) and
    files, each once, sorted by path, with their derived files.

    A derived file is ``NAME.derived.mcap`` beside its take, or with ``out_dir`` in the same
    sub-folder of ``out_dir`` as the take is of the folder it was found under (a glob's folder
    is the part before its first wildcard; a file's, the one it is in). An argument naming no
    take, and two takes whose derived files would share a path, are an ``InputError``.
    """
    found: dict[Path, Path] = {}
    for arg in inputs:
        root = _root(str(arg)).resolve()
        for t in _expand(str(arg)):
            take = t.resolve()
            if take in found:
                continue
            if out_dir is None:
                found[take] = derived_path_for(take)
            else:
                sub = take.parent.relative_to(root) if take.parent.is_relative_to(root) else Path()
                found[take] = derived_path_for(take, Path(out_dir).resolve() / sub)
    takes = [ArchiveTake(t, d) for t, d in sorted(found.items())]
    check_distinct(t.derived for t in takes)
    return takes


def summary_folder(inputs: Sequence[str | Path], out_dir: str | Path | None) -> Path:
    """Where the summary goes: ``out_dir``, else the deepest folder holding every argument's
    root folder (the one folder given, or the folder above several)."""
    if out_dir is not None:
        return Path(out_dir).resolve()
    roots = [_root(str(a)).resolve() for a in inputs]
    return Path(os.path.commonpath(roots))


def find_tasks(inputs: Sequence[str | Path]) -> list[Path]:
    """The task files (``*.task.mcap``) under the folders given (recursively) and among the
    files and glob matches, each once, sorted: the verdicts an archive's summary shows."""
    found: set[Path] = set()
    for arg in inputs:
        p = Path(arg)
        candidates = [Path(m) for m in glob.glob(str(arg), recursive=True)] if _GLOB.search(str(arg)) else [p]
        for c in candidates:
            if c.is_dir():
                for parent, dirs, files in os.walk(c):
                    dirs[:] = [d for d in dirs if not d.startswith(".")]
                    found.update(
                        Path(parent, f).resolve() for f in files if f.endswith(".task.mcap") and not f.startswith(".")
                    )
            elif c.name.endswith(".task.mcap") and c.is_file():
                found.add(c.resolve())
    return sorted(found)
