"""Learning a task: many takes of one label, brought onto one phase, as one ProMP in joint space.

:func:`take_samples` turns a take's derived arrays into what the task learns from: the joint
demonstration the DMP stage learns from (the IK joints on the window grid, gaps filled) and
its first and last ``/clean/pose``; a take whose IK failed, or that cannot join the others
(another tip, other joints), is an ``InputError`` naming it. :func:`learn_task` aligns the
takes (:mod:`~demoreel.pipeline.task.align`), chooses the basis count from the data (the DMP
stage's rule, :func:`~demoreel.pipeline.task.promp.choose_basis_count`), scores every take
against the others (:mod:`~demoreel.pipeline.task.outliers`) and learns the model from the takes
that are not outliers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline.config import TaskConfig
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.dmp.learn import Demonstration, DemonstrationError, joint_demonstration
from demoreel.pipeline.dmp.primitive import BasisChoice
from demoreel.pipeline.task import align, outliers
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import ALIGN_DTW, Pose, ProMP, TaskModel, TaskTake
from demoreel.schemas.errors import InputError

MIN_TAKES = 3


@dataclass(frozen=True)
class TakeSamples:
    """What a task learns from one take.

    Attributes
    ----------
    path : the take; ``sha256`` its bytes' digest
    demo : its joint demonstration (rad, the window grid, gaps filled; ``demo.measured``)
    start, goal : its ``/clean/pose`` at the demonstration's first and last sample
    tip : the IK tip its joints are for
    layout : its skeleton layout (the tracker's joint set)
    """

    path: Path
    sha256: str
    demo: Demonstration
    start: Pose
    goal: Pose
    tip: str
    layout: str


def _pose_at(derived: Derived, stamp_ns: int) -> Pose | None:
    i = int(np.searchsorted(derived.pose.stamp_ns, stamp_ns))
    if i >= len(derived.pose) or derived.pose.stamp_ns[i] != stamp_ns:
        return None
    return Pose(derived.pose.position[i].copy(), derived.pose.quat_xyzw[i].copy())


def take_samples(take: Path, sha256: str, layout: str, derived: Derived, min_solved_fraction: float) -> TakeSamples:
    """The :class:`TakeSamples` of a take's derived arrays; ``InputError`` naming the take when
    its IK did not run, or solved fewer than ``min_solved_fraction`` of its poses."""
    js, st = derived.ik_joint_states, derived.ik_status
    if js is None or st is None or not len(st):
        raise InputError(take, "/ik/joint_states", "no IK joints: process the take with the [ik] stage on")
    solved = float(np.mean(st.success))
    if solved < min_solved_fraction:
        raise InputError(
            take,
            "/ik/status",
            f"the IK failed: it solved {int(st.success.sum())} of {len(st)} poses, fewer than [task] "
            f"min_solved_fraction = {min_solved_fraction:g}",
        )
    try:
        demo = joint_demonstration(js, st, derived.windows)
    except DemonstrationError as err:
        raise InputError(take, "/ik/status", f"the IK failed: {err}") from None
    start, goal = _pose_at(derived, int(demo.stamp_ns[0])), _pose_at(derived, int(demo.stamp_ns[-1]))
    if start is None or goal is None:
        raise InputError(take, "/clean/pose", "no pose at the first or last solved IK sample")
    return TakeSamples(Path(take), sha256, demo, start, goal, st.tip, layout)


def check_together(takes: Sequence[TakeSamples], label: str) -> None:
    """``InputError`` unless the takes can make one task: at least :data:`MIN_TAKES`, one layout,
    one IK tip, the same joints, and a movement each (a demonstration longer than zero)."""
    if len(takes) < MIN_TAKES:
        where = takes[0].path if takes else label
        raise InputError(
            where, "", f"label {label!r} has {len(takes)} usable take(s): a task needs at least {MIN_TAKES}"
        )
    first = takes[0]
    for t in takes[1:]:
        for what, a, b in (
            ("layout", first.layout, t.layout),
            ("IK tip", first.tip, t.tip),
            ("joints", first.demo.names, t.demo.names),
        ):
            if a != b:
                raise InputError(
                    t.path, "", f"its {what} {b!r} differs from {first.path.name}'s {a!r}: one task, one {what}"
                )
    for t in takes:
        if len(t.demo) < 4 or t.demo.time_s[-1] <= 0:
            raise InputError(
                t.path, "/ik/joint_states", f"{len(t.demo)} demonstration samples: too short to learn from"
            )


@dataclass(frozen=True)
class TaskStats:
    """What learning a task did: the takes, those flagged and those learned from, the basis
    count and how it was chosen, the alignment, and the observation noise per joint (rad)."""

    takes: int
    outliers: int
    used: int
    basis: BasisChoice
    alignment: str
    noise_std_rad: tuple[float, ...]


def phases_of(takes: Sequence[TakeSamples], alignment: str) -> list[np.ndarray]:
    """Each take's samples' phases: normalised time, then warped when ``alignment`` is ``dtw``."""
    phases = [align.normalised_phase(t.demo.time_s) for t in takes]
    if alignment == ALIGN_DTW:
        phases = align.dtw_phases(phases, [t.demo.values for t in takes])
    return phases


def _mean_pose(poses: list[Pose]) -> Pose:
    rot = Rotation.from_quat(np.array([p.quat_xyzw for p in poses])).mean()
    return Pose(np.mean([p.position_m for p in poses], axis=0), rot.as_quat())


@dataclass(frozen=True)
class Learner:
    """The takes' aligned samples and the config: ``model(indices)`` learns from those takes."""

    phases: list[np.ndarray]
    values: list[np.ndarray]
    names: tuple[str, ...]
    durations: np.ndarray
    count: int
    config: TaskConfig

    def model(self, indices: Sequence[int]) -> ProMP:
        c = self.config
        return pm.learn(
            [self.phases[i] for i in indices],
            [self.values[i] for i in indices],
            self.names,
            self.count,
            overlap=c.basis_overlap,
            ridge=c.ridge,
            covariance_ridge=c.covariance_ridge,
            duration_s=float(np.mean(self.durations[list(indices)])) if len(indices) else 0.0,
        )


def learner_of(takes: Sequence[TakeSamples], config: TaskConfig) -> tuple[Learner, BasisChoice]:
    """The :class:`Learner` of the takes with its basis count (the config's, or from the data)."""
    phases = phases_of(takes, config.alignment)
    values = [t.demo.values for t in takes]
    if config.basis_functions:
        choice = BasisChoice(config.basis_functions, "config", f"{config.basis_functions} from the config")
    else:
        choice = pm.choose_basis_count(phases, values, config.basis_overlap, config.ridge)
    durations = np.array([t.demo.time_s[-1] for t in takes])
    return Learner(phases, values, takes[0].demo.names, durations, choice.count, config), choice


def learn_task(
    takes: Sequence[TakeSamples], label: str, config: TaskConfig
) -> tuple[TaskModel, tuple[TaskTake, ...], TaskStats]:
    """The task of ``takes`` (checked by :func:`check_together`): its model, every take with
    its verdict, and the statistics."""
    check_together(takes, label)
    learner, choice = learner_of(takes, config)
    scores, outlier = outliers.leave_one_out(
        learner.model, learner.phases, learner.values, config.outlier_z, config.condition_std_rad
    )
    used = ~outlier if config.exclude_outliers else np.ones(len(takes), bool)
    model = learner.model(list(np.flatnonzero(used)))
    names = learner.names
    rows = []
    for i, (t, s) in enumerate(zip(takes, scores, strict=True)):
        why = outliers.reason(s, names, learner.phases[i], t.demo.time_s, t.demo.measured) if outlier[i] else None
        rows.append(
            TaskTake(
                name=t.path.name,
                take_sha256=t.sha256,
                stamp_ns=int(t.demo.stamp_ns[0]),
                time_s=t.demo.time_s.copy(),
                positions=t.demo.values.copy(),
                phase=learner.phases[i],
                measured=t.demo.measured.copy(),
                start=t.start,
                goal=t.goal,
                used=bool(used[i]),
                log_likelihood=s.log_likelihood,
                score=s.score,
                outlier=bool(outlier[i]),
                reason="" if why is None else why.text,
                worst_joints=() if why is None else why.joints,
                worst_from=float("nan") if why is None else why.phase_from,
                worst_to=float("nan") if why is None else why.phase_to,
            )
        )
    kept = [t for t, u in zip(takes, used, strict=True) if u]
    task = TaskModel(
        label=label,
        tip=takes[0].tip,
        promp=model,
        start=_mean_pose([t.start for t in kept]),
        goal=_mean_pose([t.goal for t in kept]),
        alignment=config.alignment,
        basis_reason=choice.reason,
        outlier_z=config.outlier_z,
    )
    stats = TaskStats(
        takes=len(takes),
        outliers=int(outlier.sum()),
        used=int(used.sum()),
        basis=choice,
        alignment=config.alignment,
        noise_std_rad=tuple(float(v) for v in np.sqrt(model.noise_var)),
    )
    return task, tuple(rows), stats
