"""IK as poses arrive: each new pose solved from the last solution, the live view's arm.

The batch stage solves a whole take at once (tracks, then a path choice over all of them);
a pose that arrives alone has no future to choose by, so it is solved the way the thesis
chains its poses (``sequential``: seeded with the previous pose's solution) by the same
solver and the same float64 check (:func:`~demoreel.pipeline.ik.solve.solve_ik_batch`). Until
a pose is solved, and again after one fails, a pose is solved from the ``tracks`` mode's
many seeds, so one bad pose does not leave the chain stranded. Each step's joint speed is
checked against the URDF's velocity limits (:func:`~demoreel.pipeline.ik.speed.speed_check`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.ik.solve import solve_ik_batch
from demoreel.pipeline.ik.speed import speed_check
from demoreel.pipeline.robot import kinematics


@dataclass(frozen=True)
class PoseSolution:
    """One pose's IK, as ``/ik/joint_states`` and ``/ik/status`` carry it.

    Attributes
    ----------
    stamp_ns : the pose's stamp
    q_rad : (7,) joints, ``baxter.RIGHT_ARM_JOINTS`` order (the best attempt when it failed)
    success : residuals within tolerance and joints within limits
    position_residual_m, orientation_residual_deg : the float64 check's residuals
    reason : ``ok`` or why it failed
    max_speed_ratio : the step from the previous solved pose: its fastest joint's speed over
        that joint's velocity limit (0 for the first)
    fastest_joint : that joint's name ("" for the first)
    """

    stamp_ns: int
    q_rad: np.ndarray
    success: bool
    position_residual_m: float
    orientation_residual_deg: float
    reason: str
    max_speed_ratio: float
    fastest_joint: str


class IncrementalIk:
    """Solves one pose at a time, seeded by the last solution (the ``[ik]`` section's tip,
    tolerances and solver settings)."""

    def __init__(self, config: IkConfig) -> None:
        self.config = config
        self._chained = dataclasses.replace(config, mode="sequential")
        self._fresh = dataclasses.replace(config, mode="tracks")
        self._chain = kinematics.baxter_right_arm(config.tip)
        self._last: tuple[int, np.ndarray] | None = None  # the last solved pose's stamp and joints

    def warm_up(self) -> None:
        """Import torch and build the solver now (seconds), not at the first pose: a solve of
        the pose ``first_seed`` reaches, whose answer is thrown away."""
        position, rotation = kinematics.forward_kinematics(self._chain, np.asarray(self.config.first_seed)[None])
        from scipy.spatial.transform import Rotation

        solve_ik_batch([(position, Rotation.from_matrix(rotation).as_quat())], self._fresh)

    def solve(self, position_m: np.ndarray, quat_xyzw: np.ndarray, stamp_ns: int) -> PoseSolution:
        """IK of one pose: ``position_m`` (3,) and ``quat_xyzw`` (4,) of the hand in ``base``."""
        target = [(np.asarray(position_m, np.float64)[None], np.asarray(quat_xyzw, np.float64)[None])]
        if self._last is None:
            results, _ = solve_ik_batch(target, self._fresh)
        else:
            results, _ = solve_ik_batch(target, self._chained, seeds_rad=[self._last[1]])
            if not results[0].success[0]:  # off the chain's branch: look again from many seeds
                results, _ = solve_ik_batch(target, self._fresh)
        r = results[0]
        q, ok = r.q_rad[0], bool(r.success[0])
        ratio, joint = 0.0, ""
        if self._last is not None and ok:
            check = speed_check(
                np.stack([self._last[1], q]),
                np.array([self._last[0], stamp_ns], np.int64),
                self._chain.velocity_limits_rad_s,
            )
            ratio, joint = float(check.ratio[1]), self._chain.joint_names[int(check.joint[1])]
        if ok:
            self._last = (int(stamp_ns), q)
        return PoseSolution(
            stamp_ns=int(stamp_ns),
            q_rad=q,
            success=ok,
            position_residual_m=float(r.position_residual_m[0]),
            orientation_residual_deg=float(r.orientation_residual_deg[0]),
            reason=str(r.reason[0]),
            max_speed_ratio=ratio,
            fastest_joint=joint,
        )
