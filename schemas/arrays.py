"""Take data as arrays: skeleton frames and stamped poses, vectorised over a leading axis.

Pure types (numpy only): the stages compute on them without importing a codec or a file
reader; :mod:`demoreel.schemas.codec` turns them into CDR payloads and back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000  # nanoseconds per second: every stamp is an integer count of them
# Stamps are written as builtin_interfaces/Time, whose seconds are an int32: device times run
# from 0 to 2**31 - 1 s (68 years of sensor uptime).
MAX_STAMP_NS = (2**31 - 1) * NS
# Consecutive frames of one take are at most this far apart: `record` drops a frame further
# ahead (--max-jump), the importers refuse one, the cleaning refuses a take with a longer gap
# ("split the take"). Bounding the gaps bounds the windows a take can ask for by its frames.
MAX_GAP_S = 60.0
# A tracker joint further than this from the camera (or a value float32 cannot hold) is not a
# position: the one bound the importers, the live recorder and the take reader share.
MAX_POSITION_M = 100.0


def within_position_bound(values_m: np.ndarray) -> np.ndarray:
    """(...) bool: where ``values_m`` (metres) is a finite number within ``MAX_POSITION_M``."""
    with np.errstate(invalid="ignore"):
        return np.abs(np.asarray(values_m, np.float64)) <= MAX_POSITION_M


def first_body(body_id: np.ndarray) -> np.ndarray:
    """(N,) bool: the frames of the body of the first frame. A take holds one person: a
    tracker that follows several (Kinect v2 tracks six) sends each its own id, and every
    reader keeps the first frame's and drops (and counts) the others' frames."""
    body_id = np.asarray(body_id)
    return body_id == body_id[0] if len(body_id) else np.zeros(0, bool)


UNIT_QUAT_TOLERANCE = 1e-3  # |norm - 1| a stored quaternion may be off by and still be a rotation


def valid_poses(position_m: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """(N,) bool: where pose k is one, a position (N, 3) within bound and a quaternion (N, 4)
    of unit length (what every reader of poses written by others checks)."""
    with np.errstate(invalid="ignore"):
        unit = np.abs(np.linalg.norm(quat_xyzw, axis=1) - 1) < UNIT_QUAT_TOLERANCE
    return within_position_bound(position_m).all(axis=1) & unit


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

    def subset(self, keep: np.ndarray) -> SkeletonFrames:
        """The frames where the (N,) bool ``keep`` is true."""
        return SkeletonFrames(
            self.stamp_ns[keep],
            self.body_id[keep],
            self.positions[keep],
            self.tracking_state[keep],
            self.layout,
            self.frame_id,
        )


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
