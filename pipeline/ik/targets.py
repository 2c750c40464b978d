"""IK targets and the float64 check every solution passes: what success means, and why not.

Frames: targets are the tip link's pose in ``base`` (metres; rotations as (3, 3) matrices
whose columns are the tip's axes); joint configurations are rad in
``demoreel.pipeline.robot.baxter.RIGHT_ARM_JOINTS`` order. Torch-free: the check uses the independent
float64 forward kinematics of :mod:`demoreel.pipeline.robot.kinematics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.robot.rotations import rotation_from_quat_xyzw, rotation_from_rpy

REASON_OK = "ok"
REASON_UNREACHABLE = "unreachable"
REASON_JOINT_LIMITS = "joint_limits"
REASON_NOT_CONVERGED = "not_converged"


@dataclass(frozen=True)
class IkResult:
    """IK outcome for M poses.

    Attributes
    ----------
    q_rad : (M, 7) float64 joint positions, ``baxter.RIGHT_ARM_JOINTS`` order; for a failed
        pose the best attempt found (always within the joint limits)
    success : (M,) bool, position and orientation within tolerance and within limits
    position_residual_m : (M,) float64 distance of the tip from its target, metres
    orientation_residual_deg : (M,) float64 rotation angle between tip and target, degrees
    reason : (M,) str, ``"ok"`` or why the pose failed
    """

    q_rad: np.ndarray
    success: np.ndarray
    position_residual_m: np.ndarray
    orientation_residual_deg: np.ndarray
    reason: np.ndarray


def tool_target_rotation(quat_xyzw: np.ndarray, config: IkConfig) -> np.ndarray:
    """(M, 3, 3) target tip rotations: the pose's rotation times the fixed hand-to-tool rotation."""
    hand = rotation_from_quat_xyzw(np.asarray(quat_xyzw, dtype=np.float64).reshape(-1, 4))
    return hand @ rotation_from_rpy(np.radians(config.tool_rotation_rpy_deg))


def tip_targets(position_m: np.ndarray, quat_xyzw: np.ndarray, config: IkConfig) -> tuple[np.ndarray, np.ndarray]:
    """Checked targets of M hand poses: positions (M, 3) and tip rotations (M, 3, 3).

    ``ValueError`` for mismatched counts, non-finite values or a zero-length quaternion.
    """
    position_m = np.asarray(position_m, dtype=np.float64).reshape(-1, 3)
    quat_xyzw = np.asarray(quat_xyzw, dtype=np.float64).reshape(-1, 4)
    if len(position_m) != len(quat_xyzw):
        raise ValueError(f"{len(position_m)} positions but {len(quat_xyzw)} quaternions")
    if not (np.isfinite(position_m).all() and np.isfinite(quat_xyzw).all()):
        raise ValueError("IK targets must be finite")
    if len(quat_xyzw) and np.any(np.linalg.norm(quat_xyzw, axis=1) < 1e-9):
        raise ValueError("IK target quaternion of zero length")
    return position_m, tool_target_rotation(quat_xyzw, config) if len(quat_xyzw) else np.zeros((0, 3, 3))


def verify(
    q_rad: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray, config: IkConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Float64 check of joint configurations (M, 7) against targets (M, 3), (M, 3, 3).

    Returns
    -------
    success (M,) bool, position_residual_m (M,), orientation_residual_deg (M,), in_limits (M,) bool
    """
    chain = kinematics.baxter_right_arm(config.tip)
    position_m, rotation = kinematics.forward_kinematics(chain, q_rad)
    pos_res, ang_res = kinematics.pose_residuals(position_m, rotation, target_position_m, target_rotation)
    in_limits = kinematics.within_limits(chain, q_rad)
    ok = (pos_res <= config.position_tolerance_m) & (ang_res <= config.orientation_tolerance_deg) & in_limits
    return ok, pos_res, ang_res, in_limits
