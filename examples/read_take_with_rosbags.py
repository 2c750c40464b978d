"""Read a take without demoreel: rosbags, from the schemas the file carries.

Every demoreel file is MCAP with profile ``ros2`` and CDR messages, and each channel's schema
is the complete ROS 2 definition text (``demoreel_msgs/msg/SkeletonFrame`` with its
dependencies), so any ROS 2 tool reads it. This script prints the take's metadata and, for the
right wrist, how often it was tracked and the path it took in the camera frame.

    .venv/bin/python examples/read_take_with_rosbags.py demo-out/pour.mcap

Only ``rosbags`` (the messages), ``mcap`` (the metadata records, which rosbags does not read)
and ``numpy`` are imported.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("take", type=Path)
    args = ap.parse_args()

    with AnyReader([args.take]) as reader:  # registers the file's own message definitions
        (skeleton,) = [c for c in reader.connections if c.topic == "/skeleton"]
        stamps, wrist, state, layout = [], [], [], None
        for connection, _, raw in reader.messages(connections=[skeleton]):
            msg = reader.deserialize(raw, connection.msgtype)
            layout = layout or msg.layout
            positions = np.asarray(msg.positions, np.float32).reshape(-1, 3)
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            wrist.append(positions)
            state.append(np.asarray(msg.tracking_state))
    # the layout's joint names are a metadata record of the file
    with open(args.take, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    joints = json.loads(meta[f"layout.{layout}"]["joints"])
    j = joints.index("WristRight")
    t = np.asarray(stamps)
    w = np.stack(wrist)[:, j]
    tracked = np.stack(state)[:, j] == 2
    print(
        f"{args.take.name}: {meta['take']['label']} by {meta['take']['subject']}, {len(t)} frames over {t[-1] - t[0]:.1f} s"
    )
    print(f"right wrist tracked in {100 * tracked.mean():.1f}% of the frames")
    lo, hi = np.nanmin(w, axis=0), np.nanmax(w, axis=0)
    print(
        "right wrist in the camera frame (m): "
        + ", ".join(f"{a} {a0:.3f}..{a1:.3f}" for a, a0, a1 in zip("xyz", lo, hi, strict=True))
    )


if __name__ == "__main__":
    main()
