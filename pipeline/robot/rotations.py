"""Rotations in numpy: matrices, quaternions, rotation vectors and URDF roll-pitch-yaw.

Every function is vectorised over leading axes. Conventions: rotation matrices (..., 3, 3)
whose columns are the rotated frame's axes; quaternions ``x, y, z, w`` (ROS order);
rotation vectors (..., 3), axis times angle in rad; roll, pitch, yaw (..., 3) rad about the
fixed axes x, y, z (URDF's ``rpy``: R = Rz(yaw) Ry(pitch) Rx(roll)).

They follow the formulas of ``scipy.spatial.transform.Rotation`` (the tests compare them to
it), without importing scipy: planning, the IK and the kinematics are on the path of commands
a person waits for, and importing ``scipy.spatial`` alone costs longer than a plan.
"""

from __future__ import annotations

import numpy as np

# Below this angle (rad) the ratios of sin and the angle use their Taylor series.
_SMALL_ANGLE = 1e-3


def rotation_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of quaternions ``x, y, z, w`` (..., 4), normalised first."""
    q = np.asarray(quat_xyzw, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    rows = (
        (xx - yy - zz + ww, 2 * (xy - zw), 2 * (xz + yw)),
        (2 * (xy + zw), -xx + yy - zz + ww, 2 * (yz - xw)),
        (2 * (xz - yw), 2 * (yz + xw), -xx - yy + zz + ww),
    )
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def quat_xyzw_from_rotation(rotation: np.ndarray, canonical: bool = True) -> np.ndarray:
    """(..., 4) unit quaternions ``x, y, z, w`` of rotation matrices (..., 3, 3).

    Shepperd's method: the quaternion is built from the largest of the trace and the diagonal,
    so no component is found by subtracting nearly equal numbers. ``canonical``: w >= 0 (one of
    the two quaternions of a rotation); otherwise the component built first comes out positive,
    as ``Rotation.from_matrix(...).as_quat()`` returns them.
    """
    R = np.asarray(rotation, np.float64)
    diag = np.stack([R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    trace = diag.sum(axis=-1)
    choice = np.argmax(np.concatenate([diag, trace[..., None]], axis=-1), axis=-1)
    q = np.empty((*R.shape[:-2], 4))
    # the trace is largest: w first
    q[..., 0] = R[..., 2, 1] - R[..., 1, 2]
    q[..., 1] = R[..., 0, 2] - R[..., 2, 0]
    q[..., 2] = R[..., 1, 0] - R[..., 0, 1]
    q[..., 3] = 1.0 + trace
    for i in range(3):  # diagonal entry i is largest: component i first
        sel = choice == i
        if not sel.any():
            continue
        j, k = (i + 1) % 3, (i + 2) % 3
        Ri = R[sel]
        qi = np.empty((len(Ri), 4))
        qi[:, i] = 1.0 - trace[sel] + 2.0 * Ri[:, i, i]
        qi[:, j] = Ri[:, j, i] + Ri[:, i, j]
        qi[:, k] = Ri[:, k, i] + Ri[:, i, k]
        qi[:, 3] = Ri[:, k, j] - Ri[:, j, k]
        q[sel] = qi
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q) if canonical else q


def quat_xyzw_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w >= 0) of rotation vectors (..., 3): axis times angle, rad."""
    v = np.asarray(rotvec, np.float64)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    small = angle <= _SMALL_ANGLE
    a2 = angle * angle
    # sin(angle / 2) / angle, by its series near 0
    scale = np.where(small, 0.5 - a2 / 48 + a2 * a2 / 3840, np.sin(angle / 2) / np.where(small, 1.0, angle))
    return np.concatenate([scale * v, np.cos(angle / 2)], axis=-1)


def rotvec_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (angle in [0, pi]) of unit quaternions (..., 4)."""
    q = np.asarray(quat_xyzw, np.float64)
    q = np.where(q[..., 3:4] < 0, -q, q)
    xyz, w = q[..., :3], q[..., 3:]
    angle = 2 * np.arctan2(np.linalg.norm(xyz, axis=-1, keepdims=True), w)
    small = angle <= _SMALL_ANGLE
    a2 = angle * angle
    # angle / sin(angle / 2), by its series near 0
    scale = np.where(small, 2 + a2 / 12 + 7 * a2 * a2 / 2880, angle / np.sin(np.where(small, 1.0, angle) / 2))
    return scale * xyz


def rotation_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of rotation vectors (..., 3): axis times angle, rad."""
    return rotation_from_quat_xyzw(quat_xyzw_from_rotvec(rotvec))


def rotvec_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (axis times angle in [0, pi], rad) of rotations (..., 3, 3)."""
    return rotvec_from_quat_xyzw(quat_xyzw_from_rotation(rotation))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 4) Hamilton products a b of quaternions ``x, y, z, w`` (..., 4), broadcast: the
    rotation b, then a."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    cross = np.stack(
        [
            av[..., 1] * bv[..., 2] - av[..., 2] * bv[..., 1],
            av[..., 2] * bv[..., 0] - av[..., 0] * bv[..., 2],
            av[..., 0] * bv[..., 1] - av[..., 1] * bv[..., 0],
        ],
        axis=-1,
    )
    w = aw * bw - (av * bv).sum(axis=-1, keepdims=True)
    return np.concatenate([aw * bv + bw * av + cross, w], axis=-1)


def quat_inverse(quat_xyzw: np.ndarray) -> np.ndarray:
    """(..., 4) inverses of unit quaternions (..., 4): their conjugates."""
    q = np.asarray(quat_xyzw, np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def normalized(quat_xyzw: np.ndarray) -> np.ndarray:
    """(..., 4) the quaternions scaled to unit length."""
    q = np.asarray(quat_xyzw, np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_angle_rad(quat_xyzw: np.ndarray) -> np.ndarray:
    """(...,) rotation angle in [0, pi], rad, of unit quaternions (..., 4)."""
    q = np.asarray(quat_xyzw, np.float64)
    return 2 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))


def rotation_from_rpy(rpy_rad: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of roll, pitch, yaw (..., 3) about the fixed axes: Rz(y) Ry(p) Rx(r)."""
    r, p, y = np.moveaxis(np.asarray(rpy_rad, np.float64), -1, 0)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rows = (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees of the rotation between rotations ``a`` and ``b`` ((..., 3, 3), broadcast)."""
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    # The angle of a^T b from its trace; clipped because rounding can leave [-1, 1].
    cos = np.clip((np.einsum("...ji,...ji->...", a, b) - 1.0) / 2.0, -1.0, 1.0)
    # Near 0 the arccos of the trace loses precision (1e-8 rad -> 1e-4 rad); the skew part is exact there.
    delta = np.swapaxes(a, -1, -2) @ b
    skew = np.stack(
        [delta[..., 2, 1] - delta[..., 1, 2], delta[..., 0, 2] - delta[..., 2, 0], delta[..., 1, 0] - delta[..., 0, 1]],
        -1,
    )
    return np.degrees(np.arctan2(np.linalg.norm(skew, axis=-1) / 2.0, cos))
