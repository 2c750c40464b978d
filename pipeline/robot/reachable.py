"""Pose sequences Baxter's right arm can follow by construction, to test and benchmark IK.

Smooth joint-space paths inside the joint limits, turned into tip poses by the float64 forward
kinematics of :mod:`demoreel.pipeline.robot.kinematics`: every pose is reachable and a continuous
in-limits solution exists, so an IK mode's failures and jumps are its own.
"""

from __future__ import annotations

import numpy as np

from demoreel.pipeline.robot import kinematics, rotations


def smooth_joint_paths(n: int, poses: int | tuple[int, int], amplitude: float, seed: int = 0) -> list[np.ndarray]:
    """``n`` joint paths (M, 7) rad inside Baxter's right-arm limits, M = ``poses`` or drawn in
    ``poses`` = (lo, hi).

    Each joint is its range's centre region plus two sines of random phase, 0.3-1.2 periods
    over the path, of total amplitude ``amplitude`` x its range; clipped 0.05 rad inside the
    limits (rarely active for amplitude <= 0.25).
    """
    rng = np.random.default_rng(seed)
    limits = kinematics.baxter_right_arm().limits_rad
    lo, hi = limits[:, 0], limits[:, 1]
    span = hi - lo
    out = []
    for _ in range(n):
        m = poses if isinstance(poses, int) else int(rng.integers(poses[0], poses[1] + 1))
        t = np.linspace(0.0, 1.0, m)[:, None]
        centre = rng.uniform(lo + (0.25 + amplitude) * span * 0.8, hi - (0.25 + amplitude) * span * 0.8)
        q = centre.copy()
        for _part in range(2):
            amp = rng.uniform(0.3, 0.5, 7) * amplitude * span
            q = q + amp * np.sin(2 * np.pi * rng.uniform(0.3, 1.2, 7) * t + rng.uniform(0, 2 * np.pi, 7))
        out.append(np.clip(q, lo + 0.05, hi - 0.05))
    return out


def poses_of(paths: list[np.ndarray], tip: str = "right_gripper") -> list[tuple[np.ndarray, np.ndarray]]:
    """Tip poses ``(position_m (M, 3), quat_xyzw (M, 4))`` in ``base`` along each joint path."""
    chain = kinematics.baxter_right_arm(tip)
    out = []
    for q in paths:
        p, R = kinematics.forward_kinematics(chain, q)
        out.append((p, rotations.quat_xyzw_from_rotation(R)))
    return out
