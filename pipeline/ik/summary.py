"""The IK summary of one take: the one function that makes it, from any source of its arrays.

The IK stage (from its :class:`~demoreel.pipeline.ik.targets.IkResult`), the runner and the
Rerun recording (from the ``/ik/status`` and ``/ik/joint_states`` channels) all describe a
take's IK with :func:`ik_summary`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.ik.path import max_joint_jump_rad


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
        }


def ik_summary(
    success: np.ndarray,
    position_residual_m: np.ndarray,
    orientation_residual_deg: np.ndarray,
    reason: Sequence[str] | np.ndarray,
    q_rad: np.ndarray,
    tip: str,
) -> IkSummary:
    """The :class:`IkSummary` of M poses: success (M,), residuals (M,) in m and degrees,
    reasons (M,), joint positions (M, 7) rad, and the tip link."""
    n = len(success)
    success = np.asarray(success, bool)
    reasons, counts = np.unique(np.asarray(reason, dtype=str)[~success], return_counts=True)
    return IkSummary(
        poses=n,
        solved=int(success.sum()),
        failures={str(r): int(c) for r, c in zip(reasons, counts, strict=True)},
        first_pose_solved=bool(success[0]) if n else None,
        max_position_residual_mm=float(1000 * np.max(position_residual_m)) if n else None,
        median_position_residual_mm=float(1000 * np.median(position_residual_m)) if n else None,
        max_orientation_residual_deg=float(np.max(orientation_residual_deg)) if n else None,
        max_joint_step_rad=max_joint_jump_rad(np.asarray(q_rad)),
        tip=tip,
    )
