"""The one error type bad input raises: the CLI prints it as one line and exits with 2."""

from __future__ import annotations

from pathlib import Path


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
        self.path, self.where, self.what = str(path), where, what
        super().__init__(f"{self.path}:{where}: {what}" if where else f"{self.path}: {what}")
