"""Stage 5: the hand's orientation from wrist W, hand H and thumb T (thesis eq. 3.11-3.15).

    a = WH / |WH|,   n = (a x WT) / |a x WT|,   o = (a x n) / |a x n|,   R = [n o a]

with n, o, a as the columns of R (eq. 3.15's bottom row is n_z o_z a_z). The orientation of
a window is computed from the window's **medians** of W, H and T (after the cosine filter),
not as a mean of per-record rotations: the medians are what the position uses too, and a
median of points is robust where averaging rotations is not.

The quaternion comes from a sign-correct conversion (scipy's ``Rotation.from_matrix``,
Shepperd-style branch choice), not eq. 3.16-3.19, whose positive roots lose the signs of
x, y, z. q and -q are the same rotation; consecutive windows are kept in one hemisphere
(``q_k . q_{k-1} >= 0``) so that interpolation and IK seeds do not see a jump. Order: ROS
x, y, z, w (``quat_xyzw``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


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
    """(K, 4) unit quaternions, order x, y, z, w, of (K, 3, 3) rotation matrices; sign-correct."""
    if len(R) == 0:
        return np.zeros((0, 4))
    return Rotation.from_matrix(R).as_quat()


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


def orientation(median_points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """Stage 5: one quaternion per window from its median W, H, T.

    Parameters
    ----------
    median_points_m : (K, 3, 3) ``[window, point, axis]``, NaN rows for windows without records

    Returns
    -------
    quat_xyzw : (M, 4) for the M windows with an orientation, hemisphere-continuous
    valid : (K,) bool, the windows that have one
    stats : ``{"windows_without_orientation": n}`` (windows with records whose medians give
        no orientation)
    """
    R, valid = hand_frame(median_points_m)
    q = hemisphere_continuous(matrix_to_quat_xyzw(R[valid]))
    had_records = np.isfinite(median_points_m).all(axis=(1, 2))
    return q, valid, {"windows_without_orientation": int((had_records & ~valid).sum())}
