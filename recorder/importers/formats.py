"""Files from other recorders -> takes: format guessing and the one write path of every importer."""

from __future__ import annotations

import dataclasses
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from demoreel.recorder.importers import bvh, kinect_csv, ntu
from demoreel.schemas.arrays import SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.outputs import TAKE, check_output
from demoreel.schemas.take import TakeMeta, write_take

FORMATS = ("kinect-csv", "ntu", "bvh")


def guess_format(path: str | Path) -> str:
    """``"kinect-csv"``, ``"ntu"`` or ``"bvh"`` from the first bytes of the file; ``InputError``
    if none."""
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
    if text.lstrip("\ufeff").lstrip().upper().startswith("HIERARCHY"):
        return "bvh"
    raise InputError(
        path,
        "line 1",
        "not a Kinect CSV (header with a time and joint columns), an NTU .skeleton file or a BVH file; pass --format",
    )


def read_frames(path: str | Path, fmt: str | None = None, *, body: int = 0) -> SkeletonFrames:
    """Frames of a Kinect CSV, NTU or BVH file (format guessed when ``fmt`` is None; a BVH
    file with its naming and units guessed, :func:`~demoreel.recorder.importers.bvh.read_bvh_take`)."""
    fmt = fmt or guess_format(path)
    if fmt == "bvh":
        return bvh.read_bvh_take(path).frames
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
    bvh_map: bvh.BvhMap | None = None,
    scale: float | None = None,
    **meta: str | int | None,
) -> tuple[Path, SkeletonFrames]:
    """Import ``path`` as the new take ``out`` (written atomically; nothing is left on failure;
    an existing ``out`` is an error, never overwritten).

    ``meta`` overrides fields of :class:`~demoreel.schemas.take.TakeMeta` (``subject``, ``label``,
    ``take``, ``notes``); ``None`` values are ignored. NTU file names fill in subject (performer),
    label (action) and take (replication) unless given. A BVH file is read with ``bvh_map``
    (guessed when None) and ``scale`` (metres per file unit; from the map or guessed when
    None), and its take records both, and the file's sha256, in the ``import`` metadata.
    """
    path = Path(path)
    out = check_output(out, TAKE, inputs=[path])
    fmt = fmt or guess_format(path)
    records = None
    if fmt == "bvh":
        got = bvh.read_bvh_take(path, bvh_map, scale=scale)
        frames = got.frames
        records = {
            "import": {
                "format": "bvh",
                "file": path.name,
                "sha256": got.sha256,
                "map": got.map.name,
                "joints": json.dumps(got.joints, sort_keys=True),
                "unit": got.unit[0],
                "unit_m": repr(got.unit[1]),
                "frame_time_s": repr(got.frame_time_s),
            }
        }
    else:
        frames = read_frames(path, fmt, body=body)
    mtime = datetime.fromtimestamp(path.stat().st_mtime, UTC)
    fields: dict[str, Any] = {
        "source": f"{fmt} {path.name}",
        "device": "bvh" if fmt == "bvh" else "kinect_v2",
        "frame_rate": ntu.FRAME_RATE if fmt == "ntu" else _frame_rate(frames),
        "recorded_at": mtime.isoformat(timespec="seconds"),
        **(ntu.meta_from_name(path) if fmt == "ntu" else {}),
        **{k: v for k, v in meta.items() if v is not None},
    }
    unknown = set(fields) - {f.name for f in dataclasses.fields(TakeMeta)}
    if unknown:
        raise TypeError(f"unknown take metadata {sorted(unknown)}")
    write_take(out, frames, KINECT_V2_JOINTS, TakeMeta(**fields), records=records)
    return out, frames
