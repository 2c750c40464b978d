"""The IK summary of one take: the one function that makes it, from any source of its arrays.

The IK stage (from its :class:`~demoreel.pipeline.ik.targets.IkResult`), the runner and the
Rerun recording (from the ``/ik/status`` and ``/ik/joint_states`` channels) all describe a
take's IK with :func:`ik_summary`: success, residuals, joint steps, and the joint speeds
against the URDF's velocity limits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.ik.path import max_joint_jump_rad
from demoreel.pipeline.ik.speed import speed_check
from demoreel.pipeline.robot import kinematics


@dataclass(frozen=True)
class IkSummary:
    """How one take's IK went.

    Attributes
    ----------
    poses : poses solved for
    solved : poses whose solution passed the float64 check
    failures : failed poses per reason (``unreachable``, ``joint_limits``, ``not_converged``)
    first_pose_solved : whether pose 0 was solved (None without poses)
    max_position_residual_mm, median_position_residual_mm : tip to target, mm (None without poses)
    max_orientation_residual_deg : rotation between tip and target, degrees (None without poses)
    max_joint_step_rad : largest change of any joint between consecutive poses, rad
    tip : the tip link solved for
    steps_over_velocity_limit : steps between consecutive poses that move some joint faster
        than its URDF velocity limit (:mod:`~demoreel.pipeline.ik.speed`)
    max_speed_ratio : the largest joint speed / velocity limit of any step (0 without steps)
    worst_joint, worst_joint_speed_rad_s, worst_joint_limit_rad_s : the joint with that ratio,
        its speed there and its limit, rad/s (None without steps)
    max_joint_speed_rad_s : the largest speed of any joint in any step, rad/s (0 without steps)

    The speed fields are None when the poses have no stamps.
    """

    poses: int
    solved: int
    failures: Mapping[str, int]
    first_pose_solved: bool | None
    max_position_residual_mm: float | None
    median_position_residual_mm: float | None
    max_orientation_residual_deg: float | None
    max_joint_step_rad: float
    tip: str
    steps_over_velocity_limit: int | None = None
    max_speed_ratio: float | None = None
    worst_joint: str | None = None
    worst_joint_speed_rad_s: float | None = None
    worst_joint_limit_rad_s: float | None = None
    max_joint_speed_rad_s: float | None = None

    @property
    def success_rate(self) -> float:
        """Fraction of poses solved (1 without poses: nothing failed)."""
        return self.solved / self.poses if self.poses else 1.0

    def to_json(self) -> dict:
        return {
            "poses": self.poses,
            "solved": self.solved,
            "failures": dict(self.failures),
            "first_pose_solved": self.first_pose_solved,
            "max_position_residual_mm": self.max_position_residual_mm,
            "median_position_residual_mm": self.median_position_residual_mm,
            "max_orientation_residual_deg": self.max_orientation_residual_deg,
            "max_joint_step_rad": self.max_joint_step_rad,
            "tip": self.tip,
            "steps_over_velocity_limit": self.steps_over_velocity_limit,
            "max_speed_ratio": self.max_speed_ratio,
            "worst_joint": self.worst_joint,
            "worst_joint_speed_rad_s": self.worst_joint_speed_rad_s,
            "worst_joint_limit_rad_s": self.worst_joint_limit_rad_s,
            "max_joint_speed_rad_s": self.max_joint_speed_rad_s,
        }


def ik_summary(
    success: np.ndarray,
    position_residual_m: np.ndarray,
    orientation_residual_deg: np.ndarray,
    reason: Sequence[str] | np.ndarray,
    q_rad: np.ndarray,
    tip: str,
    stamp_ns: np.ndarray | None,
) -> IkSummary:
    """The :class:`IkSummary` of M poses: success (M,), residuals (M,) in m and degrees,
    reasons (M,), joint positions (M, 7) rad, the tip link, and the poses' stamps (M,) ns
    (None: no speed checks). Velocity limits are the URDF's, from the tip's chain."""
    n = len(success)
    success = np.asarray(success, bool)
    q = np.asarray(q_rad)
    reasons, counts = np.unique(np.asarray(reason, dtype=str)[~success], return_counts=True)
    speed: dict = {}
    if stamp_ns is not None and n:  # no pose, no step to check (and no tip to name: it rides on each status)
        chain = kinematics.baxter_right_arm(tip)
        check = speed_check(q, stamp_ns, chain.velocity_limits_rad_s)
        worst = int(np.argmax(check.ratio)) if n > 1 else 0
        j = int(check.joint[worst])
        speed = {
            "steps_over_velocity_limit": int((~check.within).sum()),
            "max_speed_ratio": float(check.ratio[worst]) if n > 1 else 0.0,
            "worst_joint": chain.joint_names[j] if n > 1 else None,
            "worst_joint_speed_rad_s": float(check.speed_rad_s[worst, j]) if n > 1 else None,
            "worst_joint_limit_rad_s": float(chain.velocity_limits_rad_s[j]) if n > 1 else None,
            "max_joint_speed_rad_s": float(check.speed_rad_s.max()) if n > 1 else 0.0,
        }
    return IkSummary(
        poses=n,
        solved=int(success.sum()),
        failures={str(r): int(c) for r, c in zip(reasons, counts, strict=True)},
        first_pose_solved=bool(success[0]) if n else None,
        max_position_residual_mm=float(1000 * np.max(position_residual_m)) if n else None,
        median_position_residual_mm=float(1000 * np.median(position_residual_m)) if n else None,
        max_orientation_residual_deg=float(np.max(orientation_residual_deg)) if n else None,
        max_joint_step_rad=max_joint_jump_rad(q),
        tip=tip,
        **speed,
    )
