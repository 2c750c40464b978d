"""The IK stage on derived arrays: every take's cleaned poses solved in one batch, as
``/ik/joint_states`` and ``/ik/status`` with each step's speed against the velocity limits."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.contents import Derived, IkStatus, JointStates
from demoreel.pipeline.ik.solve import IkStats, solve_ik_batch
from demoreel.pipeline.ik.speed import speed_check
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS


def run_ik(
    deriveds: list[Derived], config: IkConfig, on_solved: Callable[[int], None] | None = None
) -> list[tuple[Derived, IkStats]]:
    """Each take's ``Derived`` with its IK channels, and its IK statistics (one batched solve
    for all: the same solutions as take by take); ``on_solved(i)`` as take ``i``'s solve ends."""
    results, stats = solve_ik_batch(
        [(d.pose.position, d.pose.quat_xyzw) for d in deriveds],
        config,
        [d.pose.stamp_ns for d in deriveds],
        on_solved=on_solved,
    )
    chain = kinematics.baxter_right_arm(config.tip)
    out = []
    for d, r, st in zip(deriveds, results, stats, strict=True):
        pose, ws = d.pose, d.windows
        js = JointStates(pose.stamp_ns, RIGHT_ARM_JOINTS, r.q_rad)
        speed = speed_check(r.q_rad, pose.stamp_ns, chain.velocity_limits_rad_s)
        status = IkStatus(
            pose.stamp_ns,
            ws.index[ws.has_pose],
            r.success,
            r.position_residual_m,
            r.orientation_residual_deg,
            tuple(str(x) for x in r.reason),
            config.tip,
            speed.within,
            speed.ratio,
            tuple(chain.joint_names[j] if j >= 0 else "" for j in speed.joint),
        )
        out.append((dataclasses.replace(d, ik_joint_states=js, ik_status=status), st))
    return out
