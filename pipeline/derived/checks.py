"""The checks of a derived file's arrays: a file someone else wrote is untrusted."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.topics import (
    CARTESIAN_MODEL_TOPIC,
    IK_STATUS_TOPIC,
    JOINT_STATES_TOPIC,
    MODEL_TOPIC,
    PATH_SUFFIX,
    PLAN_PREFIX,
    POSE_TOPIC,
    WINDOWS_TOPIC,
)
from demoreel.pipeline.robot.baxter import TIP_LINKS
from demoreel.schemas.arrays import valid_poses
from demoreel.schemas.errors import InputError


def check_derived(d: Derived, path: str | Path) -> None:
    """``InputError`` naming the channel unless the arrays fit together as the stages write
    them (a file someone else wrote is untrusted, and the summary, the report, the viewer,
    ``plan`` and the export index one channel by another): windows 0, 1, 2, ... in time;
    one pose per window with a pose, at its stamp, a position within bound and a unit
    quaternion; IK joint states and statuses in pairs, at windows' stamps, for a known tip;
    plans whose waypoints are finite and follow each other in time; finite DMP models."""
    ws, pose = d.windows, d.pose
    k = len(ws)
    if not np.array_equal(ws.index, np.arange(k)) or np.any(np.diff(ws.stamp_ns) <= 0):
        raise InputError(path, WINDOWS_TOPIC, "windows are not numbered 0, 1, 2, ... in time order")
    if len(pose) != int(ws.has_pose.sum()) or not np.array_equal(pose.stamp_ns, ws.stamp_ns[ws.has_pose]):
        raise InputError(
            path, POSE_TOPIC, f"{len(pose)} poses do not match the {int(ws.has_pose.sum())} windows with a pose"
        )
    bad = ~valid_poses(pose.position, pose.quat_xyzw)
    if bad.any():
        raise InputError(
            path,
            f"{POSE_TOPIC} message {int(np.flatnonzero(bad)[0])}",
            "not a pose (a position beyond bound or a quaternion not of unit length)",
        )
    js, st = d.ik_joint_states, d.ik_status
    if (js is None) != (st is None):
        raise InputError(
            path,
            IK_STATUS_TOPIC if st is None else JOINT_STATES_TOPIC,
            f"missing: {JOINT_STATES_TOPIC} and {IK_STATUS_TOPIC} come together",
        )
    if st is not None and js is not None:  # both or neither, as checked above
        in_range = not len(st) or (st.index.min() >= 0 and st.index.max() < k)
        at_windows = in_range and np.array_equal(ws.stamp_ns[st.index] if len(st) else st.stamp_ns, st.stamp_ns)
        if len(js) != len(st) or not np.array_equal(js.stamp_ns, st.stamp_ns) or not at_windows:
            raise InputError(
                path,
                IK_STATUS_TOPIC,
                f"{len(st)} statuses and {len(js)} joint states are not one pair per window with a pose",
            )
        if len(st) and st.tip not in TIP_LINKS:
            raise InputError(path, IK_STATUS_TOPIC, f"tip {st.tip!r} is not one of {', '.join(TIP_LINKS)}")
        if len(set(js.name)) != len(js.name) or not np.isfinite(js.position).all():
            raise InputError(path, JOINT_STATES_TOPIC, "joint names repeat or a position is not a finite number")
    for topic, model in ((MODEL_TOPIC, d.dmp_model), (CARTESIAN_MODEL_TOPIC, d.dmp_cartesian)):
        if model is not None and (st is None or not len(st)):
            raise InputError(path, topic, f"a DMP model without IK joints ({JOINT_STATES_TOPIC})")
    for name, plan in (d.dmp_plans or {}).items():
        t = plan.time_from_start_s
        finite = np.isfinite(plan.positions).all() and (plan.velocities is None or np.isfinite(plan.velocities).all())
        if not (len(t) and finite and np.all(np.diff(t) > 0)) or len(set(plan.joint_names)) != len(plan.joint_names):
            raise InputError(
                path,
                PLAN_PREFIX + name,
                "waypoints that are not finite, repeat a joint name, or do not follow each other in time",
            )
    for name, poses in (d.dmp_plan_paths or {}).items():
        # the viewer and the report draw these: a position past the bound or a non-unit quaternion is not a pose
        fine = valid_poses(poses.position, poses.quat_xyzw).all()
        if not fine:
            raise InputError(
                path,
                PLAN_PREFIX + name + PATH_SUFFIX,
                "a pose that is not finite, out of bounds or not a unit quaternion",
            )
