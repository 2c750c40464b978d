"""What the batch stages make of a take, as arrays: the contents of a derived file.

Pure types (numpy only), so a stage can return them without importing the derived file's
codec or writer (:mod:`demoreel.pipeline.derived.file`). Frames: positions are in the robot's
``base`` frame (:data:`ROBOT_FRAME`), metres; stamps are integer nanoseconds in the take's own
time base.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demoreel.schemas.arrays import PoseSeries

ROBOT_FRAME = "base"
# The three tracked points of the right arm, in the order of the (K, 3, 3) statistics arrays.
POINTS: tuple[str, ...] = ("wrist", "hand", "thumb")
AXES: tuple[str, ...] = ("x", "y", "z")


@dataclass(frozen=True)
class WindowStats:
    """Cleaning statistics of K windows (robot frame, metres).

    Attributes
    ----------
    index : (K,) int64, window k covers ``[start_ns, end_ns)``
    stamp_ns : (K,) int64, the window's centre, in the take's time base
    start_ns, end_ns : (K,) int64
    records_in : (K,) int64, records whose time falls in the window
    records_discarded : (K,) int64, by the cosine, finiteness or tracking-state rule
    discarded_fraction : (K,) float32, ``records_discarded / records_in`` (NaN for an empty window)
    has_pose : (K,) bool, false when no record was kept (or the medians give no orientation)
    range_m : (K, 3, 3) float64, max - min over kept records, ``[window, point, axis]`` with
        points :data:`POINTS` and axes x, y, z; NaN where no record was kept
    std_m : (K, 3, 3) float64, population std (ddof = 0), same layout
    orientation_outlier : (K,) bool, the window's orientation was an outlier and comes from its
        neighbours (``[clean] orientation_outlier_deg``)
    orientation_spread_deg : (K,) float64, RMS angle between the kept records' own rotations
        R = [n o a] and the window's orientation before outliers and smoothing, degrees; NaN
        without a pose
    """

    index: np.ndarray
    stamp_ns: np.ndarray
    start_ns: np.ndarray
    end_ns: np.ndarray
    records_in: np.ndarray
    records_discarded: np.ndarray
    discarded_fraction: np.ndarray
    has_pose: np.ndarray
    range_m: np.ndarray
    std_m: np.ndarray
    orientation_outlier: np.ndarray
    orientation_spread_deg: np.ndarray

    def __len__(self) -> int:
        return len(self.index)


@dataclass(frozen=True)
class Histogram:
    """Counts of one statistic over a take's windows; ``len(bin_edges) == len(counts) + 1``."""

    name: str
    unit: str
    bin_edges: np.ndarray
    counts: np.ndarray


@dataclass(frozen=True)
class JointStates:
    """N joint configurations. ``position`` (N, J) float64 rad, columns named by ``name``."""

    stamp_ns: np.ndarray
    name: tuple[str, ...]
    position: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass(frozen=True)
class IkStatus:
    """Outcome of IK per pose (``demoreel_msgs/IkStatus``), N entries.

    Attributes
    ----------
    stamp_ns : (N,) int64, the pose's stamp
    index : (N,) int64, index of the ``/clean/pose`` message solved
    success : (N,) bool
    position_residual_m, orientation_residual_deg : (N,) float64
    reason : (N,) str, one of ``ok``, ``unreachable``, ``joint_limits``, ``not_converged``
    tip : the tip link (the header's frame id)
    within_velocity_limits : (N,) bool, the step from the previous pose keeps every joint
        within its URDF velocity limit (true for pose 0)
    max_speed_ratio : (N,) float64, that step's largest joint speed / velocity limit (0 for pose 0)
    fastest_joint : (N,) str, the joint with that ratio (empty for pose 0)
    """

    stamp_ns: np.ndarray
    index: np.ndarray
    success: np.ndarray
    position_residual_m: np.ndarray
    orientation_residual_deg: np.ndarray
    reason: tuple[str, ...]
    tip: str
    within_velocity_limits: np.ndarray
    max_speed_ratio: np.ndarray
    fastest_joint: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.stamp_ns)


@dataclass(frozen=True)
class JointPlan:
    """One ``trajectory_msgs/JointTrajectory``: M waypoints of J joints.

    ``time_from_start_s`` (M,), ``positions`` (M, J) rad, ``velocities`` (M, J) rad/s or None.
    """

    stamp_ns: int
    joint_names: tuple[str, ...]
    time_from_start_s: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None


@dataclass(frozen=True)
class DmpModel:
    """A learned DMP per dimension: everything needed to plan again (``demoreel_msgs/DmpModel``).

    The Pastor et al. 2009 form of :mod:`demoreel.pipeline.dmp.primitive`. Attributes
    ----------
    names : (J,) dimension names: Baxter joint names (joint space), or ``x y z rx ry rz``
        (the endpoint's position in ``base`` and its rotation vector from the start
        orientation, in the start's hand frame)
    stamp_ns : the demonstration's first sample, take's time base: where plans start
    tau_s : the demonstration's length, seconds
    dt_s : sample time of plans, seconds (tau_s is a whole number of them)
    k_gain, d_gain : spring K and damper D
    alpha : phase constant, tau s' = -alpha s (s(tau) = exp(-alpha))
    centres, widths : (B,) basis centres c_i in the phase and widths h_i
    weights : (J, B) weights w_i per dimension
    start, goal : (J,) the demonstration's first and last sample
    label : the take's demonstration label (which selects the thesis's experiments)
    basis_reason : how the basis count was chosen, in words
    """

    names: tuple[str, ...]
    stamp_ns: int
    tau_s: float
    dt_s: float
    k_gain: float
    d_gain: float
    alpha: float
    centres: np.ndarray
    widths: np.ndarray
    weights: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    label: str = ""
    basis_reason: str = ""

    @property
    def steps(self) -> int:
        """Integration steps from 0 to tau (plans have ``steps + 1`` samples)."""
        return max(1, round(self.tau_s / self.dt_s))


