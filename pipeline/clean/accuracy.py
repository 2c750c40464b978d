"""Accuracy of cleaned poses against a synthetic take's ground truth: errors, and how fast the
orientation turns between consecutive poses against how fast the truth did."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.robot.rotations import (
    normalized,
    quat_angle_rad,
    quat_inverse,
    quat_multiply,
    quat_xyzw_from_rotvec,
    rotvec_from_quat_xyzw,
)
from demoreel.schemas.arrays import PoseSeries


@dataclass(frozen=True)
class Accuracy:
    """Cleaned poses against the ground truth; the fields are None without poses or truth.

    Attributes
    ----------
    position_rmse_cm : RMSE of the position, cm
    orientation_rmse_deg : RMSE of the angle of the relative rotation, degrees
    poses : cleaned poses compared
    max_orientation_step_deg : the largest rotation between consecutive cleaned poses, degrees
    truth_max_orientation_step_deg : the same for the ground truth at the poses' stamps: how
        fast the hand really turned over the same steps
    max_orientation_step_excess_deg : the largest amount, over the steps, by which a cleaned
        step turned more than the truth's step (negative: never); None with fewer than 2 poses
    """

    position_rmse_cm: float | None
    orientation_rmse_deg: float | None
    poses: int
    max_orientation_step_deg: float | None = None
    truth_max_orientation_step_deg: float | None = None
    max_orientation_step_excess_deg: float | None = None

    def to_json(self) -> dict:
        return {
            "position_rmse_cm": self.position_rmse_cm,
            "orientation_rmse_deg": self.orientation_rmse_deg,
            "poses": self.poses,
            "max_orientation_step_deg": self.max_orientation_step_deg,
            "truth_max_orientation_step_deg": self.truth_max_orientation_step_deg,
            "max_orientation_step_excess_deg": self.max_orientation_step_excess_deg,
        }


def orientation_steps_deg(quat_xyzw: np.ndarray) -> np.ndarray:
    """(M - 1,) rotation angle, degrees, between consecutive quaternions (M, 4)."""
    q = normalized(np.asarray(quat_xyzw, np.float64).reshape(-1, 4))
    return np.degrees(quat_angle_rad(quat_multiply(q[1:], quat_inverse(q[:-1])))) if len(q) > 1 else np.zeros(0)


def truth_at(ground_truth: PoseSeries, stamp_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ground truth at ``stamp_ns`` (M,): positions (M, 3) by linear interpolation and
    orientations ``quat_xyzw`` (M, 4) by slerp; stamps outside its span take its end values."""
    gt_t = (ground_truth.stamp_ns - ground_truth.stamp_ns[0]) / 1e9
    t = np.clip((np.asarray(stamp_ns) - ground_truth.stamp_ns[0]) / 1e9, gt_t[0], gt_t[-1])
    gt_p = np.column_stack([np.interp(t, gt_t, ground_truth.position[:, i]) for i in range(3)])
    return gt_p, slerp_at(gt_t, ground_truth.quat_xyzw, t)


def slerp_at(t_known: np.ndarray, quat_xyzw: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Orientations ``quat_xyzw`` (M, 4) at times ``t`` (M,) by slerp between the quaternions
    ``quat_xyzw`` (N, 4) known at increasing times ``t_known`` (N,), N >= 2; ``t`` within their span.

    What ``scipy.spatial.transform.Slerp`` gives (the shortest arc, in the hemisphere of the
    interval's first quaternion), computed only for the intervals ``t`` falls in.
    """
    if not np.all(np.diff(t_known) > 0):
        raise ValueError("slerp needs strictly increasing times")
    i = np.clip(np.searchsorted(t_known, t, side="right") - 1, 0, len(t_known) - 2)
    frac = (t - t_known[i]) / (t_known[i + 1] - t_known[i])
    q0, q1 = normalized(quat_xyzw[i]), normalized(quat_xyzw[i + 1])
    step = quat_xyzw_from_rotvec(rotvec_from_quat_xyzw(quat_multiply(quat_inverse(q0), q1)) * frac[:, None])
    return quat_multiply(q0, step)


def accuracy(pose: PoseSeries, ground_truth: PoseSeries, offsets_m: Sequence[float] | np.ndarray) -> Accuracy:
    """RMSE of ``pose`` against the ground truth taken at the pose stamps (:func:`truth_at`).

    Ground truth has no offsets, so the configured offsets (metres, robot frame) are
    subtracted from ``pose`` first.
    """
    if len(pose) == 0 or len(ground_truth) < 2:  # nothing to compare: no pose, or no truth to slerp
        return Accuracy(None, None, 0)
    gt_p, gt_q = truth_at(ground_truth, pose.stamp_ns)
    err_p = pose.position - np.asarray(offsets_m, np.float64) - gt_p
    angle = quat_angle_rad(quat_multiply(normalized(pose.quat_xyzw), quat_inverse(gt_q)))
    step, truth_step = orientation_steps_deg(pose.quat_xyzw), orientation_steps_deg(gt_q)
    return Accuracy(
        position_rmse_cm=float(100 * np.sqrt((err_p**2).sum(axis=1).mean())),
        orientation_rmse_deg=float(np.degrees(np.sqrt((angle**2).mean()))),
        poses=len(pose),
        max_orientation_step_deg=float(step.max()) if step.size else None,
        truth_max_orientation_step_deg=float(truth_step.max()) if step.size else None,
        max_orientation_step_excess_deg=float((step - truth_step).max()) if step.size else None,
    )
