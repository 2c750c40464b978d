"""Temporary names and atomic writes: how every output appears whole or not at all.

An output is written to a hidden sibling ``.NAME.tmp-PID`` and renamed when complete; a
temporary file whose process is gone (a ``kill -9``) is removed by the next writer of the
same output.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path


def temp_path_for(path: str | Path) -> Path:
    """The hidden sibling an output is written to before the rename: ``.NAME.tmp-PID``."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def remove_stale_temps(*paths: str | Path) -> list[Path]:
    """Remove the temporary files killed runs left for ``paths`` (``.NAME.tmp-PID`` beside
    each, whose process is gone from this machine); returns them. A live process's temporary
    file, and any other file, is left alone. One look per folder, however many paths."""
    names: dict[Path, set[str]] = {}
    for p in map(Path, paths):
        names.setdefault(p.parent, set()).add(p.name)
    gone = []
    for folder, wanted in names.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            m = _TEMP.match(entry.name)
            if m and m.group(1) in wanted and not _alive(int(m.group(2))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    gone.append(Path(entry.path))
    return gone


_TEMP = re.compile(r"^\.(.+)\.tmp-(\d+)$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists but not ours (EPERM)
        return True
    return True


@contextlib.contextmanager
def written_atomically(path: str | Path) -> Iterator[Path]:
    """Write ``path`` through a temporary sibling: yields the temporary path, renames it to
    ``path`` when the block succeeds, removes it when it fails. Stale temporary files of
    killed runs are removed first; an OSError names ``path``."""
    path = Path(path)
    remove_stale_temps(path)
    tmp = temp_path_for(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(err.errno, err.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
