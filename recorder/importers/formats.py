"""Files from other recorders -> takes: format guessing and the one write path of every importer."""

from __future__ import annotations

import dataclasses
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from demoreel.recorder.importers import kinect_csv, ntu
from demoreel.schemas.arrays import SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.outputs import TAKE, check_output
from demoreel.schemas.take import TakeMeta, write_take

FORMATS = ("kinect-csv", "ntu")


def guess_format(path: str | Path) -> str:
    """``"kinect-csv"`` or ``"ntu"`` from the first bytes of the file; ``InputError`` if neither."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "", "is a directory") from None
    if not head.strip():
        raise InputError(path, "line 1", "empty file")
    text = head.decode("utf-8", errors="replace").replace("\r\n", "\n")
    if kinect_csv.looks_like_kinect_csv(text):
        return "kinect-csv"
    if ntu.looks_like_ntu(text):
        return "ntu"
    raise InputError(
        path,
        "line 1",
        "neither a Kinect CSV (header with a time and joint columns) nor an NTU .skeleton file; pass --format",
    )


def read_frames(path: str | Path, fmt: str | None = None, *, body: int = 0) -> SkeletonFrames:
    """Frames of a Kinect CSV or NTU file (format guessed when ``fmt`` is None)."""
    fmt = fmt or guess_format(path)
    if fmt == "kinect-csv":
        return kinect_csv.read_kinect_csv(path)
    if fmt == "ntu":
        return ntu.read_ntu(path, body=body)
    raise ValueError(f"unknown format {fmt!r}; one of {FORMATS}")


def _frame_rate(frames: SkeletonFrames) -> float:
    """Frames per second from the median step (robust to the gaps of dropped frames)."""
    if len(frames) < 2:
        return ntu.FRAME_RATE
    return round(1e9 / float(np.median(np.diff(frames.stamp_ns))), 3)


def import_take(
    path: str | Path,
    out: str | Path,
    fmt: str | None = None,
    *,
    body: int = 0,
    **meta: str | int | None,
) -> tuple[Path, SkeletonFrames]:
    """Import ``path`` as the new take ``out`` (written atomically; nothing is left on failure;
    an existing ``out`` is an error, never overwritten).

    ``meta`` overrides fields of :class:`~demoreel.schemas.take.TakeMeta` (``subject``, ``label``,
    ``take``, ``notes``); ``None`` values are ignored. NTU file names fill in subject (performer),
    label (action) and take (replication) unless given.
    """
    path = Path(path)
    out = check_output(out, TAKE, inputs=[path])
    fmt = fmt or guess_format(path)
    frames = read_frames(path, fmt, body=body)
    mtime = datetime.fromtimestamp(path.stat().st_mtime, UTC)
    fields: dict[str, Any] = {
        "source": f"{fmt} {path.name}",
        "device": "kinect_v2",
        "frame_rate": ntu.FRAME_RATE if fmt == "ntu" else _frame_rate(frames),
        "recorded_at": mtime.isoformat(timespec="seconds"),
        **(ntu.meta_from_name(path) if fmt == "ntu" else {}),
        **{k: v for k, v in meta.items() if v is not None},
    }
    unknown = set(fields) - {f.name for f in dataclasses.fields(TakeMeta)}
    if unknown:
        raise TypeError(f"unknown take metadata {sorted(unknown)}")
    write_take(out, frames, KINECT_V2_JOINTS, TakeMeta(**fields))
    return out, frames
