"""The fused forward kinematics and geometric Jacobian the IK descends on, in numpy.

Built from the chain of :mod:`demoreel.pipeline.robot.kinematics` (our own parse of the URDF)
and its chain walk (:class:`ArmKernel`): about 150 array ops per call over all rows at once,
nothing to build at start-up but a few constants per joint. Frames: positions in ``base``,
metres; joint angles rad; rotations as (3, 3) matrices whose columns are the tip's axes.
"""

from __future__ import annotations

import numpy as np

from demoreel.pipeline.robot.kinematics import ChainWalk, SerialChain, cross3


class ArmKernel:
    """Tip pose and geometric Jacobian of a serial revolute chain, vectorised over rows.

    The chain walk of the FK (:class:`~demoreel.pipeline.robot.kinematics.ChainWalk`) gives
    each joint's axis z_i and the step d_i from its origin to the next one's (the tip after
    the last joint), so p_tip - p_i = sum_(j >= i) d_j and J_v,i = z_i x (p_tip - p_i),
    J_w,i = z_i (base frame). Arrays are rows last: q (N, B), J (6, N, B), p (3, B),
    R (3, 3, B); computed in ``dtype`` (the IK descends in float32, which costs half of
    float64 on long batches, and checks every answer in float64).
    """

    def __init__(self, chain: SerialChain, dtype: type = np.float64) -> None:
        self.walk = ChainWalk(chain, dtype)

    def __call__(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jacobian (6, N, B), tip position (3, B) and rotation (3, 3, B) for q (N, B) rad."""
        p, R, z, d = self.walk(q_rad, frames=True)
        assert z is not None and d is not None  # frames=True
        to_tip = d[:, ::-1].cumsum(axis=1)[:, ::-1]  # p_tip - p_i
        return np.concatenate([cross3(z, to_tip), z]), p, R
