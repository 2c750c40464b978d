"""Temporary names and atomic writes: how every output appears whole or not at all.

An output is written to a hidden sibling ``.NAME.tmp-PID`` and renamed when complete
(:func:`publish`); a temporary file whose process is gone (a ``kill -9``) is removed by the
next writer of the same output. An output that must never replace anything (a take, an
export) is renamed with a rename that refuses an existing target, so of two commands writing
one path at once exactly one wins and the other gets one error line.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from demoreel.schemas.errors import InputError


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


_AT_FDCWD, _RENAME_NOREPLACE = -100, 1


def _renameat2() -> Callable[..., int] | None:
    """glibc's ``renameat2`` (Linux 3.15, glibc 2.28), or None where there is none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_RENAMEAT2 = _renameat2()


def rename_exclusive(src: str | Path, dst: str | Path) -> None:
    """Rename ``src`` to ``dst`` unless ``dst`` exists, atomically: ``FileExistsError`` when
    it does (``src`` is then left as it was).

    ``renameat2(RENAME_NOREPLACE)`` where the system and the file system have it; else a hard
    link (which refuses an existing name atomically) and the removal of ``src``; on a file
    system without hard links, ``dst`` is first created exclusively (empty, for the instant
    before the rename fills it) so that a second writer is still refused.
    """
    src_b, dst_b = os.fsencode(src), os.fsencode(dst)
    if _RENAMEAT2 is not None:
        if _RENAMEAT2(_AT_FDCWD, src_b, _AT_FDCWD, dst_b, _RENAME_NOREPLACE) == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):  # not "this file system cannot"
            raise OSError(err, os.strerror(err), str(dst))
    try:
        os.link(src_b, dst_b)
    except OSError as err:
        if err.errno == errno.EEXIST:
            raise
        fd = os.open(dst_b, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)  # no hard links here
        os.close(fd)
        os.replace(src_b, dst_b)
        return
    os.unlink(src_b)


def publish(tmp: str | Path, path: str | Path, *, replace: bool) -> None:
    """Give the complete temporary file ``tmp`` its final name ``path``: the one final rename
    of every output. ``replace``: an existing file there may be replaced (the output policy,
    :mod:`demoreel.schemas.outputs`, decided it may); else the rename refuses one, and the
    ``InputError`` says another command wrote it meanwhile (``tmp`` is left to the caller)."""
    if replace:
        os.replace(tmp, path)
        return
    try:
        rename_exclusive(tmp, path)
    except FileExistsError:
        raise InputError(
            path, "", "appeared while this command ran (another command wrote it); it is never overwritten"
        ) from None


@contextlib.contextmanager
def written_atomically(path: str | Path, *, replace: bool = False) -> Iterator[Path]:
    """Write ``path`` through a temporary sibling: yields the temporary path, gives it its
    final name when the block succeeds (:func:`publish`; ``replace``: an existing file may be
    replaced), removes it when the block or the rename fails. Stale temporary files of killed
    runs are removed first; an OSError names ``path``."""
    path = Path(path)
    remove_stale_temps(path)
    tmp = temp_path_for(path)
    try:
        yield tmp
        publish(tmp, path, replace=replace)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(err.errno, err.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
