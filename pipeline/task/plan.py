"""Plans from a task: a query's poses, their IK, the exactly conditioned distribution, its limits.

A query (:class:`~demoreel.pipeline.config.PlanQuery`, as ``demoreel plan`` takes it for a
derived file) moves the task's start and goal poses (the takes' mean first and last
``/clean/pose``) by offsets and turns the goal; a :class:`Via` asks the endpoint to pass an
offset from the mean path's endpoint at a time. Every pose becomes joints by the IK stage's
solver (its tip, tool rotation and tolerances; the multi-start's solution nearest the joints
of the task's most typical take there), all queries in one batched solve; the distribution is
conditioned on those joints at their phases (:func:`~demoreel.pipeline.task.promp.condition`,
exact), and the plan is the conditioned mean on the ``[dmp] dt_s`` grid over the task's
duration, with its band (mean -/+ ``[task] band_sigmas`` standard deviations), its endpoint
path, and a :class:`~demoreel.pipeline.contents.PlanStatus` measured as a DMP plan's is:
the URDF's position and velocity limits, the final pose error, the largest joint speed, the
early-turn measure (against the task's unconditioned mean) and the joint MSE against it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline.config import DmpConfig, IkConfig, PlanQuery, TaskConfig
from demoreel.pipeline.contents import PLAN_IK_FAILED, JointPlan, PlanStatus
from demoreel.pipeline.dmp.plan import measured, moved_endpoints, plan_ik_config
from demoreel.pipeline.ik.targets import tool_target_rotation
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import PlanBand, Task
from demoreel.schemas.arrays import PoseSeries
from demoreel.schemas.errors import InputError

if TYPE_CHECKING:
    from demoreel.pipeline.ik import IkResult


@dataclass(frozen=True)
class Via:
    """A via-point: at ``time_s`` seconds from the start (within the task's duration) the endpoint
    passes ``offset_m`` (3,) metres (``base``) from where the task's mean path has it."""

    time_s: float
    offset_m: tuple[float, float, float]


@dataclass(frozen=True)
class TaskPlan:
    """One planned query: the conditioned mean (None when an IK failed), its path and band (None
    then too), and its status."""

    plan: JointPlan | None
    path: PoseSeries | None
    band: PlanBand | None
    status: PlanStatus


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quat_xyzw).as_matrix()


def _typical(task: Task) -> int:
    """The take the model was learned from that scores best: its joints seed the IK."""
    used = [i for i, t in enumerate(task.takes) if t.used] or list(range(len(task.takes)))
    return max(used, key=lambda i: task.takes[i].score)


def plan_task(
    task: Task,
    queries: Sequence[tuple[PlanQuery, tuple[Via, ...], str]],
    ik: IkConfig,
    dmp: DmpConfig,
    config: TaskConfig,
) -> list[TaskPlan]:
    """Plan every ``(query, vias, source)`` of ``task`` (see the module docstring), the IK of
    all their poses in one batch."""
    from demoreel.pipeline.ik import solve_ik_batch  # torch only when something is solved

    model = task.model
    promp = model.promp
    ik = plan_ik_config(dataclasses.replace(ik, tip=model.tip), "tracks")  # type: ignore[arg-type]
    chain = kinematics.baxter_right_arm(model.tip)
    tool = tool_target_rotation(np.array([0.0, 0.0, 0.0, 1.0]), ik)[0]
    typical = task.takes[_typical(task)]
    steps = max(1, round(promp.duration_s / dmp.dt_s))
    t = np.linspace(0.0, promp.duration_s, steps + 1)
    z = t / promp.duration_s
    prior_q = pm.mean_trajectory(promp, z)
    prior_p, prior_R = kinematics.forward_kinematics(chain, prior_q)
    requests, owners = [], []
    for k, (query, vias, _) in enumerate(queries):
        if query.mode != "joint":
            raise InputError(task.path or "", "--mode", "a task plans in joint space (mode joint)")
        sp, sr, gp, gr = moved_endpoints(
            model.start.position_m, _rotation(model.start.quat_xyzw), model.goal.position_m,
            _rotation(model.goal.quat_xyzw), query,
        )  # fmt: skip
        poses = [(0.0, sp, sr), (1.0, gp, gr)]
        for v in vias:
            if not 0.0 < v.time_s < promp.duration_s:
                raise InputError(
                    task.path or "", "--via", f"time {v.time_s:g} s is not within the task's 0-{promp.duration_s:.2f} s"
                )
            i = int(np.argmin(np.abs(t - v.time_s)))
            hand = prior_R[i] @ tool.T  # the tip frame back to the hand frame the IK's targets are in
            poses.append((v.time_s / promp.duration_s, prior_p[i] + np.asarray(v.offset_m), hand))
        for phase, p, R in poses:
            seed = np.array([np.interp(phase, typical.phase, typical.positions[:, j]) for j in range(len(promp.names))])
            requests.append(((p[None], Rotation.from_matrix(R).as_quat()[None]), seed))
            owners.append((k, phase))
    results, _ = solve_ik_batch([r[0] for r in requests], ik, seeds_rad=[r[1] for r in requests])
    out = []
    for k, (query, vias, source) in enumerate(queries):
        mine = [(phase, r, req) for (kk, phase), r, req in zip(owners, results, requests, strict=True) if kk == k]
        out.append(_finish(task, query, vias, source, mine, t, z, prior_q, prior_R, chain, tool, config))
    return out


