"""Import NTU RGB+D ``.skeleton`` text files (Kinect v2, 25 joints, 30 Hz, no time stamps).

Layout of a file (docs/formats/ntu.md): the frame count; per frame a body count; per
body a line ``bodyID clippedEdges handLeftConfidence handLeftState handRightConfidence
handRightState isRestricted leanX leanY trackingState``, the joint count (25) and one line per
joint ``x y z depthX depthY colorX colorY orientW orientX orientY orientZ trackingState``.

One body is imported (a take follows one person): the N-th distinct ``bodyID`` in order of
first appearance; the other bodies' entries are dropped and counted. Frame k is stamped
``k / 30`` s; frames without that body are skipped, so their absence shows as a gap, of at
most ``max_jump_s`` (60 s).
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from demoreel.schemas.arrays import MAX_GAP_S, MAX_POSITION_M, NS, SkeletonFrames, within_position_bound
from demoreel.schemas.errors import InputError, read_text_input
from demoreel.schemas.layouts import KINECT_V2, KINECT_V2_CAMERA_FRAME, KINECT_V2_JOINTS, NOT_TRACKED

FRAME_RATE = 30.0
N_JOINTS = len(KINECT_V2_JOINTS)
JOINT_FIELDS = 12  # x y z depthX depthY colorX colorY orientW orientX orientY orientZ state
BODY_FIELDS = 10
# NTU file names: setup, camera, performer, replication, action (e.g. S001C002P003R002A013)
NAME_PATTERN = re.compile(r"S(\d{3})C(\d{3})P(\d{3})R(\d{3})A(\d{3})")


@dataclass(frozen=True)
class NtuBodies:
    """Where each body's joint lines are, found by walking the file's counts.

    Attributes
    ----------
    n_frames : frames the file holds
    frame : (B,) int64, frame index of each body entry
    body_id : (B,) uint64, its bodyID
    first_line : (B,) int64, 0-based line of its first joint line
    """

    n_frames: int
    frame: np.ndarray
    body_id: np.ndarray
    first_line: np.ndarray


def looks_like_ntu(head: str) -> bool:
    """True when ``head`` starts like a ``.skeleton`` file: a frame count, then a body count."""
    lines = head.lstrip("\ufeff").split("\n", 2)
    return len(lines) >= 2 and all(line.strip().isdigit() for line in lines[:2])


def _int(path: Path, lines: list[str], i: int, what: str, frame: int | None) -> int:
    where = f"line {i + 1}"
    at = f"frame {frame}: " if frame is not None else ""
    if i >= len(lines):
        raise InputError(path, where, f"{at}file ends where the {what} should be (truncated)")
    text = lines[i].strip()
    try:
        return int(text)
    except ValueError:
        raise InputError(path, where, f"{at}{what} {text!r} is not a whole number") from None


def scan_bodies(path: Path, lines: list[str]) -> NtuBodies:
    """Walk the counts of the file; ``InputError`` at the line where the structure breaks.

    Each frame's start depends on the body counts before it, so this one walk is sequential;
    it touches only count and body lines, the joint lines are parsed in bulk afterwards.
    """
    n_frames = _int(path, lines, 0, "frame count", None)
    frames, ids, starts = [], [], []
    i = 1
    for f in range(n_frames):
        n_bodies = _int(path, lines, i, "body count", f)
        i += 1
        for b in range(n_bodies):
            if i >= len(lines):
                raise InputError(path, f"line {i + 1}", f"frame {f}: file ends before body {b} (truncated)")
            info = lines[i].split()
            if len(info) != BODY_FIELDS or not (info[0].isascii() and info[0].isdigit()) or int(info[0]) >= 2**64:
                raise InputError(
                    path,
                    f"line {i + 1}",
                    f"frame {f}: body {b}: expected "
                    f"{BODY_FIELDS} body fields starting with the bodyID (an unsigned 64-bit integer), got "
                    f"{lines[i].strip()[:60]!r}",
                )
            n_joints = _int(path, lines, i + 1, "joint count", f)
            if n_joints != N_JOINTS:
                raise InputError(
                    path, f"line {i + 2}", f"frame {f}: body {b}: {n_joints} joints, Kinect v2 has {N_JOINTS}"
                )
            if i + 2 + N_JOINTS > len(lines):
                raise InputError(
                    path,
                    f"line {len(lines) + 1}",
                    f"frame {f}: body {b}: file ends after {len(lines) - i - 2} of {N_JOINTS} joint lines (truncated)",
                )
            frames.append(f)
            ids.append(int(info[0]))
            starts.append(i + 2)
            i += 2 + N_JOINTS
    rest = next((k for k in range(i, len(lines)) if lines[k].strip()), None)
    if rest is not None:
        raise InputError(path, f"line {rest + 1}", f"text after the last of {n_frames} frames")
    return NtuBodies(
        n_frames=n_frames,
        frame=np.asarray(frames, np.int64),
        body_id=np.asarray(ids, np.uint64),
        first_line=np.asarray(starts, np.int64),
    )


USED_FIELDS = [0, 1, 2, JOINT_FIELDS - 1]  # x, y, z and trackingState


def _joint_values(path: Path, lines: list[str], first: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """(M, 25, 4) float64 x, y, z, trackingState of the joint lines of M body entries.

    One pass of pandas' C parser over all of them; a file it cannot read that way (odd
    spacing, NaN, a bad line) takes the line-by-line path, which names the first bad line.
    """
    idx = (first[:, None] + np.arange(N_JOINTS)).ravel().tolist()
    chosen = [lines[k] for k in idx]
    try:
        values = pd.read_csv(
            io.StringIO("\n".join(chosen)),
            sep=" ",
            header=None,
            usecols=USED_FIELDS,
            dtype=np.float64,
            engine="c",
        ).to_numpy()
        if values.shape == (len(chosen), len(USED_FIELDS)) and not np.isnan(values).any():
            return values.reshape(len(first), N_JOINTS, len(USED_FIELDS))
    except (ValueError, pd.errors.ParserError):
        pass
    rows = []
    for n, k in enumerate(idx):
        fields = lines[k].split()
        where, at = f"line {k + 1}", f"frame {frame[n // N_JOINTS]}: joint {KINECT_V2_JOINTS[n % N_JOINTS]}"
        if len(fields) != JOINT_FIELDS:
            raise InputError(path, where, f"{at}: {len(fields)} fields, expected {JOINT_FIELDS}")
        try:
            numbers = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_number(f))
            raise InputError(path, where, f"{at}: {bad!r} is not a number") from None
        rows.append([numbers[i] for i in USED_FIELDS])
    return np.asarray(rows, np.float64).reshape(len(first), N_JOINTS, len(USED_FIELDS))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_ntu(path: str | Path, body: int = 0, *, max_jump_s: float = MAX_GAP_S) -> tuple[SkeletonFrames, int]:
    """Read one body of an NTU ``.skeleton`` file.

    Parameters
    ----------
    body : which body, 0 = the first bodyID to appear in the file
    max_jump_s : the longest the body may be absent between two of its frames

    Returns
    -------
    SkeletonFrames of the frames where that body is present: ``stamp_ns`` = frame index / 30 Hz,
    ``positions`` (N, 25, 3) float32 metres in the camera frame, ``tracking_state`` (N, 25),
    ``body_id`` the NTU bodyID; and the number of body entries of the other bodies, dropped.
    """
    path = Path(path)
    text = read_text_input(path)
    lines = text.split("\n")
    bodies = scan_bodies(path, lines)
    if bodies.n_frames == 0:
        raise InputError(path, "line 1", "the file has no frames")
    distinct = list(dict.fromkeys(bodies.body_id.tolist()))
    if not 0 <= body < len(distinct):
        raise InputError(
            path,
            "",
            f"no body {body}: the file has {len(distinct)} (bodies are numbered from 0 in order of appearance)",
        )
    pick = np.flatnonzero(bodies.body_id == np.uint64(distinct[body]))
    frame = bodies.frame[pick]
    if np.any(np.diff(frame) == 0):
        dup = int(frame[np.flatnonzero(np.diff(frame) == 0)[0]])
        raise InputError(path, f"frame {dup}", f"bodyID {distinct[body]} appears twice")
    away = np.flatnonzero(np.diff(frame) > max_jump_s * FRAME_RATE)
    if len(away):
        k = int(frame[away[0] + 1])
        gap = (k - int(frame[away[0]])) / FRAME_RATE
        raise InputError(
            path,
            f"frame {k}",
            f"bodyID {distinct[body]} is back after {gap:g} s, more than --max-jump {max_jump_s:g} s: not one take",
        )
    values = _joint_values(path, lines, bodies.first_line[pick], frame)
    positions = values[:, :, :3]
    state = values[:, :, 3]
    bad_state = ~np.isin(state, (0, 1, 2))
    bad_pos = ~np.isfinite(positions).all(axis=2) & (state != NOT_TRACKED)
    # inf, or more than float32 holds, is never a position, tracked or not (NaN is "no data")
    too_far = (~np.isnan(positions) & ~within_position_bound(positions)).any(axis=2)
    bad = bad_state | bad_pos | too_far
    if bad.any():
        e, j = np.argwhere(bad)[0]
        line = int(bodies.first_line[pick][e]) + j + 1
        if bad_state[e, j]:
            what = f"tracking state {state[e, j]:g} is not 0, 1 or 2"
        elif too_far[e, j]:
            what = f"a coordinate is not a position (more than {MAX_POSITION_M:g} m from the camera)"
        else:
            what = "non-finite position of a tracked joint"
        raise InputError(path, f"line {line}", f"frame {frame[e]}: joint {KINECT_V2_JOINTS[j]}: {what}")
    frames = SkeletonFrames(
        stamp_ns=frame * NS // int(FRAME_RATE),
        body_id=bodies.body_id[pick],
        positions=positions.astype(np.float32),
        tracking_state=state.astype(np.uint8),
        layout=KINECT_V2,
        frame_id=KINECT_V2_CAMERA_FRAME,
    )
    return frames, len(bodies.body_id) - len(pick)


def meta_from_name(path: str | Path) -> dict[str, str | int]:
    """Take metadata an NTU file name encodes (``S001C002P003R002A013``), empty if none."""
    m = NAME_PATTERN.search(Path(path).name)
    if m is None:
        return {}
    setup, camera, performer, replication, action = m.groups()
    return {
        "subject": f"P{performer}",
        "label": f"A{action}",
        "take": int(replication),
        "notes": f"NTU RGB+D setup S{setup} camera C{camera}",
    }
