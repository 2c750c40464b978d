"""Derived files made by hand: an arm motion IK would give, plans with and without paths and
statuses, so a test controls every channel."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from demoreel.pipeline.contents import Derived, IkStatus, JointPlan, JointStates, PlanStatus, WindowStats
from demoreel.pipeline.derived.codec import (
    encode_histograms,
    encode_ik_status,
    encode_joint_states,
    encode_plan,
    encode_plan_status,
    encode_windows,
)
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.robot import baxter, kinematics, rotations
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import PoseSeries
from demoreel.schemas.take import read_take, sha256_file
from demoreel.schemas.writer import McapWriter

PLAN = "goal_left"


PATH_PLAN = "with_path"


def arm_motion(t_s: np.ndarray) -> np.ndarray:
    """(N, 7) a right-arm motion inside the limits that swings the shoulder and elbow widely."""
    q = np.tile(baxter.NEUTRAL_RAD, (len(t_s), 1))
    q[:, 0] = -0.9 * np.cos(2 * np.pi * t_s / 12.0)
    q[:, 3] = 1.2 - 0.7 * np.cos(2 * np.pi * t_s / 8.0)
    return q


UNREACHED_PLAN = "far_right"


def plan_statuses(t0_ns: int) -> dict[str, PlanStatus]:
    """The ``statuses`` of :func:`make_derived`: ``goal_left`` ok, ``with_path`` leaving
    right_s0's position limit 3 s in, and ``far_right`` (no trajectory) whose goal IK failed."""
    common = {"source": "config", "mode": "joint", "start_offset_m": (0.0, 0.0, 0.0), "goal_rotate_axis": "a"}
    return {
        PLAN: PlanStatus(
            PLAN, stamp_ns=t0_ns + 2 * 10**9, goal_offset_m=(0.0, 0.1, 0.0), goal_rotate_deg=0.0, status="ok",
            joint_mse_rad2=0.004, final_position_error_m=0.002, final_orientation_error_deg=0.5,
            max_joint_speed_rad_s=0.5, translation_done_s=4.0, rho=0.25, rho_relative=0.05, **common,
        ),
        PATH_PLAN: PlanStatus(
            PATH_PLAN, stamp_ns=t0_ns, goal_offset_m=(0.0, 0.0, 0.0), goal_rotate_deg=30.0, status="limits-violated",
            detail="right_s0 leaves its position limit at 3.00 s", violated_joint="right_s0", violated_time_s=3.0,
            violated_kind="position", violated_value=1.8, violated_limit=1.7016, joint_mse_rad2=0.02,
            final_position_error_m=0.01, final_orientation_error_deg=2.5, max_joint_speed_rad_s=0.6,
            translation_done_s=4.5, rho=0.6, rho_relative=0.4, **common,
        ),
        UNREACHED_PLAN: PlanStatus(
            UNREACHED_PLAN, stamp_ns=t0_ns, goal_offset_m=(0.0, -2.0, 0.0), goal_rotate_deg=0.0, status="ik-failed",
            detail="IK failed for the goal pose (unreachable)", ik_failed_end="goal", ik_reason="unreachable", **common,
        ),
    }  # fmt: skip


