"""``demoreel export baxter-csv``: a plan as the CSV Baxter's ``joint_trajectory_file_playback`` plays.

The plan comes from a derived file (a DMP plan, ``/dmp/plan/NAME``) or a task file (a
conditioned ProMP plan, ``/task/plan/NAME``), told apart by their content.

The example (baxter_examples, ``joint_trajectory_file_playback.py``) reads a header ``time``
followed by joint names, then one row per waypoint: the time from the start in seconds and
each joint's position in rad; it sends the rows, timed, to the joint trajectory action
server (docs/stages/ik.md). Every row is checked against the URDF's position limits,
and the motion to the next row against its velocity limits, before anything is written: a
plan that breaks one is an error naming the row. The example also reads ``left_gripper`` and
``right_gripper`` columns, and fails without them: ``grippers`` adds both at a fixed position
(0 closed - 100 open) for that version of it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from demoreel.pipeline.contents import JointPlan
from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.derived.topics import PLAN_PREFIX
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.taskfile.file import read_task
from demoreel.pipeline.taskfile.topics import PLAN_PREFIX as TASK_PLAN_PREFIX
from demoreel.schemas.atomic import written_atomically
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import TASK, check_output, file_kind


def row_violation(plan: JointPlan, chain: kinematics.SerialChain) -> tuple[int, str] | None:
    """The first row (0-based) that leaves a position limit, or whose motion from the row
    before exceeds a velocity limit (the planned velocity or the finite difference, whichever
    is larger), and what is wrong with it; None when every row is within the limits."""
    q, t = plan.positions, plan.time_from_start_s
    names = plan.joint_names
    lo, hi, vmax = chain.limits_rad[:, 0], chain.limits_rad[:, 1], chain.velocity_limits_rad_s
    order = [chain.joint_names.index(n) for n in names]
    lo, hi, vmax = lo[order], hi[order], vmax[order]
    speed = np.zeros_like(q)
    speed[1:] = np.abs(np.diff(q, axis=0)) / np.maximum(np.diff(t), 1e-12)[:, None]
    if plan.velocities is not None:
        speed = np.maximum(speed, np.abs(plan.velocities))
    bad_pos = (q < lo - 1e-9) | (q > hi + 1e-9)
    bad_vel = speed > vmax + 1e-9
    rows = np.flatnonzero(bad_pos.any(axis=1) | bad_vel.any(axis=1))
    if not len(rows):
        return None
    k = int(rows[0])
    if bad_pos[k].any():
        j = int(np.flatnonzero(bad_pos[k])[0])
        return k, f"{names[j]} at {q[k, j]:.4f} rad is outside its limits [{lo[j]:.4f}, {hi[j]:.4f}]"
    j = int(np.flatnonzero(bad_vel[k])[0])
    return k, f"{names[j]} moves at {speed[k, j]:.3f} rad/s, above its limit {vmax[j]:.3f} rad/s"


def baxter_csv(plan: JointPlan, grippers: float | None = None) -> str:
    """The CSV text of a plan: ``time`` and the joint names, one row per waypoint."""
    header = ["time", *plan.joint_names] + (["left_gripper", "right_gripper"] if grippers is not None else [])
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for t, q in zip(plan.time_from_start_s, plan.positions, strict=True):
        cells = [f"{t:.6f}", *(repr(float(v)) for v in q)]
        if grippers is not None:
            cells += [f"{grippers:g}", f"{grippers:g}"]
        buf.write(",".join(cells) + "\n")
    return buf.getvalue()


def plans_of(path: Path) -> tuple[dict, dict, str, str]:
    """(plans, statuses, IK tip, channel prefix) of a derived file or a task file (told by its
    content): the one place export reads either."""
    if file_kind(path) == TASK:
        task = read_task(path)
        return task.plans, task.plan_status, task.model.tip, TASK_PLAN_PREFIX
    derived = read_derived(path)
    tip = derived.ik_status.tip if derived.ik_status is not None and derived.ik_status.tip else "right_gripper"
    return derived.dmp_plans or {}, derived.dmp_plan_status or {}, tip, PLAN_PREFIX


def export_baxter_csv(derived_path: str | Path, plan_name: str, out: str | Path, grippers: float | None = None) -> Path:
    """Write plan ``plan_name`` of a derived file or a task file to ``out`` (temporary name,
    then rename)."""
    derived_path, out = Path(derived_path), Path(out)
    if out.is_dir():
        raise InputError(out, "", "is a directory, not a CSV file")
    check_output(out, "other", inputs=[derived_path])  # "other": any file that is not MCAP
    plans, statuses, tip, prefix = plans_of(derived_path)
    topic = prefix + plan_name
    if plan_name not in plans:
        status = statuses.get(plan_name)
        why = (
            f"no trajectory ({status.status}: {status.detail})"
            if status
            else f"no such plan (plans: {', '.join(sorted(plans)) or 'none'})"
        )
        raise InputError(derived_path, topic, why)
    plan = plans[plan_name]
    if len(plan.time_from_start_s) == 0 or np.any(np.diff(plan.time_from_start_s) <= 0):
        raise InputError(derived_path, topic, "the plan's waypoint times do not increase")
    chain = kinematics.baxter_right_arm(tip)
    unknown = [n for n in plan.joint_names if n not in chain.joint_names]
    if unknown:
        raise InputError(derived_path, topic, f"joints {', '.join(unknown)} are not Baxter's right arm")
    bad = row_violation(plan, chain)
    if bad is not None:
        k, what = bad
        raise InputError(derived_path, f"{topic}: row {k + 1} (t = {plan.time_from_start_s[k]:.2f} s)", what)
    with written_atomically(out) as tmp:
        tmp.write_text(baxter_csv(plan, grippers))
    return out
