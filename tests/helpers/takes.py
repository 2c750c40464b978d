"""Input files of every kind the importers read, and takes made in memory."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from demoreel.schemas.arrays import SkeletonFrames
from demoreel.schemas.layouts import KINECT_V2_JOINTS


def write_csv(
    path: Path,
    stamps,
    positions,
    states=None,
    joints=KINECT_V2_JOINTS,
    *,
    time_col="timestamp",
    case=str,
    state_cols=None,
    extra=None,
) -> Path:
    """A Kinect CSV as the BodyBasics recorder writes it: ``positions`` (N, len(joints), 3)."""
    state_cols = joints if state_cols is None else state_cols
    header = [time_col]
    for j in joints:
        header += [case(f"{j}_{a}") for a in "xyz"]
        if j in state_cols:
            header.append(case(f"{j}_state"))
    rows = []
    for i, t in enumerate(stamps):
        row = [repr(float(t)) if isinstance(t, float) else str(t)]
        for k, j in enumerate(joints):
            row += [repr(float(v)) for v in positions[i, k]]
            if j in state_cols:
                row.append(str(int(states[i, k])))
        rows.append(",".join(row))
    path.write_text(",".join(header + list(extra or [])) + "\n" + "\n".join(rows) + "\n")
    return path


def write_ntu(path: Path, bodies_per_frame, rng) -> dict:
    """An NTU .skeleton file; ``bodies_per_frame[k]`` lists the bodyIDs in frame k.

    Returns {bodyID: (frame indices, (M, 25, 3) float32 positions, (M, 25) states)}.
    """
    truth: dict = {}
    lines = [str(len(bodies_per_frame))]
    for k, ids in enumerate(bodies_per_frame):
        lines.append(str(len(ids)))
        for body in ids:
            p = rng.normal([0, 0, 2.5], 0.4, (25, 3)).astype(np.float32)
            s = rng.choice([1, 2], 25, p=[0.2, 0.8])
            lines.append(f"{body} 0 1 2 1 2 0 0.01 -0.02 2")
            lines.append("25")
            for q, st in zip(p, s, strict=True):
                lines.append(
                    " ".join(repr(float(v)) for v in q) + " 250.1 200.2 900.3 500.4 0.5 0.5 0.5 0.5 " + str(st)
                )
            f, ps, ss = truth.setdefault(body, ([], [], []))
            f.append(k), ps.append(p), ss.append(s)
    path.write_text("\n".join(lines) + "\n")
    return {b: (np.array(f), np.stack(p), np.stack(s)) for b, (f, p, s) in truth.items()}


def make_frames(n: int = 60, seed: int = 0, t0_ns: int = 7_000_000_000) -> SkeletonFrames:
    """30 Hz frames with some joints not tracked (NaN, state 0) and some inferred."""
    rng = np.random.default_rng(seed)
    pos = rng.normal([0, 0, 2], 0.3, (n, 25, 3)).astype(np.float32)
    states = rng.choice([0, 1, 2], (n, 25), p=[0.05, 0.15, 0.8]).astype(np.uint8)
    states[:, [0, 10, 11, 24]] = 2
    pos[states == 0] = np.nan
    return SkeletonFrames(
        stamp_ns=t0_ns + np.arange(n, dtype=np.int64) * 1_000_000_000 // 30,
        body_id=np.full(n, 72057594037927999, np.uint64),
        positions=pos,
        tracking_state=states,
        layout="kinect_v2",
        frame_id="kinect_v2_camera",
    )


def rosbags_messages(path: Path) -> dict[str, list]:
    """Every message of every channel, decoded by rosbags from the definitions stored in the file."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:  # no default typestore: only the file's definitions
        for conn, _, raw in reader.messages(connections=reader.connections):
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def digests(*paths: Path) -> dict[str, str]:
    """sha256 of every file at or under ``paths`` (hidden ones included): equal before and
    after a command means it changed no input and left nothing behind there."""
    out = {}
    for root in map(Path, paths):
        for p in [root] if root.is_file() else sorted(q for q in root.rglob("*") if q.is_file()):
            out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out
