"""The one error type bad input raises: the CLI prints it as one line and exits with 2."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any


class InputError(Exception):
    """Bad input, located: ``FILE:PLACE: what is wrong``.

    Parameters
    ----------
    path : the offending file
    where : the place in it, e.g. ``"line 12"``, ``"frame 340"``, ``"byte 0"``; empty if the
        whole file is at fault
    what : what is wrong, one line
    """

    def __init__(self, path: str | Path, where: str, what: str) -> None:
        # one short line whatever the file holds: a place or a value quoted from a file written
        # by others (a layout name, a metadata value) may be thousands of characters long
        self.path, self.where, self.what = str(path), _line(where, MAX_WHERE), _line(what, MAX_WHAT)
        where, what = self.where, self.what
        super().__init__(f"{self.path}:{where}: {what}" if where else f"{self.path}: {what}")


MAX_WHERE, MAX_WHAT = 120, 400  # characters of an error's place and of its message


def _line(text: str, limit: int) -> str:
    """``text`` on one line, cut to ``limit`` characters (its end marked ``...``)."""
    text = " ".join(str(text).splitlines())
    return text if len(text) <= limit else text[: limit - 3] + "..."


_NOT_FILES = (
    (stat.S_ISDIR, "is a directory"),
    (stat.S_ISFIFO, "is a FIFO (a named pipe)"),
    (stat.S_ISCHR, "is a character device"),
    (stat.S_ISBLK, "is a block device"),
    (stat.S_ISSOCK, "is a socket"),
)


def not_a_file(path: str | Path) -> str | None:
    """What ``path`` is when it exists and is not a regular file (links followed), in words,
    e.g. ``"is a FIFO (a named pipe)"``; None for a regular file or nothing at all. Opening a
    FIFO blocks until a writer comes and ``/dev/zero`` never ends: every reader and writer of
    a path someone gave asks first."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):  # missing, a dangling link, a name the system refuses
        return None
    if stat.S_ISREG(mode):
        return None
    return next((what for test, what in _NOT_FILES if test(mode)), "is not a regular file")


def check_input_file(path: str | Path) -> Path:
    """``path`` if it is a regular file; ``InputError`` when it is missing or anything else (a
    folder, a FIFO, a device)."""
    path = Path(path)
    what = not_a_file(path)
    if what is not None:
        raise InputError(path, "", f"{what}, not a file")
    if not path.exists():
        raise InputError(path, "", "no such file")
    return path


def read_text_input(path: str | Path, *, empty_ok: bool = False) -> str:
    """The whole text of an input file, or an ``InputError`` saying why it has none.

    A UTF-8 byte-order mark is dropped (Windows tools, such as the Kinect SDK's samples, write one);
    a file that is empty or only whitespace is an error at line 1 unless ``empty_ok``.
    """
    path = check_input_file(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except UnicodeDecodeError as err:
        raise InputError(path, f"byte {err.start}", "not a text file (not UTF-8)") from None
    except PermissionError:
        raise InputError(path, "", "cannot be read (permission denied)") from None
    if not text.strip() and not empty_ok:
        raise InputError(path, "line 1", "empty file")
    return text


def untrusted_json(text: str) -> Any:
    """The value of JSON text from a file someone else wrote; ``ValueError`` when it is not
    JSON, including JSON nested too deeply for the parser (which raises ``RecursionError``)."""
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None


def distinct(a: float, b: float, digits: int = 3) -> tuple[str, str]:
    """``a`` and ``b`` as text with ``digits`` decimals, or as many more as it takes to tell
    them apart (a value just past its limit: "1.0473 rad beyond its limit 1.0472 rad", never
    "1.047 beyond 1.047"); equal numbers print alike."""
    for d in range(digits, 17):
        x, y = f"{a:.{d}f}", f"{b:.{d}f}"
        if x != y or a == b:
            return x, y
    return repr(float(a)), repr(float(b))
