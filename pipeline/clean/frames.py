"""Stage 1: the right arm's wrist, hand and thumb from the camera frame into the robot frame.

The robot frame (Baxter's ``base`` orientation: +x forward from the demonstrator, +y to the
demonstrator's left, +z up) has its origin at the demonstrator's SpineBase. With t the
SpineBase in camera coordinates (docs/method.md, step 1; the thesis's eq. 3.6)::

    x_robot = t_z - z_cam,   y_robot = t_x - x_cam,   z_robot = y_cam - t_y

i.e. ``p_robot = CAMERA_TO_ROBOT @ (p_cam - t)``, a proper rotation (det +1), so angles and
cosines are the same in both frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from demoreel.schemas.arrays import SkeletonFrames
from demoreel.schemas.layouts import INFERRED, NOT_TRACKED, REQUIRED_JOINTS

# Rows: robot axes in camera coordinates (robot x = -camera z, y = -camera x, z = camera y).
CAMERA_TO_ROBOT = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

_ROBOT_AXES = np.argmax(np.abs(CAMERA_TO_ROBOT), axis=1)
_ROBOT_SIGNS = CAMERA_TO_ROBOT[np.arange(3), _ROBOT_AXES]

ARM_JOINTS: tuple[str, str, str] = ("WristRight", "HandRight", "ThumbRight")


@dataclass(frozen=True)
class FrameStats:
    """Stage 1's counts, in records (one per frame).

    Attributes
    ----------
    records : frames of the take's body (the first frame's)
    other_body : frames of other bodies, dropped before stage 1 (a take follows one person)
    not_tracked : records whose least-tracked joint of SpineBase, wrist, hand and thumb is NotTracked
    inferred : records whose least-tracked of those joints is Inferred
    non_finite : records where one of those points has no finite robot-frame position
    """

    records: int
    not_tracked: int
    inferred: int
    non_finite: int
    other_body: int = 0


class TakeError(ValueError):
    """Arrays a stage cannot work on; the runner reports it as ``InputError(take, where, what)``."""

    def __init__(self, where: str, what: str) -> None:
        self.where, self.what = where, what
        super().__init__(f"{where}: {what}")


@dataclass(frozen=True)
class ArmRecords:
    """N records of the right arm in the robot frame, relative to the SpineBase origin.

    Attributes
    ----------
    stamp_ns : (N,) int64, device time
    points_robot_m : (N, 3, 3) float64, ``[record, point, axis]``, points wrist, hand, thumb;
        non-finite where the tracker (or the origin) gave no number. From
        :func:`arm_in_robot_frame` it is a view of a (3, 3, N) array, which the cleaning uses
        for contiguous per-record arithmetic
    min_state : (N,) uint8, the lowest tracking state of SpineBase, wrist, hand and thumb
        (0 NotTracked, 1 Inferred, 2 Tracked)
    origin_cam_m : (N, 3) float64, the origin used for each record, camera frame
    """

    stamp_ns: np.ndarray
    points_robot_m: np.ndarray
    min_state: np.ndarray
    origin_cam_m: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)


def camera_to_robot(points_cam_m: np.ndarray, origin_cam_m: np.ndarray) -> np.ndarray:
    """Robot-frame coordinates of camera-frame points.

    Parameters
    ----------
    points_cam_m : (..., 3) metres, camera frame
    origin_cam_m : (..., 3) metres, camera frame, broadcast against ``points_cam_m``

    Returns
    -------
    (..., 3) float64 metres, robot frame, origin at ``origin_cam_m``
    """
    # CAMERA_TO_ROBOT is a signed permutation; applying it as one (a gather and a sign) is
    # several times faster than a matmul over 3-vectors and gives the same numbers
    p = np.asarray(points_cam_m, np.float64)[..., _ROBOT_AXES]
    d = p - np.asarray(origin_cam_m, np.float64)[..., _ROBOT_AXES]
    d *= _ROBOT_SIGNS
    return d


def robot_to_camera(points_robot_m: np.ndarray, origin_cam_m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`camera_to_robot` (for generators and tests)."""
    return np.asarray(points_robot_m, np.float64) @ CAMERA_TO_ROBOT + np.asarray(origin_cam_m, np.float64)


def origin_of(spine_base_cam_m: np.ndarray, mode: Literal["frame", "median"]) -> np.ndarray:
    """(N, 3) origin per frame: each frame's own SpineBase, or the take's median SpineBase
    (per coordinate, over frames where it is finite) repeated."""
    sb = np.asarray(spine_base_cam_m, np.float64)
    if mode == "frame":
        return sb
    finite = np.isfinite(sb).all(axis=1)
    if not finite.any():
        raise TakeError("SpineBase", "no frame has a finite SpineBase for the median origin")
    return np.broadcast_to(np.median(sb[finite], axis=0), sb.shape)


def arm_in_robot_frame(
    frames: SkeletonFrames, joint_names: tuple[str, ...], origin: Literal["frame", "median"] = "frame"
) -> tuple[ArmRecords, FrameStats]:
    """Stage 1: wrist, hand and thumb of every frame in the robot frame.

    Returns the records and their :class:`FrameStats`; a ``TakeError`` when the layout lacks a
    joint of ``demoreel.schemas.layouts.REQUIRED_JOINTS``.
    """
    missing = [j for j in REQUIRED_JOINTS if j not in joint_names]
    if missing:
        raise TakeError(f"layout {frames.layout}", f"lacks the joint(s) {', '.join(missing)} the cleaning needs")
    cols = [joint_names.index(j) for j in ("SpineBase", *ARM_JOINTS)]
    # one gather of the four joints, then a (joint, axis, record) float64 layout so that every
    # per-record operation here and in the cleaning runs over contiguous memory
    soa = np.ascontiguousarray(np.take(frames.positions, cols, axis=1).transpose(1, 2, 0), np.float64)
    org = np.array(origin_of(soa[0].T, origin)).T  # (3, N)
    robot = np.empty((3, 3, len(frames)))  # (point, robot axis, record)
    for r, (axis, sign) in enumerate(zip(_ROBOT_AXES, _ROBOT_SIGNS, strict=True)):  # 3 axes, not records
        np.subtract(soa[1:, axis], org[axis], out=robot[:, r])
        robot[:, r] *= sign
    pts = np.moveaxis(robot, 2, 0)  # = camera_to_robot(points, origin), as an (N, 3, 3) view
    st = np.take(frames.tracking_state, cols, axis=1)
    min_state = np.minimum(np.minimum(st[:, 0], st[:, 1]), np.minimum(st[:, 2], st[:, 3]))
    stats = FrameStats(
        records=len(frames),
        not_tracked=int((min_state == NOT_TRACKED).sum()),
        inferred=int((min_state == INFERRED).sum()),
        non_finite=int((~np.isfinite(robot.sum(axis=(0, 1)))).sum()),  # NaN or inf sums to one
    )
    return ArmRecords(np.asarray(frames.stamp_ns, np.int64), pts, min_state, org.T), stats
