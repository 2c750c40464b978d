"""Keys of a terminal as a recording session's commands.

=============================  ======================================================
key                            command
=============================  ======================================================
``n``, Enter, space, right →   :data:`~demoreel.recorder.live.episodes.END` the episode now
``r``, left ←                  :data:`~demoreel.recorder.live.episodes.RERECORD` the last one
``q``, Esc                     :data:`~demoreel.recorder.live.episodes.STOP` the session
=============================  ======================================================

:class:`TerminalKeys` puts a terminal in cbreak mode (keys arrive one by one, unechoed;
Ctrl-C still interrupts) for as long as it is open and restores it after, whatever happens.
Reading never blocks: :meth:`TerminalKeys.command` takes what has been typed.
"""

from __future__ import annotations

import os
import select
import termios
import tty
from typing import IO

from demoreel.recorder.live.episodes import END, RERECORD, STOP

_KEYS = {"n": END, "\r": END, "\n": END, " ": END, "r": RERECORD, "q": STOP}
_ARROWS = {"C": END, "D": RERECORD}  # ESC [ C is right, ESC [ D is left


def key_command(typed: str) -> tuple[str | None, str]:
    """The first command in ``typed`` and what is left after it (an escape sequence cut off
    at the end stays for the next read); unknown keys are skipped."""
    i = 0
    while i < len(typed):
        ch = typed[i]
        if ch == "\x1b":
            if i + 1 == len(typed):
                return STOP, ""  # Esc alone
            if typed[i + 1] == "[":
                if i + 2 == len(typed):
                    return None, typed[i:]  # the rest of an arrow has not arrived yet
                cmd = _ARROWS.get(typed[i + 2])
                i += 3
                if cmd is not None:
                    return cmd, typed[i:]
                continue
            return STOP, typed[i + 1 :]
        i += 1
        if ch.lower() in _KEYS:
            return _KEYS[ch.lower()], typed[i:]
    return None, ""


class TerminalKeys:
    """Commands typed on ``stream`` (a terminal), as a context manager."""

    def __init__(self, stream: IO[str]) -> None:
        self.fd = stream.fileno()
        self._saved: list | None = None
        self._pending = ""

    def __enter__(self) -> TerminalKeys:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def command(self) -> str | None:
        """The next command typed, or None (never waits)."""
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                break
            self._pending += data.decode("utf-8", errors="replace")
        cmd, self._pending = key_command(self._pending)
        return cmd
