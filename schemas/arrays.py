"""Take data as arrays: skeleton frames and stamped poses, vectorised over a leading axis.

Pure types (numpy only): the stages compute on them without importing a codec or a file
reader; :mod:`demoreel.schemas.codec` turns them into CDR payloads and back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000  # nanoseconds per second: every stamp is an integer count of them


@dataclass(frozen=True)
class SkeletonFrames:
    """Frames of one layout as arrays, N frames of J joints.

    Attributes
    ----------
    stamp_ns : (N,) int64
        Device time of each frame, nanoseconds.
    body_id : (N,) uint64
    positions : (N, J, 3) float32
        Joint positions in metres, camera frame.
    tracking_state : (N, J) uint8
        0 NotTracked, 1 Inferred, 2 Tracked.
    layout : str
    frame_id : str
        The camera frame.
    """

    stamp_ns: np.ndarray
    body_id: np.ndarray
    positions: np.ndarray
    tracking_state: np.ndarray
    layout: str
    frame_id: str

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass(frozen=True)
class PoseSeries:
    """N stamped poses in one frame.

    Attributes
    ----------
    stamp_ns : (N,) int64
    position : (N, 3) float64, metres
    quat_xyzw : (N, 4) float64, unit quaternions in ROS order x, y, z, w
    frame_id : str
    """

    stamp_ns: np.ndarray
    position: np.ndarray
    quat_xyzw: np.ndarray
    frame_id: str

    def __len__(self) -> int:
        return len(self.stamp_ns)
