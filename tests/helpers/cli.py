"""Running ``demoreel`` as a user does: a subprocess of the CLI, and the live recorder."""

from __future__ import annotations

import os
import select
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


ARTIFACTS = ROOT / "artifacts"


def run_cli(*args: str, check: bool = False, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    """Run ``demoreel ARGS`` as a real subprocess (the installed entry point's module)."""
    proc = subprocess.run(
        [sys.executable, "-m", "demoreel.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=kw.pop("cwd", ROOT),
        **kw,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"demoreel {' '.join(map(str, args))} -> {proc.returncode}\n{proc.stderr}")
    return proc


def read_line(fd: int, timeout: float) -> str:
    """One line from a pipe's descriptor, byte by byte: nothing after it is taken from the
    pipe (a later ``communicate`` gets it), and select() is never fooled by a Python buffer.
    "" at the end of the stream."""
    out = bytearray()
    while not out.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], timeout)
        assert ready, f"no line within {timeout} s: {out.decode(errors='replace')!r}"
        byte = os.read(fd, 1)
        if not byte:
            break
        out += byte
    return out.decode(errors="replace")


def start_recorder(out: Path, *args: str) -> tuple[subprocess.Popen, int]:
    """``demoreel record`` on a free loopback port; returns the process and its port."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "demoreel.cli", "record", "--listen", "127.0.0.1:0", "-o", str(out), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen = []
    while True:  # the live view says where it streams first; Rerun may log its own lines
        line = read_line(proc.stderr.fileno(), 120)
        assert line, f"recorder exited: {seen}"
        seen.append(line)
        if "listening on 127.0.0.1:" in line:
            break
    port = int(line.split("listening on 127.0.0.1:")[1].split(",")[0])
    proc.startup_lines = seen  # type: ignore[attr-defined]
    return proc, port
