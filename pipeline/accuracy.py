"""Accuracy of cleaned poses against a synthetic take's ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from demoreel.schemas.arrays import PoseSeries


@dataclass(frozen=True)
class Accuracy:
    """RMSE of ``poses`` cleaned poses against the ground truth: position in cm, orientation
    (the angle of the relative rotation) in degrees; None without poses or truth."""

    position_rmse_cm: float | None
    orientation_rmse_deg: float | None
    poses: int

    def to_json(self) -> dict:
        return {
            "position_rmse_cm": self.position_rmse_cm,
            "orientation_rmse_deg": self.orientation_rmse_deg,
            "poses": self.poses,
        }


def truth_at(ground_truth: PoseSeries, stamp_ns: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """The ground truth at ``stamp_ns`` (M,): positions (M, 3) by linear interpolation and
    rotations by slerp; stamps outside its span take its end values."""
    gt_t = (ground_truth.stamp_ns - ground_truth.stamp_ns[0]) / 1e9
    t = np.clip((np.asarray(stamp_ns) - ground_truth.stamp_ns[0]) / 1e9, gt_t[0], gt_t[-1])
    gt_p = np.column_stack([np.interp(t, gt_t, ground_truth.position[:, i]) for i in range(3)])
    return gt_p, Slerp(gt_t, Rotation.from_quat(ground_truth.quat_xyzw))(t)


def accuracy(pose: PoseSeries, ground_truth: PoseSeries, offsets_m) -> Accuracy:
    """RMSE of ``pose`` against the ground truth taken at the pose stamps (:func:`truth_at`).

    Ground truth has no offsets, so the configured offsets (metres, robot frame) are
    subtracted from ``pose`` first.
    """
    if len(pose) == 0 or len(ground_truth) < 2:
        return Accuracy(None, None, len(pose))
    gt_p, gt_r = truth_at(ground_truth, pose.stamp_ns)
    err_p = pose.position - np.asarray(offsets_m, np.float64) - gt_p
    angle = (Rotation.from_quat(pose.quat_xyzw) * gt_r.inv()).magnitude()
    return Accuracy(
        position_rmse_cm=float(100 * np.sqrt((err_p**2).sum(axis=1).mean())),
        orientation_rmse_deg=float(np.degrees(np.sqrt((angle**2).mean()))),
        poses=len(pose),
    )
