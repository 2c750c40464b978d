"""What ``demoreel learn`` makes of many takes of one task, as arrays: the contents of a task file.

Pure types (numpy only), like :mod:`demoreel.pipeline.contents` for one take: the learning
(:mod:`demoreel.pipeline.task`) returns them, the task file
(:mod:`demoreel.pipeline.taskfile.file`) writes and reads them. Joints in rad, positions in
metres in the robot's ``base`` frame, quaternions ``x y z w``; a take's times are seconds since
its first sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demoreel.pipeline.contents import JointPlan, PlanStatus
from demoreel.schemas.arrays import PoseSeries

# How a take's samples were brought onto the task's phase: time normalisation, or dynamic time
# warping onto the takes' mean after it ([task] alignment).
ALIGN_TIME, ALIGN_DTW = "time", "dtw"


@dataclass(frozen=True)
class ProMP:
    """A distribution over joint trajectories on the phase z in [0, 1]
    (:mod:`demoreel.pipeline.task.promp`; ``demoreel_msgs/ProMP``).

    Attributes
    ----------
    names : (J,) the joints, Baxter's right arm in its order
    basis_functions : B per joint; centres evenly over [0, 1]
    overlap : the basis functions' overlap (their width)
    mean : (J B,) the weights' mean, joint after joint
    cov : (J B, J B) their full covariance (joints co-vary)
    noise_var : (J,) the observation noise of each joint, rad^2
    duration_s : a plan's length, seconds: the takes' mean duration
    """

    names: tuple[str, ...]
    basis_functions: int
    overlap: float
    mean: np.ndarray
    cov: np.ndarray
    noise_var: np.ndarray
    duration_s: float


@dataclass(frozen=True)
class Pose:
    """One endpoint pose: ``position_m`` (3,) in ``base``, ``quat_xyzw`` (4,) of the hand frame R = [n o a]."""

    position_m: np.ndarray
    quat_xyzw: np.ndarray


@dataclass(frozen=True)
class TaskModel:
    """The learned task (one ``/task/model`` message).

    Attributes
    ----------
    label : the takes' demonstration label
    tip : the IK tip link every take was solved for
    promp : the distribution
    start, goal : the takes' mean first and last ``/clean/pose`` (the poses a query's offsets
        move), of the takes the model was learned from
    alignment : ``time`` or ``dtw``
    basis_reason : how the basis count was chosen, in words
    outlier_z : the threshold a take's score is flagged beyond ([task] outlier_z)
    """

    label: str
    tip: str
    promp: ProMP
    start: Pose
    goal: Pose
    alignment: str
    basis_reason: str
    outlier_z: float


@dataclass(frozen=True)
class TaskTake:
    """One take of a task and its verdict (one ``/task/takes`` message).

    Attributes
    ----------
    name : the take's file name; ``take_sha256`` its bytes' digest
    stamp_ns : its first sample, in the take's own time base
    time_s : (N,) its demonstration's samples (the DMP stage's), seconds since the first
    positions : (N, J) their joints, rad
    phase : (N,) where they lie on the task's phase (aligned)
    measured : (N,) bool, false where a sample was filled in (no pose, or its IK failed)
    start, goal : its first and last ``/clean/pose``
    used : the model was learned from it (false for an outlier left out)
    log_likelihood : of its samples under the model learned without it, per value (samples x
        joints): higher is likelier
    score : that log-likelihood in robust standard deviations from the takes' median (MAD):
        negative is less likely than most takes
    outlier : ``score`` below minus the task's ``outlier_z``
    reason : why, in words ("" when not an outlier)
    worst_joints : the joints furthest from the model, worst first
    worst_from, worst_to : the part of the movement where they are (phase)
    """

    name: str
    take_sha256: str
    stamp_ns: int
    time_s: np.ndarray
    positions: np.ndarray
    phase: np.ndarray
    measured: np.ndarray
    start: Pose
    goal: Pose
    used: bool
    log_likelihood: float
    score: float
    outlier: bool
    reason: str = ""
    worst_joints: tuple[str, ...] = ()
    worst_from: float = float("nan")
    worst_to: float = float("nan")

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1]) if len(self.time_s) else 0.0


@dataclass(frozen=True)
class PlanBand:
    """What a task plan adds to a joint trajectory (one ``/task/plan/NAME/band`` message): the
    conditioned distribution's band and what it was conditioned on.

    Attributes
    ----------
    stamp_ns : where the plan starts (0: a task has no time base of its own)
    joint_names : (J,)
    time_from_start_s : (M,) the plan's waypoints
    lower, upper : (M, J) mean -/+ ``sigmas`` standard deviations of the conditioned trajectory, rad
    sigmas : the band's half-width in standard deviations
    via_time_s : (V,) the via-points' times, seconds from the start
    via_offset_m : (V, 3) each via-point's offset from the mean path's endpoint there, ``base``
    observed_phase : (O,) the phases conditioned on (start 0, goal 1, the via-points)
    observed_joints : (O, J) the joints there (IK of the query's poses), rad
    """

    stamp_ns: int
    joint_names: tuple[str, ...]
    time_from_start_s: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    sigmas: float
    via_time_s: np.ndarray
    via_offset_m: np.ndarray
    observed_phase: np.ndarray
    observed_joints: np.ndarray


@dataclass(frozen=True)
class TaskVerdict:
    """One take's verdict in a task, as a take's summary shows it (:class:`TaskTake`'s, with the
    task it is from)."""

    task: str
    log_likelihood: float
    score: float
    threshold: float
    outlier: bool
    reason: str

    def columns(self) -> dict[str, str | float | bool | None]:
        """The summary table's task columns."""
        return {
            "task": self.task,
            "task_log_likelihood": self.log_likelihood,
            "task_score": self.score,
            "task_outlier": self.outlier,
            "task_outlier_reason": self.reason or None,
        }


TASK_COLUMNS = ("task", "task_log_likelihood", "task_score", "task_outlier", "task_outlier_reason")


@dataclass(frozen=True)
class Task:
    """Everything in one task file.

    The learning adds ``model`` and ``takes``; ``demoreel plan`` adds, per plan name, the
    conditioned mean (``plans``, absent when the IK of a pose failed), its endpoint path by
    forward kinematics (``plan_paths``), its band and observations (``plan_bands``) and its
    status (``plan_status``, the DMP plans' :class:`~demoreel.pipeline.contents.PlanStatus`).
    """

    model: TaskModel
    takes: tuple[TaskTake, ...]
    provenance: dict[str, str] = field(default_factory=dict)
    plans: dict[str, JointPlan] = field(default_factory=dict)
    plan_paths: dict[str, PoseSeries] = field(default_factory=dict)
    plan_bands: dict[str, PlanBand] = field(default_factory=dict)
    plan_status: dict[str, PlanStatus] = field(default_factory=dict)
    path: Path | None = None

    def verdicts(self) -> dict[str, TaskVerdict]:
        """Each take's verdict by its sha256."""
        name = self.path.name if self.path is not None else self.model.label
        return {
            t.take_sha256: TaskVerdict(name, t.log_likelihood, t.score, self.model.outlier_z, t.outlier, t.reason)
            for t in self.takes
        }