def make_derived(take_path: Path, *, path_plan: bool = True, config: str = "{}", statuses: bool = False) -> Derived:
    """A derived file beside the take: windows, poses (ground truth at window centres), IK,
    two DMP plans and, for one of them, its endpoint path ``/dmp/plan/NAME/path``; with
    ``statuses``, ``/dmp/plan/NAME/status`` of :func:`plan_statuses` as well (a third plan
    with a status only)."""
    take = read_take(take_path)
    st = take.skeleton.stamp_ns
    t0, w = int(st[0]), 500_000_000
    k = int((st[-1] - t0) // w) + 1
    idx = np.arange(k)
    start = t0 + idx * w
    centre = start + w // 2
    gt = take.ground_truth
    pos = np.stack([np.interp(centre, gt.stamp_ns, gt.position[:, a]) for a in range(3)], 1)
    quat = np.tile(gt.quat_xyzw[0], (k, 1))
    rng = np.random.default_rng(0)
    records_in = np.full(k, 15)
    discarded = rng.integers(0, 5, k)
    ws = WindowStats(
        idx,
        centre,
        start,
        start + w,
        records_in,
        discarded,
        (discarded / records_in).astype(np.float32),
        np.ones(k, bool),
        rng.random((k, 3, 3)) * 0.03,
        rng.random((k, 3, 3)) * 0.01,
        idx % 9 == 4,
        20.0 + 30.0 * rng.random(k),
    )
    tt = (centre - t0) / 1e9
    js = JointStates(centre, baxter.RIGHT_ARM_JOINTS, arm_motion(tt))
    ik = IkStatus(
        centre,
        idx,
        idx % 7 != 3,
        np.linspace(1e-4, 2e-3, k),
        np.full(k, 0.2),
        tuple("ok" if i % 7 != 3 else "unreachable" for i in idx),
        "right_gripper",
        idx % 11 != 5,
        np.where(idx % 11 != 5, 0.4, 1.3) * (idx > 0),
        tuple("" if i == 0 else "right_w1" for i in idx),
    )
    tfs = np.linspace(0.0, 6.0, 61)
    qp = np.tile(baxter.NEUTRAL_RAD, (61, 1))
    qp[:, 0] = 0.5 * np.sin(tfs)
    # joints in a shuffled order: the replay must map them by name
    order = [6, 5, 4, 3, 2, 1, 0]
    plans = {
        PLAN: JointPlan(
            t0 + 2 * 10**9, tuple(baxter.RIGHT_ARM_JOINTS[i] for i in order), tfs, np.ascontiguousarray(qp[:, order])
        ),
        PATH_PLAN: JointPlan(t0, baxter.RIGHT_ARM_JOINTS, tfs, qp),
    }
    d = Derived(
        ws,
        PoseSeries(centre, pos, quat, "base"),
        {},
        {"code_version": "test", "config": config, "input": take_path.name, "input_sha256": sha256_file(take_path)},
        js,
        ik,
        plans,
    )
    out = derived_path_for(take_path)
    with McapWriter(out, replace=True) as wr:
        wr.add_metadata("provenance", d.provenance)
        for topic, typ, payloads, times in (
            ("/clean/windows", registry.WINDOW_STATS, encode_windows(ws), ws.stamp_ns),
            ("/clean/pose", registry.POSE_STAMPED, codec.encode_pose_series(d.pose), centre),
            ("/clean/histograms", registry.HISTOGRAM_SET, [encode_histograms({}, t0, k)], [t0]),
            ("/ik/joint_states", registry.JOINT_STATE, encode_joint_states(js), centre),
            ("/ik/status", registry.IK_STATUS, encode_ik_status(ik), centre),
        ):
            wr.add_channel(topic, typ)
            wr.write_many(topic, payloads, times)
        for name, plan in plans.items():
            wr.add_channel(f"/dmp/plan/{name}", registry.JOINT_TRAJECTORY)
            wr.write(f"/dmp/plan/{name}", encode_plan(plan), plan.stamp_ns)
        for name, st in (plan_statuses(t0) if statuses else {}).items():
            wr.add_channel(f"/dmp/plan/{name}/status", registry.DMP_PLAN_STATUS)
            wr.write(f"/dmp/plan/{name}/status", encode_plan_status(st), st.stamp_ns)
        if path_plan:
            chain = kinematics.baxter_right_arm("right_gripper")
            xyz, rot = kinematics.forward_kinematics(chain, qp)
            q4 = rotations.quat_xyzw_from_rotation(rot)
            pose_cls, ps = codec.msg_class("geometry_msgs/msg/Pose"), codec.msg_class("geometry_msgs/msg/PoseStamped")
            point, quat_cls = (
                codec.msg_class("geometry_msgs/msg/Point"),
                codec.msg_class("geometry_msgs/msg/Quaternion"),
            )
            poses = [
                ps(
                    header=codec.header_msg(t0 + int(tf * 1e9), "base"),
                    pose=pose_cls(
                        position=point(x=p[0], y=p[1], z=p[2]), orientation=quat_cls(x=q[0], y=q[1], z=q[2], w=q[3])
                    ),
                )
                for tf, p, q in zip(tfs, xyz + [0.0, 0.0, 0.1], q4, strict=True)
            ]
            path_msg = codec.msg_class("nav_msgs/msg/Path")(header=codec.header_msg(t0, "base"), poses=poses)
            wr.add_channel(f"/dmp/plan/{PATH_PLAN}/path", "nav_msgs/msg/Path")
            wr.write(f"/dmp/plan/{PATH_PLAN}/path", codec.encode("nav_msgs/msg/Path", path_msg), t0)
    return d


def make_take(
    folder: Path, name: str = "pick", demo: str = "pick-place", seconds: float = 12.0, seed: int = 1, **derived
) -> Path:
    """A synthetic take and its :func:`make_derived` file (``derived``: its keywords)."""
    path = folder / f"{name}.mcap"
    write_synthetic(path, demo, seed=seed, duration_s=seconds)
    make_derived(path, **derived)
    return path
