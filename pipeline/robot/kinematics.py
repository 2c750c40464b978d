"""Float64 forward kinematics of a serial URDF chain, independent of pytorch-kinematics.

The IK solver works in float32 with pytorch-kinematics, whose parser keeps link origins in
float32; this module re-parses the URDF with the standard library and composes the chain in
float64 with numpy, so every reported IK solution is checked by code that shares nothing with
the solver but the URDF text.

Frames: every pose is the tip link's frame expressed in the chain's root link (``base`` for
Baxter). Positions in metres, angles in radians, quaternions in ROS order ``x, y, z, w``.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline.robot import baxter


@dataclass(frozen=True)
class SerialChain:
    """A root-to-tip chain as fixed transforms interleaved with revolute joints.

    Attributes
    ----------
    base, tip : root and tip link names
    joint_names : (N,) revolute joints from root to tip
    limits_rad : (N, 2) lower, upper position limits
    velocity_limits_rad_s : (N,) each joint's ``<limit velocity>``, rad/s; inf where the URDF
        gives none
    origins : (N + 1, 4, 4) fixed transform before joint i (index N: joint N-1 to tip); every
        fixed joint along the way is folded into these
    axes : (N, 3) unit rotation axis of each joint in its own frame
    """

    base: str
    tip: str
    joint_names: tuple[str, ...]
    limits_rad: np.ndarray
    velocity_limits_rad_s: np.ndarray
    origins: np.ndarray
    axes: np.ndarray


def _floats(text: str | None, n: int = 3) -> np.ndarray:
    return np.zeros(n) if text is None else np.array([float(v) for v in text.split()], dtype=np.float64)


def _attribute(element: ET.Element | None, key: str, what: str) -> str:
    """Attribute ``key`` of ``element`` (``what``, for the message); ``ValueError`` when either is missing."""
    value = None if element is None else element.get(key)
    if value is None:
        raise ValueError(f"URDF {what} has no {key}")
    return value


def origin_matrix(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(4, 4) transform of a URDF ``<origin>``: rpy are fixed-axis roll, pitch, yaw (Rz Ry Rx)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def parse_chain(urdf: str, base: str, tip: str) -> SerialChain:
    """The serial chain from ``base`` to ``tip`` in the URDF text ``urdf``.

    Raises
    ------
    ValueError : a link is missing, the tip is not below the base, a joint type other than
        fixed/revolute lies on the way, or a joint on it lacks its name, parent or child link
    """
    root = ET.fromstring(urdf)
    joints = root.findall("joint")  # transmissions nest <joint> too
    by_child = {_attribute(j.find("child"), "link", f"joint {j.get('name')!r} <child>"): j for j in joints}
    links = {link.get("name") for link in root.findall("link")}
    for name in (base, tip):
        if name not in links:
            raise ValueError(f"URDF has no link {name!r}")
    path = []
    link = tip
    while link != base:
        if link not in by_child:
            raise ValueError(f"link {tip!r} is not below {base!r}")
        joint = by_child[link]
        path.append(joint)
        link = _attribute(joint.find("parent"), "link", f"joint {joint.get('name')!r} <parent>")
    path.reverse()

    origins, axes, names, limits, speeds = [], [], [], [], []
    pending = np.eye(4)
    for joint in path:
        origin = joint.find("origin")
        T = np.eye(4) if origin is None else origin_matrix(_floats(origin.get("xyz")), _floats(origin.get("rpy")))
        pending = pending @ T
        kind = joint.get("type")
        if kind == "fixed":
            continue
        if kind not in ("revolute", "continuous"):
            raise ValueError(f"joint {joint.get('name')!r} has unsupported type {kind!r}")
        axis_el = joint.find("axis")
        axis = np.array([1.0, 0.0, 0.0]) if axis_el is None else _floats(axis_el.get("xyz"))
        limit = joint.find("limit")
        if kind == "continuous" or limit is None:
            lo, hi = -np.inf, np.inf
        else:
            lo, hi = float(limit.get("lower", "-inf")), float(limit.get("upper", "inf"))
        # URDF requires velocity on a revolute joint's <limit>; a continuous one may omit it
        speed = float(limit.get("velocity", "inf")) if limit is not None else np.inf
        origins.append(pending)
        axes.append(axis / np.linalg.norm(axis))
        names.append(_attribute(joint, "name", "moving joint"))
        limits.append((lo, hi))
        speeds.append(speed if speed > 0 else np.inf)
        pending = np.eye(4)
    origins.append(pending)
    return SerialChain(
        base=base,
        tip=tip,
        joint_names=tuple(names),
        limits_rad=np.array(limits, dtype=np.float64).reshape(-1, 2),
        velocity_limits_rad_s=np.array(speeds, dtype=np.float64),
        origins=np.stack(origins),
        axes=np.array(axes, dtype=np.float64).reshape(-1, 3),
    )


@functools.cache
def baxter_right_arm(tip: str = "right_gripper") -> SerialChain:
    """Baxter's right arm from ``base`` to ``tip`` (one of :data:`baxter.TIP_LINKS`)."""
    if tip not in baxter.TIP_LINKS:
        raise ValueError(f"tip must be one of {baxter.TIP_LINKS}, not {tip!r}")
    chain = parse_chain(baxter.urdf_text(), baxter.BASE_LINK, tip)
    assert chain.joint_names == baxter.RIGHT_ARM_JOINTS, chain.joint_names
    return chain


