"""What the batch stages make of a take, as arrays: the contents of a derived file.

Pure types (numpy only), so a stage can return them without importing the derived file's
codec or writer (:mod:`demoreel.pipeline.derived`). Frames: positions are in the robot's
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
class Derived:
    """Everything in one derived file; fields of stages that did not run are None."""

    windows: WindowStats
    pose: PoseSeries
    histograms: dict[str, Histogram]
    provenance: dict[str, str] = field(default_factory=dict)
    ik_joint_states: JointStates | None = None
    ik_status: IkStatus | None = None
    dmp_plans: dict[str, JointPlan] | None = None
    path: Path | None = None
