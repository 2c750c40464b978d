"""Files from other recorders -> takes: format guessing and the one write path of every importer."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from demoreel.recorder.importers import bvh, kinect_csv, ntu
from demoreel.schemas.arrays import MAX_GAP_S, SkeletonFrames
from demoreel.schemas.errors import InputError, check_input_file
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.outputs import TAKE, check_output
from demoreel.schemas.take import MAX_FRAME_RATE, TakeMeta, write_take

FORMATS = ("kinect-csv", "ntu", "bvh")


def guess_format(path: str | Path) -> str:
    """``"kinect-csv"``, ``"ntu"`` or ``"bvh"`` from the first bytes of the file; ``InputError``
    if none."""
    path = check_input_file(path)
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


@dataclass(frozen=True)
class Imported:
    """What an importer read: the frames of the one body it imports, and the frames (rows,
    body entries) of the file's other bodies, dropped."""

    frames: SkeletonFrames
    other_body_frames: int


def read_frames(path: str | Path, fmt: str | None = None, *, body: int = 0, max_jump_s: float = MAX_GAP_S) -> Imported:
    """Frames of a Kinect CSV, NTU or BVH file (format guessed when ``fmt`` is None; a BVH
    file, one body, with its naming and units guessed,
    :func:`~demoreel.recorder.importers.bvh.read_bvh_take`): of body ``body`` (the N-th to
    appear), consecutive frames at most ``max_jump_s`` apart."""
    fmt = fmt or guess_format(path)
    if fmt == "bvh":
        return Imported(bvh.read_bvh_take(path).frames, 0)
    if fmt == "kinect-csv":
        return Imported(*kinect_csv.read_kinect_csv(path, body=body, max_jump_s=max_jump_s))
    if fmt == "ntu":
        return Imported(*ntu.read_ntu(path, body=body, max_jump_s=max_jump_s))
    raise ValueError(f"unknown format {fmt!r}; one of {FORMATS}")


def _frame_rate(path: Path, frames: SkeletonFrames) -> float:
    """Frames per second from the median step (robust to the gaps of dropped frames);
    ``InputError`` past the ``MAX_FRAME_RATE`` a take's record may hold (no tracker gives it,
    and the take written would not read back)."""
    if len(frames) < 2:
        return ntu.FRAME_RATE
    rate = round(1e9 / float(np.median(np.diff(frames.stamp_ns))), 3)
    if not 0 < rate <= MAX_FRAME_RATE:
        raise InputError(
            path,
            "",
            f"its frames come {rate:g} times a second (the median step): not a tracker's rate, "
            f"at most {MAX_FRAME_RATE:g} Hz",
        )
    return rate


def import_take(
    path: str | Path,
    out: str | Path,
    fmt: str | None = None,
    *,
    body: int = 0,
    max_jump_s: float = MAX_GAP_S,
    bvh_map: bvh.BvhMap | None = None,
    scale: float | None = None,
    **meta: str | int | None,
) -> tuple[Path, Imported]:
    """Import ``path`` as the new take ``out`` (written atomically; nothing is left on failure;
    an existing ``out`` is an error, never overwritten).

    ``meta`` overrides fields of :class:`~demoreel.schemas.take.TakeMeta` (``subject``, ``label``,
    ``take``, ``notes``); ``None`` values are ignored, a value the record cannot hold is an
    ``InputError`` before anything is read. NTU file names fill in subject (performer), label
    (action) and take (replication) unless given. ``body``: which body to import, the N-th to
    appear (the others are dropped and counted); ``max_jump_s``: a longer step between frames
    is refused. A BVH file is read with ``bvh_map`` (guessed when None) and ``scale`` (metres
    per file unit; from the map or guessed when None), and its take records both, and the
    file's sha256, in the ``import`` metadata.
    """
    path = Path(path)
    given = TakeMeta.options(meta)
    unknown = set(meta) - {f.name for f in dataclasses.fields(TakeMeta)}
    if unknown:
        raise TypeError(f"unknown take metadata {sorted(unknown)}")
    out = check_output(out, TAKE, inputs=[path])
    check_input_file(path)
    fmt = fmt or guess_format(path)
    records = None
    if fmt == "bvh":
        got = bvh.read_bvh_take(path, bvh_map, scale=scale)
        imported = Imported(got.frames, 0)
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
        imported = read_frames(path, fmt, body=body, max_jump_s=max_jump_s)
    frames = imported.frames
    mtime = datetime.fromtimestamp(path.stat().st_mtime, UTC)
    fields: dict[str, Any] = {
        "source": f"{fmt} {path.name}",
        "device": "bvh" if fmt == "bvh" else "kinect_v2",
        "frame_rate": ntu.FRAME_RATE if fmt == "ntu" else _frame_rate(path, frames),
        "recorded_at": mtime.isoformat(timespec="seconds"),
        **(ntu.meta_from_name(path) if fmt == "ntu" else {}),
        **given,
    }
    write_take(out, frames, KINECT_V2_JOINTS, TakeMeta(**fields), records=records)
    return out, imported