# A plan has at most this many samples (16 min 40 s at the default dt_s of 10 ms): what
# learning and planning allocate grows with them, so a demonstration longer than this many
# steps gets no DMP (the stage says so) and a model asking for more is refused on reading.
MAX_PLAN_STEPS = 100_000


# A plan's outcome (demoreel_msgs/DmpPlanStatus): planned and within the limits, an endpoint
# the IK could not solve, or a trajectory leaving the URDF's position or velocity limits.
PLAN_OK, PLAN_IK_FAILED, PLAN_LIMITS_VIOLATED = "ok", "ik-failed", "limits-violated"
# Where a plan's query came from: always planned, listed in [[dmp.plan]], or `demoreel plan`
# (recorded in the file and planned again by a later `process`).
SOURCE_BUILTIN, SOURCE_CONFIG, SOURCE_COMMAND = "builtin", "config", "command"


@dataclass(frozen=True)
class PlanStatus:
    """The query a plan answers and how it went (one ``/dmp/plan/NAME/status`` message).

    Attributes
    ----------
    name, source, mode : the plan's name, where its query came from, ``joint`` or ``cartesian``
    start_offset_m, goal_offset_m : (3,) the query's offsets, metres, ``base``
    goal_rotate_axis, goal_rotate_deg : the goal's turn about a hand-frame axis
    status : ``ok``, ``ik-failed`` or ``limits-violated``; ``detail`` says why in words
    ik_failed_end, ik_reason : ``start``, ``goal`` or ``path``, and the IK's reason ("" when ok)
    violated_joint, violated_time_s, violated_kind, violated_value, violated_limit : the first
        limit violation (joint, seconds from the plan's start, ``position`` or ``velocity``,
        rad or rad/s, and the limit it crossed); "" and NaN when none
    joint_mse_rad2 : squared joint difference from the demonstration's IK joints at its
        measured samples, mean over samples and joints
    final_position_error_m, final_orientation_error_deg : the plan's last endpoint against the
        query's goal pose
    max_joint_speed_rad_s : the largest joint speed of the plan
    translation_done_s : t_T, the first time after which the endpoint stays within 5% of the
        start-to-goal distance of its final position
    rho : the early-turn measure pi_R(t_T), pi_R(t) = angle(R(0), R(t)) / angle(R(0), R(tau))
    rho_relative : the same with angles measured from the planner's own reproduction
        (the fraction of the requested orientation change already made at t_T)
    max_velocity_jump_fraction : the largest jump of a joint velocity between samples (see
        :func:`demoreel.pipeline.dmp.plan.velocity_jump`) as a fraction of the plan's peak joint
        speed: a hand-off between chained primitives that does not match velocities shows here
    NaN wherever a number does not apply (no trajectory, no turn).
    """

    name: str
    source: str
    mode: str
    stamp_ns: int
    start_offset_m: tuple[float, float, float]
    goal_offset_m: tuple[float, float, float]
    goal_rotate_axis: str
    goal_rotate_deg: float
    status: str
    detail: str = ""
    ik_failed_end: str = ""
    ik_reason: str = ""
    violated_joint: str = ""
    violated_time_s: float = float("nan")
    violated_kind: str = ""
    violated_value: float = float("nan")
    violated_limit: float = float("nan")
    joint_mse_rad2: float = float("nan")
    final_position_error_m: float = float("nan")
    final_orientation_error_deg: float = float("nan")
    max_joint_speed_rad_s: float = float("nan")
    translation_done_s: float = float("nan")
    rho: float = float("nan")
    rho_relative: float = float("nan")
    max_velocity_jump_fraction: float = float("nan")


@dataclass(frozen=True)
class Derived:
    """Everything in one derived file; fields of stages that did not run are None.

    The DMP stage adds ``dmp_model`` (joint space), ``dmp_cartesian`` (the endpoint's, for the
    ``cartesian`` planning mode) and, per plan name, ``dmp_plans`` (the trajectory; absent for
    a plan whose IK failed), ``dmp_plan_paths`` (its endpoint path by forward kinematics) and
    ``dmp_plan_status``.
    """

    windows: WindowStats
    pose: PoseSeries
    histograms: dict[str, Histogram]
    provenance: dict[str, str] = field(default_factory=dict)
    ik_joint_states: JointStates | None = None
    ik_status: IkStatus | None = None
    dmp_plans: dict[str, JointPlan] | None = None
    path: Path | None = None
    dmp_model: DmpModel | None = None
    dmp_cartesian: DmpModel | None = None
    dmp_plan_paths: dict[str, PoseSeries] | None = None
    dmp_plan_status: dict[str, PlanStatus] | None = None