def _status(query: PlanQuery, source: str, status: str, **kw: Any) -> PlanStatus:
    return PlanStatus(
        name=query.name,
        source=source,
        mode=query.mode,
        stamp_ns=0,
        start_offset_m=query.start_offset_m,
        goal_offset_m=query.goal_offset_m,
        goal_rotate_axis=query.goal_rotate_axis,
        goal_rotate_deg=query.goal_rotate_deg,
        status=status,
        **kw,
    )


def _finish(
    task: Task,
    query: PlanQuery,
    vias: tuple[Via, ...],
    source: str,
    mine: Sequence[tuple[float, IkResult, Any]],
    t: np.ndarray,
    z: np.ndarray,
    prior_q: np.ndarray,
    prior_R: np.ndarray,
    chain: kinematics.SerialChain,
    tool: np.ndarray,
    config: TaskConfig,
) -> TaskPlan:
    promp = task.model.promp
    ends = {0.0: "start", 1.0: "goal"}
    for phase, r, _ in mine:
        if not r.success.all():
            end = ends.get(phase, "via")
            detail = f"IK failed for the {end} pose ({r.reason[0]})"
            return TaskPlan(
                None,
                None,
                None,
                _status(query, source, PLAN_IK_FAILED, detail=detail, ik_failed_end=end, ik_reason=str(r.reason[0])),
            )
    phases = np.array([phase for phase, _, _ in mine])
    joints = np.stack([r.q_rad[0] for _, r, _ in mine])
    given = pm.condition(promp, phases, joints, config.condition_std_rad).promp(promp)
    q = pm.mean_trajectory(given, z)
    qd = pm.mean_trajectory(given, z, rates=True) / promp.duration_s
    sd = pm.std_trajectory(given, z)
    plan = JointPlan(0, promp.names, t, np.ascontiguousarray(q), np.ascontiguousarray(qd))
    band = PlanBand(
        stamp_ns=0,
        joint_names=promp.names,
        time_from_start_s=t,
        lower=q - config.band_sigmas * sd,
        upper=q + config.band_sigmas * sd,
        sigmas=config.band_sigmas,
        via_time_s=np.array([v.time_s for v in vias], np.float64),
        via_offset_m=np.array([v.offset_m for v in vias], np.float64).reshape(-1, 3),
        observed_phase=phases,
        observed_joints=joints,
    )
    goal_target = mine[1][2][0]
    goal_R = Rotation.from_quat(goal_target[1][0]).as_matrix() @ tool
    path, status, fields = measured(plan, chain, goal_target[0][0], goal_R, prior_R, float(np.mean((q - prior_q) ** 2)))
    return TaskPlan(plan, path, band, _status(query, source, status, **fields))


def with_plans(task: Task, planned: Sequence[TaskPlan]) -> Task:
    """``task`` with the plans added (one of the same name replaced)."""
    plans, paths, bands, status = dict(task.plans), dict(task.plan_paths), dict(task.plan_bands), dict(task.plan_status)
    for p in planned:
        name = p.status.name
        status[name] = p.status
        for table in (plans, paths, bands):
            table.pop(name, None)
        if p.plan is not None and p.path is not None and p.band is not None:
            plans[name], paths[name], bands[name] = p.plan, p.path, p.band
    return dataclasses.replace(task, plans=plans, plan_paths=paths, plan_bands=bands, plan_status=status)
