"""A take's recording written to an ``.rrd`` file (its blueprint embedded as the default), and
how to start the viewer that opens it."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from demoreel.replay.rerun.recording import ViewOptions, build_recording
from demoreel.replay.take_view import TakeView
from demoreel.schemas.atomic import written_atomically
from demoreel.schemas.outputs import RRD, check_output


def save_rrd(view: TakeView, out: str | Path, options: ViewOptions = ViewOptions(), **kw: Any) -> Path:
    """Write the take's recording to ``out`` with its blueprint embedded as the default
    (temporary name, then rename). ``out`` may replace an older recording, nothing else.

    The recording is encoded in memory and written by this function, not by rerun's file
    sink: when a disk fills, that sink's writer thread dies and rerun can wait for it forever;
    here a full disk is an ``OSError`` naming ``out``, with nothing left behind.
    """
    inputs = [view.take.path] + ([view.derived.path] if view.derived is not None and view.derived.path else [])
    return save_recording(lambda sink: build_recording(view, options, sink=sink, **kw), out, inputs)


Build = Callable[[Callable[[rr.RecordingStream, rrb.Blueprint], None]], rr.RecordingStream]


def save_recording(build: Build, out: str | Path, inputs: Sequence[Path]) -> Path:
    """Write the recording ``build(sink)`` makes to ``out`` (see :func:`save_rrd`): a take's or a
    task's (:func:`demoreel.replay.rerun.task.build_task_recording`)."""
    return save_recordings([build], out, inputs)


def save_recordings(builds: Sequence[Build], out: str | Path, inputs: Sequence[Path]) -> Path:
    """Write every recording of ``builds`` to the one file ``out``, each its own recording with
    its blueprint, opened side by side in the viewer. Several are merged by ``rerun rrd
    merge`` (an ``.rrd`` ends with an index of its chunks: streams cannot simply be joined)."""
    out = Path(out)
    check_output(out, RRD, inputs=inputs, replace=True, hint="choose another --save")
    with written_atomically(out, replace=True) as tmp:
        if len(builds) == 1:
            _write_synced(tmp, _encoded(builds[0]))
        else:
            _merged(builds, tmp)
    return out


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _merged(builds: Sequence[Build], out: Path) -> None:
    """The recordings of ``builds`` merged into the one file ``out`` by the Rerun CLI."""
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".rrd-parts-") as parts:
        files = [Path(parts) / f"{i}.rrd" for i in range(len(builds))]
        for build, f in zip(builds, files, strict=True):
            _write_synced(f, _encoded(build))
        cmd = [viewer_command(), "rrd", "merge", *map(str, files), "-o", str(out)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            raise OSError(f"{out}: rerun rrd merge failed: {last}")


def _encoded(build: Build) -> bytes:
    """The bytes of the recording ``build(sink)`` makes, encoded in memory."""
    streams: list[rr.BinaryStream] = []

    def to_memory(rec: rr.RecordingStream, bp: rrb.Blueprint) -> None:
        streams.append(
            rr.binary_stream(rec)
        )  # = rec.binary_stream(): rerun types that alias of this function as no method
        rec.send_blueprint(bp, make_active=False, make_default=True)

    try:
        rec = build(to_memory)
        rec.flush()
    finally:  # drained on failure too: rerun warns about a stream dropped with data in it
        data = (streams[0].read(flush=True) if streams else None) or b""
    rec.disconnect()
    return data


def viewer_command() -> str:
    """How to start the Rerun viewer: the one installed beside this interpreter if it is there
    (``.venv/bin/rerun``), else ``rerun`` from PATH."""

    beside = Path(sys.executable).parent / "rerun"
    if beside.exists():
        try:
            return str(beside.relative_to(Path.cwd()))
        except ValueError:
            return str(beside)
    return "rerun"
