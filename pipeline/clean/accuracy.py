"""Accuracy of cleaned poses against a synthetic take's ground truth: errors, and how fast the
orientation turns between consecutive poses against how fast the truth did."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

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
    r = Rotation.from_quat(np.asarray(quat_xyzw, np.float64).reshape(-1, 4))
    return np.degrees((r[1:] * r[:-1].inv()).magnitude()) if len(r) > 1 else np.zeros(0)


def truth_at(ground_truth: PoseSeries, stamp_ns: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """The ground truth at ``stamp_ns`` (M,): positions (M, 3) by linear interpolation and
    rotations by slerp; stamps outside its span take its end values."""
    gt_t = (ground_truth.stamp_ns - ground_truth.stamp_ns[0]) / 1e9
    t = np.clip((np.asarray(stamp_ns) - ground_truth.stamp_ns[0]) / 1e9, gt_t[0], gt_t[-1])
    gt_p = np.column_stack([np.interp(t, gt_t, ground_truth.position[:, i]) for i in range(3)])
    return gt_p, slerp_at(gt_t, ground_truth.quat_xyzw, t)


def slerp_at(t_known: np.ndarray, quat_xyzw: np.ndarray, t: np.ndarray) -> Rotation:
    """Rotations (M,) at times ``t`` (M,) by slerp between the rotations ``quat_xyzw`` (N, 4)
    known at increasing times ``t_known`` (N,), N >= 2; ``t`` within their span.

    What ``scipy.spatial.transform.Slerp`` gives, computed only for the intervals ``t`` falls
    in: Slerp's constructor takes the relative rotation of every interval (about 2 ms for a
    minute of 30 Hz ground truth, to be read at 120 windows).
    """
    if not np.all(np.diff(t_known) > 0):
        raise ValueError("slerp needs strictly increasing times")
    i = np.clip(np.searchsorted(t_known, t, side="right") - 1, 0, len(t_known) - 2)
    frac = (t - t_known[i]) / (t_known[i + 1] - t_known[i])
    r0, r1 = Rotation.from_quat(quat_xyzw[i]), Rotation.from_quat(quat_xyzw[i + 1])
    return r0 * Rotation.from_rotvec((r0.inv() * r1).as_rotvec() * frac[:, None])


def accuracy(pose: PoseSeries, ground_truth: PoseSeries, offsets_m: Sequence[float] | np.ndarray) -> Accuracy:
    """RMSE of ``pose`` against the ground truth taken at the pose stamps (:func:`truth_at`).

    Ground truth has no offsets, so the configured offsets (metres, robot frame) are
    subtracted from ``pose`` first.
    """
    if len(pose) == 0 or len(ground_truth) < 2:  # nothing to compare: no pose, or no truth to slerp
        return Accuracy(None, None, 0)
    gt_p, gt_r = truth_at(ground_truth, pose.stamp_ns)
    err_p = pose.position - np.asarray(offsets_m, np.float64) - gt_p
    angle = (Rotation.from_quat(pose.quat_xyzw) * gt_r.inv()).magnitude()
    step, truth_step = orientation_steps_deg(pose.quat_xyzw), orientation_steps_deg(gt_r.as_quat())
    return Accuracy(
        position_rmse_cm=float(100 * np.sqrt((err_p**2).sum(axis=1).mean())),
        orientation_rmse_deg=float(np.degrees(np.sqrt((angle**2).mean()))),
        poses=len(pose),
        max_orientation_step_deg=float(step.max()) if step.size else None,
        truth_max_orientation_step_deg=float(truth_step.max()) if step.size else None,
        max_orientation_step_excess_deg=float((step - truth_step).max()) if step.size else None,
    )
