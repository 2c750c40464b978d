"""Episodes in one session: ``demoreel record --episodes`` on a pseudo-terminal, driven by
keystrokes and a sender; every finished take is safe whatever happens next."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import ROOT
from helpers.takes import make_frames

from demoreel.recorder import live
from demoreel.recorder.live.keys import key_command
from demoreel.schemas.take import read_take


def test_keys_map_to_commands():
    assert key_command("n") == ("end", "")
    assert key_command("xr") == ("rerecord", "")
    assert key_command("\x1b[C\x1b[D") == ("end", "\x1b[D")
    assert key_command("\x1b[") == (None, "\x1b[")  # the rest of an arrow is still coming
    assert key_command("\x1b") == ("stop", "")
    assert key_command("Q") == ("stop", "")
    assert key_command("zz") == (None, "")


class Session:
    """``demoreel record --episodes`` with a pseudo-terminal as its standard input."""

    def __init__(self, out: Path, *args: str) -> None:
        self.master, slave = os.openpty()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "demoreel.cli", "record", "--listen", "127.0.0.1:0", "-o", str(out), *args],
            cwd=ROOT,
            stdin=slave,
            stderr=subprocess.PIPE,
        )
        os.close(slave)
        self.lines: list[str] = []
        self._buffer = b""  # read from the pipe's descriptor: select() sees no Python buffer
        line = self.wait("listening on 127.0.0.1:")
        self.port = int(line.split("listening on 127.0.0.1:")[1].split(",")[0])

    def wait(self, text: str, timeout: float = 120) -> str:
        """The next stderr line holding ``text`` (the recorder says what it does, line by line)."""
        fd = self.proc.stderr.fileno()
        while True:
            while b"\n" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\n", 1)
                line = raw.decode() + "\n"
                self.lines.append(line)
                if text in line:
                    return line
            ready, _, _ = select.select([fd], [], [], timeout)
            assert ready, f"no {text!r} in {self.lines}"
            data = os.read(fd, 65536)
            assert data, f"recorder ended before {text!r}: {self.lines}"
            self._buffer += data

    def key(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def send(self, frames) -> None:
        assert live.send_frames(frames, "127.0.0.1", self.port, speed=20.0) == len(frames)

    def finish(self) -> str:
        _, err = self.proc.communicate(timeout=60)
        os.close(self.master)
        return "".join(self.lines) + (self._buffer + err).decode()


@pytest.mark.slow
def test_episodes_on_a_terminal_end_rerecord_and_stop(tmp_path):
    out = tmp_path / "session"
    s = Session(out, "--episodes", "3", "--label", "pour", "--subject", "ann", "--episode-s", "600", "--reset-s", "0.2")
    assert "keys: n end the episode" in s.lines[-1]
    first, second, again = (make_frames(30, seed=k) for k in range(3))
    third_part = make_frames(10, seed=3)
    s.wait("episode 1: recording")
    s.send(first)
    s.key("n")  # end episode 1 early
    s.wait("episode 1: ")
    assert (out / "pour-001.mcap").exists()  # safe on disk before the next one starts
    s.wait("episode 2: recording")
    s.send(second)
    s.key("r")  # that one was wrong: again
    s.wait("moved to")
    s.wait("episode 2: recording")
    s.send(again)
    s.key("\x1b[C")  # the right arrow ends it too
    s.wait("episode 2: ")
    s.wait("episode 3: recording")
    s.send(third_part)
    s.key("q")  # stop: the take in progress is finished and kept
    err = s.finish()
    assert s.proc.returncode == 0, err
    assert "done: 3 takes" in err and "1 moved to" in err
    assert sorted(p.name for p in out.iterdir()) == [".rejected", "pour-001.mcap", "pour-002.mcap", "pour-003.mcap"]
    for name, sent, number in (("pour-001", first, 1), ("pour-002", again, 2), ("pour-003", third_part, 3)):
        take = read_take(out / f"{name}.mcap")
        np.testing.assert_array_equal(take.skeleton.positions, sent.positions)
        assert (take.meta.label, take.meta.subject, take.meta.take) == ("pour", "ann", number)
    rejected = read_take(out / ".rejected" / "pour-002.1.mcap")  # never deleted: moved aside
    np.testing.assert_array_equal(rejected.skeleton.positions, second.positions)


@pytest.mark.slow
def test_a_killed_session_keeps_every_finished_episode(tmp_path):
    out = tmp_path / "s"
    s = Session(out, "--episodes", "5", "--label", "pick", "--episode-s", "600", "--reset-s", "0")
    s.wait("episode 1: recording")
    done = make_frames(20, seed=9)
    s.send(done)
    s.key("n")
    s.wait("episode 2: recording")
    s.send(make_frames(20, seed=10))
    s.proc.send_signal(signal.SIGKILL)  # the worst that can happen to the next one
    s.proc.wait(timeout=30)
    os.close(s.master)
    np.testing.assert_array_equal(read_take(out / "pick-001.mcap").skeleton.positions, done.positions)
    assert (out / "pick-002.mcap.part").exists() and not (out / "pick-002.mcap").exists()  # for `recover`


def test_episodes_refuse_to_start_over_a_take(tmp_path, cli):
    out = tmp_path / "s"
    out.mkdir()
    (out / "pour-002.mcap").write_bytes(b"an earlier session's take")
    proc = cli("record", "--listen", "127.0.0.1:0", "-o", out, "--episodes", "3", "--label", "pour")
    assert proc.returncode == 2 and "pour-002.mcap" in proc.stderr and proc.stderr.count("\n") == 1
    assert (out / "pour-002.mcap").read_bytes() == b"an earlier session's take"
    proc = cli("record", "--listen", "127.0.0.1:0", "-o", out, "--episodes", "3")
    assert proc.returncode == 2 and "--label" in proc.stderr
