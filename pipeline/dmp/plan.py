"""Plans from a learned DMP: a query's endpoints, their IK, the trajectory, its limits and status.

A query (:class:`~demoreel.pipeline.config.PlanQuery`) moves the demonstration's first and
last ``/clean/pose`` by offsets (metres, ``base``) and turns the last about a hand-frame axis.
In ``joint`` mode (the thesis's) the moved poses become joints by the IK stage's solver
(its tip, tool rotation and tolerances), seeded with the demonstration's first and last joint
solutions (the solution nearest the seed among the multi-start's), and the joint DMP plans
from one to the other. In ``cartesian`` mode
(:mod:`demoreel.pipeline.dmp.cartesian`) the endpoint path itself is planned and solved. Either
way the plan is checked against the URDF's position and velocity limits and measured
(:class:`~demoreel.pipeline.contents.PlanStatus`): status, joint MSE against the demonstration,
final pose error, largest joint speed, the early-turn measure.

:func:`plan_batch` plans any number of queries of any number of takes with one batched IK
solve per IK config; :class:`Planner` holds what one derived file contributes.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline.config import DmpConfig, IkConfig, PlanQuery
from demoreel.pipeline.contents import (
    PLAN_IK_FAILED,
    PLAN_LIMITS_VIOLATED,
    PLAN_OK,
    ROBOT_FRAME,
    DmpModel,
    JointPlan,
    PlanStatus,
)
from demoreel.pipeline.dmp import cartesian
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.dmp.early_turn import early_turn
from demoreel.pipeline.dmp.learn import Demonstration, measured_mse
from demoreel.pipeline.ik.targets import tool_target_rotation
from demoreel.pipeline.robot import kinematics
from demoreel.schemas.arrays import PoseSeries

AXES = {"n": 0, "o": 1, "a": 2}
_IkMode = Literal["tracks", "sequential"]  # IkConfig.mode


@dataclass(frozen=True)
class Planner:
    """What planning needs from one take's derived data.

    Attributes
    ----------
    model : the joint-space DMP
    demo : the joint demonstration it was learned from (for the joint MSE)
    start_position_m, start_rotation : (3,), (3, 3) the demonstration's first ``/clean/pose``
        (hand frame R = [n o a]) in ``base``
    goal_position_m, goal_rotation : its last
    ik : the IK stage's config (tip, tool rotation, seeds)
    config : the ``[dmp]`` config (``ik_step_s`` of the cartesian mode)
    cartesian_model : the endpoint DMP (rotation vectors relative to ``start_rotation``), or None
    """

    model: DmpModel
    demo: Demonstration
    start_position_m: np.ndarray
    start_rotation: np.ndarray
    goal_position_m: np.ndarray
    goal_rotation: np.ndarray
    ik: IkConfig
    config: DmpConfig
    cartesian_model: DmpModel | None = None

    @functools.cached_property
    def chain(self) -> kinematics.SerialChain:
        return kinematics.baxter_right_arm(self.ik.tip)

    @functools.cached_property
    def tool(self) -> np.ndarray:
        """(3, 3) hand frame to tip frame (the IK's tool rotation)."""
        return tool_target_rotation(np.array([0.0, 0.0, 0.0, 1.0]), self.ik)[0]

    @functools.cached_property
    def responses(self) -> dmp.Responses:
        return dmp.responses(self.model)

    @functools.cached_property
    def joint_reference(self) -> np.ndarray:
        """(M, 3, 3) tip orientations of the joint reproduction (the ``reproduce`` plan)."""
        r = dmp.rollout(self.model, resp=self.responses)
        return kinematics.forward_kinematics(self.chain, r.position[0])[1]

    @functools.cached_property
    def cartesian_reproduction(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, cartesian.Schedules]:
        """(time, hand position (M, 3), hand rotation (M, 3, 3), schedules) of the endpoint DMP."""
        if self.cartesian_model is None:
            raise ValueError("a cartesian plan needs the endpoint DMP")
        t, p, R = cartesian.reproduction(self.cartesian_model, self.start_rotation)
        return t, p, R, cartesian.schedules(t, p, R)

    def targets(self, query: PlanQuery) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(start position, start hand rotation, goal position, goal hand rotation) of a query."""
        return moved_endpoints(
            self.start_position_m, self.start_rotation, self.goal_position_m, self.goal_rotation, query
        )


def moved_endpoints(
    start_m: np.ndarray, start_rotation: np.ndarray, goal_m: np.ndarray, goal_rotation: np.ndarray, query: PlanQuery
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A query's start and goal poses: positions (3,) moved by its offsets, the goal's hand
    rotation (3, 3) turned about its own axis; (start position, start rotation, goal position,
    goal rotation)."""
    turn = np.zeros(3)
    turn[AXES[query.goal_rotate_axis]] = np.radians(query.goal_rotate_deg)
    return (
        start_m + np.asarray(query.start_offset_m),
        start_rotation,
        goal_m + np.asarray(query.goal_offset_m),
        goal_rotation @ Rotation.from_rotvec(turn).as_matrix(),
    )


@dataclass(frozen=True)
class PlanOutcome:
    """One planned query: the trajectory and its endpoint path (None when the IK failed) and
    its :class:`~demoreel.pipeline.contents.PlanStatus`."""

    plan: JointPlan | None
    path: PoseSeries | None
    status: PlanStatus


def _quat(rotation: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(np.reshape(rotation, (-1, 3, 3))).as_quat()


def plan_ik_config(ik: IkConfig, mode: _IkMode) -> IkConfig:
    """The IK stage's config (tip, tool rotation, tolerances, iterations) in ``mode``."""
    return dataclasses.replace(ik, mode=mode)


@dataclass
class _Job:
    """One query while it is being planned: its IK results by request name (``start``,
    ``goal`` or ``path``) and, in cartesian mode, the indices of the path samples solved."""

    planner: Planner
    query: PlanQuery
    source: str
    results: dict = dataclasses.field(default_factory=dict)
    knots: np.ndarray | None = None


def plan_batch(items: Sequence[tuple[Planner, PlanQuery, str]]) -> list[PlanOutcome]:
    """Plan every ``(planner, query, source)``: the IK of all their endpoints in one batch (per
    IK config), then, for cartesian plans, of all their paths in a second one."""
    jobs = [_Job(p, q, s) for p, q, s in items]
    _solve([(job, name, target, seed) for job in jobs for name, target, seed in _endpoint_requests(job)], "tracks")
    path_jobs = [job for job in jobs if job.query.mode == "cartesian" and _ik_failure(job) is None]
    _solve([(job, "path", *_path_request(job)) for job in path_jobs], "sequential")
    return [_finish(job) for job in jobs]


def _solve(requests: list[tuple[_Job, object, tuple[np.ndarray, np.ndarray], np.ndarray]], mode: _IkMode) -> None:
    """Solve ``(job, key, (positions, hand rotations), seed)`` requests, one batch per IK config;
    each result lands in ``job.results[key]``. ``mode`` ``tracks``: the multi-start's solution
    nearest the seed; ``sequential``: a chain from the seed."""
    from demoreel.pipeline.ik import solve_ik_batch  # torch only when something is solved

    groups: dict[IkConfig, list] = {}
    for job, key, (position_m, rotation), seed in requests:
        target = (np.reshape(position_m, (-1, 3)), _quat(rotation))
        groups.setdefault(plan_ik_config(job.planner.ik, mode), []).append((job, key, target, seed))
    for ik, group in groups.items():
        results, _ = solve_ik_batch([g[2] for g in group], ik, seeds_rad=[g[3] for g in group])
        for (job, key, _, _), result in zip(group, results, strict=True):
            job.results[key] = result


def _endpoint_requests(job: _Job) -> Iterator[tuple[str, tuple[np.ndarray, np.ndarray], np.ndarray]]:
    """(name, (position, hand rotation), seed) of the endpoints a query moves: ``start`` seeded
    with the demonstration's first joints, ``goal`` with its last."""
    q = job.query
    start_p, start_R, goal_p, goal_R = job.planner.targets(q)
    if q.start_offset_m != (0.0, 0.0, 0.0):
        yield "start", (start_p, start_R), job.planner.model.start
    if q.goal_offset_m != (0.0, 0.0, 0.0) or q.goal_rotate_deg != 0.0:
        yield "goal", (goal_p, goal_R), job.planner.model.goal


def _joint_rollout(job: _Job) -> dmp.Rollout:
    """The joint DMP from the query's start joints to its goal joints."""
    p, r = job.planner, job.results
    start = r["start"].q_rad[0] if "start" in r else p.model.start
    goal = r["goal"].q_rad[0] if "goal" in r else p.model.goal
    return dmp.rollout(p.model, start, goal, resp=p.responses)


def _path_request(job: _Job) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """((positions, hand rotations), seed) of a cartesian plan's path: its poses every
    ``ik_step_s``, solved as one chain (each pose seeded with the last one's solution) from the
    query's start joints, which keeps it on the demonstration's branch of the arm's
    configurations (independent multi-starts jumped between branches)."""
    p, q = job.planner, job.query
    t, pos, rot, sched = p.cartesian_reproduction
    assert p.cartesian_model is not None  # cartesian_reproduction needs it
    job.knots = cartesian.knot_indices(len(t), p.cartesian_model.dt_s, p.config.ik_step_s)
    turn = np.zeros((1, 3))
    turn[0, AXES[q.goal_rotate_axis]] = np.radians(q.goal_rotate_deg)
    path_p, path_R = cartesian.planned_poses(
        pos[job.knots], rot[job.knots], _sub(sched, job.knots), np.asarray([q.start_offset_m]),
        np.asarray([q.goal_offset_m]), turn,
    )  # fmt: skip
    start = job.results["start"].q_rad[0] if "start" in job.results else p.model.start
    return (path_p[0], path_R[0]), start


def _grid(r: dmp.Rollout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return r.time_s, r.position[0], r.velocity[0]


def _sub(sched: cartesian.Schedules, idx: np.ndarray) -> cartesian.Schedules:
    return dataclasses.replace(
        sched, time_s=sched.time_s[idx], translation=sched.translation[idx], turn=sched.turn[idx]
    )


def _status(job: _Job, status: str, **kw: Any) -> PlanStatus:
    q = job.query
    return PlanStatus(
        name=q.name,
        source=job.source,
        mode=q.mode,
        stamp_ns=job.planner.model.stamp_ns,
        start_offset_m=q.start_offset_m,
        goal_offset_m=q.goal_offset_m,
        goal_rotate_axis=q.goal_rotate_axis,
        goal_rotate_deg=q.goal_rotate_deg,
        status=status,
        **kw,
    )


def _ik_failure(job: _Job) -> PlanOutcome | None:
    """The ``ik-failed`` outcome when a request failed (which end, or where on the path), else None."""
    for name, r in job.results.items():
        if r.success.all():
            continue
        i = int(np.flatnonzero(~r.success)[0])
        end, reason = name, str(r.reason[i])
        if name == "path":
            assert job.knots is not None  # set with the path's request
            t = job.planner.cartesian_reproduction[0][job.knots[i]]
            end = "start" if i == 0 else "goal" if i == len(r.success) - 1 else "path"
            detail = f"IK failed on the {end} pose at {t:.2f} s ({reason}); {int((~r.success).sum())} of {len(r.success)} path poses failed"
        else:
            detail = f"IK failed for the {end} pose ({reason})"
        return PlanOutcome(None, None, _status(job, PLAN_IK_FAILED, detail=detail, ik_failed_end=end, ik_reason=reason))
    return None


def _finish(job: _Job) -> PlanOutcome:
    failed = _ik_failure(job)
    if failed is not None:
        return failed
    p, q, results = job.planner, job.query, job.results
    if q.mode == "cartesian":
        t = p.cartesian_reproduction[0]
        position, velocity = cartesian.spline_joints(t[job.knots], results["path"].q_rad, t)
        reference = p.cartesian_reproduction[2] @ p.tool
    else:
        t, position, velocity = _grid(_joint_rollout(job))
        reference = p.joint_reference
    plan = JointPlan(p.model.stamp_ns, p.model.names, t, np.ascontiguousarray(position), np.ascontiguousarray(velocity))
    _, _, goal_p, goal_R = p.targets(q)
    path, status, fields = measured(plan, p.chain, goal_p, goal_R @ p.tool, reference, joint_mse(plan, p.demo))
    return PlanOutcome(plan, path, _status(job, status, **fields))


def measured(
    plan: JointPlan,
    chain: kinematics.SerialChain,
    goal_m: np.ndarray,
    goal_tip_rotation: np.ndarray,
    reference: np.ndarray,
    joint_mse_rad2: float,
) -> tuple[PoseSeries, str, dict]:
    """A planned trajectory's endpoint path (stamped from ``plan.stamp_ns``), its status (``ok``
    or ``limits-violated``) and the :class:`PlanStatus` fields that measure it: the final error
    against the goal (position (3,), tip rotation (3, 3)), the largest joint speed, the
    early-turn measure against ``reference`` (M, 3, 3) tip rotations, the velocity jumps and
    the first limit violation; ``joint_mse_rad2`` as the caller measured it. A DMP plan's and
    a task plan's alike."""
    t = plan.time_from_start_s
    velocity = np.zeros_like(plan.positions) if plan.velocities is None else plan.velocities
    tip_p, tip_R = kinematics.forward_kinematics(chain, plan.positions)
    path = PoseSeries(plan.stamp_ns + np.round(t * 1e9).astype(np.int64), tip_p, _quat(tip_R), ROBOT_FRAME)
    pos_err, ang_err = kinematics.pose_residuals(tip_p[-1:], tip_R[-1:], goal_m[None], goal_tip_rotation[None])
    turn = early_turn(t, tip_p, tip_R, reference)
    speed = np.abs(velocity)
    fields = dict(
        joint_mse_rad2=joint_mse_rad2,
        final_position_error_m=float(pos_err[0]),
        final_orientation_error_deg=float(ang_err[0]),
        max_joint_speed_rad_s=float(speed.max()),
        translation_done_s=turn.translation_done_s,
        rho=turn.rho,
        rho_relative=turn.rho_relative,
        max_velocity_jump_fraction=velocity_jump(velocity) / max(float(speed.max()), 1e-12),
    )
    v = first_violation(plan, chain)
    return path, (PLAN_OK if v is None else PLAN_LIMITS_VIOLATED), {**fields, **(v or {})}


def velocity_jump(velocity: np.ndarray) -> float:
    """The largest jump of a joint velocity (M, J) between samples: the change across a sample
    less the mean change across its neighbours. A velocity discontinuity (a hand-off between
    chained primitives that does not match velocities) shows at its full size; a smooth
    velocity's steps cancel to O(jerk dt^2). 0 for fewer than 4 samples."""
    if len(velocity) < 4:
        return 0.0
    step = np.diff(velocity, axis=0)
    return float(np.abs(step[1:-1] - (step[:-2] + step[2:]) / 2.0).max())


def joint_mse(plan: JointPlan, demo: Demonstration) -> float:
    """Squared joint difference between a plan and the demonstration at its measured samples,
    mean over samples and joints, rad^2 (:func:`~demoreel.pipeline.dmp.learn.measured_mse`)."""
    if plan.velocities is None:
        raise ValueError("the joint MSE needs the plan's velocities")
    return measured_mse(plan.time_from_start_s, plan.positions, plan.velocities, demo)


def first_violation(plan: JointPlan, chain: kinematics.SerialChain, tolerance: float = 1e-9) -> dict | None:
    """The earliest sample where a joint leaves its URDF position or velocity limit, as
    :class:`PlanStatus` fields (``violated_*`` and ``detail``), or None."""
    if plan.velocities is None:
        raise ValueError("the velocity limits need the plan's velocities")
    q, qd, t = plan.positions, plan.velocities, plan.time_from_start_s
    lo, hi, vmax = chain.limits_rad[:, 0], chain.limits_rad[:, 1], chain.velocity_limits_rad_s
    checks = (
        ("position", q < lo - tolerance, lo, q),
        ("position", q > hi + tolerance, hi, q),
        ("velocity", np.abs(qd) > vmax + tolerance, np.copysign(vmax, qd), qd),
    )
    first = None
    for kind, bad, limits, values in checks:
        rows = np.flatnonzero(bad.any(axis=1))
        if len(rows) and (first is None or rows[0] < first[1]):
            k = rows[0]
            j = int(np.flatnonzero(bad[k])[0])
            first = (kind, k, j, float(values[k, j]), float(np.broadcast_to(limits, q.shape)[k, j]))
    if first is None:
        return None
    kind, k, j, value, limit = first
    name = chain.joint_names[j]
    unit = "rad" if kind == "position" else "rad/s"
    return dict(
        violated_joint=name,
        violated_time_s=float(t[k]),
        violated_kind=kind,
        violated_value=value,
        violated_limit=limit,
        detail=f"{name} {kind} {value:.3f} {unit} at {t[k]:.2f} s beyond its limit {limit:.3f} {unit}",
    )


def pose_at(pose: PoseSeries, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(position (3,), hand rotation (3, 3)) of the ``/clean/pose`` stamped ``stamp_ns``, or None."""
    i = int(np.searchsorted(pose.stamp_ns, stamp_ns))
    if i >= len(pose) or pose.stamp_ns[i] != stamp_ns:
        return None
    return pose.position[i].copy(), Rotation.from_quat(pose.quat_xyzw[i]).as_matrix()


def planner_of(
    model: DmpModel,
    cartesian_model: DmpModel | None,
    demo: Demonstration,
    pose: PoseSeries,
    ik: IkConfig,
    config: DmpConfig,
) -> Planner:
    """The :class:`Planner` of a take: its models, demonstration and the ``/clean/pose`` at the
    demonstration's first and last sample (``ValueError`` when there is none)."""
    first = pose_at(pose, model.stamp_ns)
    last = pose_at(pose, model.stamp_ns + round(model.tau_s * 1e9))
    if first is None or last is None:
        raise ValueError("no /clean/pose at the DMP's first or last sample")
    return Planner(model, demo, first[0], first[1], last[0], last[1], ik, config, cartesian_model)
