"""Stage 5: the hand's orientation from wrist W, hand H and thumb T (thesis eq. 3.11-3.15).

    a = WH / |WH|,   n = (a x WT) / |a x WT|,   o = (a x n) / |a x n|,   R = [n o a]

with n, o, a as the columns of R (eq. 3.15's bottom row is n_z o_z a_z). The orientation of
a window is computed from the window's **medians** of W, H and T (after the cosine filter),
not as a mean of per-record rotations: the medians are what the position uses too, and a
median of points is robust where averaging rotations is not.

The quaternion comes from a sign-correct conversion (Shepperd's method, vectorised), not
eq. 3.16-3.19, whose positive roots lose the signs of x, y, z. q and -q are the same rotation; consecutive windows are kept in one hemisphere
(``q_k . q_{k-1} >= 0``) so that interpolation and IK seeds do not see a jump. Order: ROS
x, y, z, w (``quat_xyzw``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OrientationStats:
    """Stage 5's count: ``windows_without_orientation``, windows with records kept whose medians
    give no orientation (thumb median on the wrist-hand line)."""

    windows_without_orientation: int


def hand_frame(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices R = [n o a] from wrist, hand and thumb.

    Parameters
    ----------
    points_m : (K, 3, 3) ``[window, point, axis]``, points wrist, hand, thumb, robot frame

    Returns
    -------
    R : (K, 3, 3) float64, columns n, o, a; identity where undefined
    valid : (K,) bool, false where a point is non-finite, WH has zero length or WT is
        parallel to WH (no orientation)
    """
    wh = points_m[:, 1] - points_m[:, 0]
    wt = points_m[:, 2] - points_m[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        a = wh / np.linalg.norm(wh, axis=1, keepdims=True)
        n = np.cross(a, wt)
        n_len = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / n_len
    # a and n are orthonormal, so a x n is already unit; its norm would be 1 up to rounding
    o = np.cross(a, n)
    R = np.stack([n, o, a], axis=2)
    valid = np.isfinite(R).all(axis=(1, 2)) & (n_len[:, 0] > 1e-12)
    R[~valid] = np.eye(3)
    return R, valid


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(K, 4) unit quaternions, order x, y, z, w, of (K, 3, 3) rotation matrices; sign-correct.

    Shepperd's method: per matrix, solve from the largest of 1 + trace and 1 + 2 R_ii - trace
    (that component is at least 1/2, so nothing cancels), then take the others from the
    off-diagonal sums and differences, which carry the signs eq. 3.16-3.19 throw away.
    """
    R = np.asarray(R, np.float64)
    k = len(R)
    if k == 0:
        return np.zeros((0, 4))
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    trace = r00 + r11 + r22
    # 4 q_i^2 for i = x, y, z, w
    four_sq = np.stack([1 + 2 * r00 - trace, 1 + 2 * r11 - trace, 1 + 2 * r22 - trace, 1 + trace], axis=1)
    big = np.argmax(four_sq, axis=1)
    s = 2.0 * np.sqrt(four_sq[np.arange(k), big])  # 4 |q_big|
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    # rows: the four numerators of (x, y, z, w) for each choice of the big component
    num = np.stack([
        np.stack([s * s / 4, s01, s02, d21], axis=1),  # x largest
        np.stack([s01, s * s / 4, s12, d02], axis=1),  # y largest
        np.stack([s02, s12, s * s / 4, d10], axis=1),  # z largest
        np.stack([d21, d02, d10, s * s / 4], axis=1),  # w largest
    ], axis=1)  # fmt: skip
    q = num[np.arange(k), big] / s[:, None]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def hemisphere_continuous(quat_xyzw: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions have a non-negative dot product and the first
    has w >= 0. (K, 4) -> (K, 4); each row is the same rotation as before."""
    q = np.asarray(quat_xyzw, np.float64)
    if len(q) == 0:
        return q.copy()
    step = np.sign((q[1:] * q[:-1]).sum(axis=1))
    step[step == 0] = 1.0
    flips = np.cumprod(np.concatenate([[1.0 if q[0, 3] >= 0 else -1.0], step]))
    return q * flips[:, None]


def orientation(median_points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, OrientationStats]:
    """Stage 5: one quaternion per window from its median W, H, T.

    Parameters
    ----------
    median_points_m : (K, 3, 3) ``[window, point, axis]``, NaN rows for windows without records

    Returns
    -------
    quat_xyzw : (M, 4) for the M windows with an orientation, hemisphere-continuous
    valid : (K,) bool, the windows that have one
    stats : :class:`OrientationStats`
    """
    R, valid = hand_frame(median_points_m)
    q = hemisphere_continuous(matrix_to_quat_xyzw(R[valid]))
    had_records = np.isfinite(median_points_m).all(axis=(1, 2))
    return q, valid, OrientationStats(int((had_records & ~valid).sum()))
