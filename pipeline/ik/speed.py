"""Joint speeds along a take's IK path and their check against the URDF's velocity limits.

A pose is stamped with its window's centre, so consecutive poses are one window apart, or
several where windows without a pose lie between them. The speed of a step is the joint
motion over the time between the two stamps: a step across a gap may move further at the same
speed. Torch-free; :func:`speed_check` fills ``/ik/status``'s velocity fields and
:func:`~demoreel.pipeline.ik.summary.ik_summary` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.schemas.arrays import NS


def step_durations_s(stamp_ns: np.ndarray) -> np.ndarray:
    """(M - 1,) seconds between consecutive stamps (M,) int64 ns; at least 1 ns each."""
    return np.maximum(np.diff(np.asarray(stamp_ns, np.int64)), 1) / NS


def joint_speeds(q_rad: np.ndarray, stamp_ns: np.ndarray) -> np.ndarray:
    """(M - 1, J) |joint speed| in rad/s of each step between consecutive rows of q (M, J)."""
    return np.abs(np.diff(np.asarray(q_rad, np.float64), axis=0)) / step_durations_s(stamp_ns)[:, None]


@dataclass(frozen=True)
class SpeedCheck:
    """Each pose's step from the previous pose against the joints' velocity limits (M poses).

    Attributes
    ----------
    speed_rad_s : (M, J) |joint speed| of the step into each pose, rad/s; 0 for pose 0
    ratio : (M,) the step's largest speed / velocity limit over the joints; 0 for pose 0
    joint : (M,) int64 the joint with that ratio; -1 for pose 0
    within : (M,) bool ``ratio <= 1``: every joint within its limit (pose 0: true)
    """

    speed_rad_s: np.ndarray
    ratio: np.ndarray
    joint: np.ndarray
    within: np.ndarray

    def __len__(self) -> int:
        return len(self.ratio)


def speed_check(q_rad: np.ndarray, stamp_ns: np.ndarray, velocity_limits_rad_s: np.ndarray) -> SpeedCheck:
    """The :class:`SpeedCheck` of a joint path: q (M, J) rad at stamps (M,) ns, limits (J,) rad/s."""
    q = np.asarray(q_rad, np.float64)
    m, j = q.shape
    speed = np.zeros((m, j))
    if m > 1:
        speed[1:] = joint_speeds(q, stamp_ns)
    ratios = speed / np.asarray(velocity_limits_rad_s, np.float64)
    joint = np.argmax(ratios, axis=1) if j else np.zeros(m, np.int64)
    ratio = ratios[np.arange(m), joint] if j else np.zeros(m)
    if m:
        joint[0] = -1
    return SpeedCheck(speed, ratio, joint.astype(np.int64), ratio <= 1.0)