def _axis_rotations(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """(M, 3, 3) rotations by ``angle_rad`` (M,) about one unit ``axis`` (3,), Rodrigues' formula."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle_rad)[:, None, None], np.cos(angle_rad)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def forward_kinematics(chain: SerialChain, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip poses for joint configurations.

    Parameters
    ----------
    chain : the serial chain
    q_rad : (M, N) or (N,) joint positions, radians, in ``chain.joint_names`` order

    Returns
    -------
    position_m : (M, 3) tip origin in the base frame, metres
    rotation : (M, 3, 3) tip axes as columns, in the base frame
    """
    q = np.atleast_2d(np.asarray(q_rad, dtype=np.float64))
    if q.shape[1] != len(chain.joint_names):
        raise ValueError(f"q_rad must have {len(chain.joint_names)} columns, not {q.shape[1]}")
    T = np.broadcast_to(chain.origins[0], (len(q), 4, 4)).copy()
    for i, axis in enumerate(chain.axes):
        if axis[0] == 0.0 and axis[1] == 0.0:
            # About z (every Baxter joint): R Rz(q) mixes only the first two columns.
            c, s = np.cos(q[:, i] * axis[2])[:, None], np.sin(q[:, i] * axis[2])[:, None]
            x, y = T[:, :3, 0].copy(), T[:, :3, 1]
            T[:, :3, 0] = c * x + s * y
            T[:, :3, 1] = c * y - s * x
        else:
            T[:, :3, :3] = T[:, :3, :3] @ _axis_rotations(axis, q[:, i])
        T = T @ chain.origins[i + 1]
    return T[:, :3, 3].copy(), T[:, :3, :3].copy()


def quat_xyzw_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """(M, 4) unit quaternions ``x, y, z, w`` (w >= 0) of rotation matrices (M, 3, 3)."""
    quat_xyzw = Rotation.from_matrix(rotation).as_quat()
    return np.where(quat_xyzw[:, 3:4] < 0, -quat_xyzw, quat_xyzw)


def rotation_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """(M, 3, 3) rotation matrices of quaternions ``x, y, z, w`` (M, 4), normalised first."""
    return Rotation.from_quat(np.atleast_2d(quat_xyzw)).as_matrix()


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


def pose_residuals(
    position_m: np.ndarray, rotation: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance (M,) in metres and rotation angle (M,) in degrees between poses and targets."""
    return np.linalg.norm(position_m - target_position_m, axis=-1), rotation_angle_deg(target_rotation, rotation)


def within_limits(chain: SerialChain, q_rad: np.ndarray, tolerance_rad: float = 1e-9) -> np.ndarray:
    """(M,) True where every joint of ``q_rad`` (M, N) lies inside the chain's limits."""
    lo, hi = chain.limits_rad[:, 0], chain.limits_rad[:, 1]
    return np.all((q_rad >= lo - tolerance_rad) & (q_rad <= hi + tolerance_rad), axis=-1)
