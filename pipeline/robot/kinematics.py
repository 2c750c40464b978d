"""Float64 forward kinematics of a serial URDF chain, parsed with the standard library.

The URDF is parsed once into fixed origins and joint axes (:class:`SerialChain`); the IK
solver's fused float32 kernel (:mod:`demoreel.pipeline.ik.kernel`) is built from the same
arrays, and every reported IK solution is checked by :func:`forward_kinematics` here, a
different composition (a rotation and translation per joint) in float64. Rerun's own URDF
parser composes the same poses (a test checks it).

Frames: every pose is the tip link's frame expressed in the chain's root link (``base`` for
Baxter). Positions in metres, angles in radians; rotations in
:mod:`~demoreel.pipeline.robot.rotations`.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.robot import baxter
from demoreel.pipeline.robot.rotations import rotation_angle_deg, rotation_from_rpy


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

    @functools.cached_property
    def walk(self) -> ChainWalk:
        """The float64 :class:`ChainWalk` of this chain (made once)."""
        return ChainWalk(self)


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
    T[:3, :3] = rotation_from_rpy(rpy)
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


def matmul3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, K, M) products of M matrices (3, 3, M) with M matrices (3, K, M) or one (3, K).

    Rows last (the M matrices' entries side by side), so each op is one long loop over the
    rows: ``np.matmul`` over an (M, 3, 3) stack pays per small matrix, several times more. The
    three products and two sums of every entry run in the same order whatever M is, so a
    row's result never depends on the rows beside it.
    """
    b = b if b.ndim == 3 else b[:, :, None]
    return a[:, 0, None] * b[0, None] + a[:, 1, None] * b[1, None] + a[:, 2, None] * b[2, None]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b along axis 0 of (3, ...) arrays: six products, without ``np.cross``'s overhead."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# Up to this many rows the walk's cost is its op count, above it the arrays' length: few rows
# go through the joints' turned rows made in one go (:meth:`ChainWalk._few`), many through
# one expression per joint that makes no temporaries beyond (3, 4, M) (a plan's 6,000-pose FK
# was 2x slower the other way). Both give the same bits.
_FEW_ROWS = 256


class ChainWalk:
    """A serial chain walked from root to tip for many configurations at once, rows last.

    Every joint's rotation about its axis and the fixed origin after it are applied to all M
    configurations together: R (3, 3, M), the frame's axes; p (3, M), its origin. A joint
    about z (every Baxter joint) turns by mixing the two first rows of the next origin's
    (3, 4) [rotation | translation]: ``R Rz(q) T = x (c T0 - s T1) + y (s T0 + c T1) + z T2``
    with x, y, z the columns of R, about 20 array ops per joint whatever M is. On few rows
    (the IK's steps: a cartesian plan's chain is one row per take) the op count is the cost:
    there the turned rows ``c T0 - s T1`` and ``s T0 + c T1``, which depend on q alone, are
    made for every joint in three ops before the walk, which then needs four per joint, the
    same bits (``a - b s`` is ``a + (-b) s`` exactly, and each sum adds x, y, z in that
    order). Other axes go through Rodrigues' formula. Runs in ``dtype`` (float64 for the FK,
    float32 for the IK's descent); every row's result is the same whatever the rows beside it.
    """

    def __init__(self, chain: SerialChain, dtype: type = np.float64) -> None:
        T = chain.origins[:, :3, :]  # (N + 1, 3, 4)
        self.dtype = dtype
        self.R0: np.ndarray = T[0, :, :3, None].astype(dtype)  # (3, 3, 1)
        self.p0: np.ndarray = T[0, :, 3, None].astype(dtype)  # (3, 1)
        self.rows: list[tuple[np.ndarray, ...]] = [
            tuple(T[i, k, :, None].astype(dtype) for k in range(3)) for i in range(1, len(T))
        ]  # (4, 1) each
        after = T[1:]  # (N, 3, 4): the origin after each joint
        # (N, 2, 4, 1) each: the turned rows are A c + B s, A = (T0, T1), B = (-T1, T0)
        self.cos_rows: np.ndarray = after[:, :2, :, None].astype(dtype)
        self.sin_rows: np.ndarray = np.stack([-after[:, 1], after[:, 0]], axis=1)[..., None].astype(dtype)
        self.next = [T[i].astype(dtype) for i in range(1, len(T))]
        self.axes = chain.axes
        self.about_z = (chain.axes[:, 0] == 0.0) & (chain.axes[:, 1] == 0.0)
        self._about_z: list[bool] = [bool(v) for v in self.about_z]  # plain bools: the loop tests them
        self.sign: np.ndarray = np.where(self.about_z, chain.axes[:, 2], 1.0)[:, None].astype(dtype)

    def __call__(
        self, q_rad: np.ndarray, frames: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Tip origin p (3, M) and axes R (3, 3, M) for joints q (N, M) rad, rows last; with
        ``frames`` also each joint's axis z (3, N, M) and the step d (3, N, M) from its origin
        to the next one's (the tip's after the last joint), in the root frame."""
        q: np.ndarray = np.asarray(q_rad, self.dtype)
        if q.shape[1] <= _FEW_ROWS:
            return self._few(q, frames)
        m = q.shape[1]
        C, S = np.cos(q * self.sign), np.sin(q * self.sign)
        R = np.broadcast_to(self.R0, (3, 3, m))
        p = self.p0
        n = len(q) if frames else 0  # the frames are filled only when asked for
        z: np.ndarray = np.empty((3, n, m), self.dtype)
        d: np.ndarray = np.empty((3, n, m), self.dtype)
        for i, (T0, T1, T2) in enumerate(self.rows):
            if self._about_z[i]:
                c, s = C[i], S[i]
                out = R[:, 0, None] * (T0 * c - T1 * s) + R[:, 1, None] * (T0 * s + T1 * c) + R[:, 2, None] * T2
                axis = R[:, 2]
            else:
                out, axis = self._turn_other(R, q, i)
            if frames:
                z[:, i] = axis
                d[:, i] = out[:, 3]
            p = p + out[:, 3]
            R = out[:, :3]
        return p, R, (z if frames else None), (d if frames else None)

    def _few(self, q: np.ndarray, frames: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """:meth:`__call__` on few rows: every joint's turned rows first, then four ops a joint."""
        m = q.shape[1]
        C, S = np.cos(q * self.sign), np.sin(q * self.sign)
        turned_rows = self.cos_rows * C[:, None, None] + self.sin_rows * S[:, None, None]  # (N, 2, 4, M)
        R = np.broadcast_to(self.R0, (3, 3, m))
        p = self.p0
        zs, ds = [], []
        for i, (_, _, T2) in enumerate(self.rows):
            if self._about_z[i]:
                xy = R[:, :2, None] * turned_rows[i]  # (3, 2, 4, M)
                out = xy[:, 0] + xy[:, 1] + R[:, 2, None] * T2
                axis = R[:, 2]
            else:
                out, axis = self._turn_other(R, q, i)
            if frames:
                zs.append(axis)
                ds.append(out[:, 3])
            p = p + out[:, 3]
            R = out[:, :3]
        if not frames:
            return p, R, None, None
        return p, R, np.stack(zs, axis=1), np.stack(ds, axis=1)

    def _turn_other(self, R: np.ndarray, q: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Joint i about an axis other than z (Rodrigues): the next frame (3, 4, M) and the
        joint's axis (3, M)."""
        turned: np.ndarray = np.moveaxis(_axis_rotations(self.axes[i], q[i].astype(np.float64)), 0, -1).astype(
            self.dtype
        )
        spun = matmul3(R, turned)
        return matmul3(spun, self.next[i]), spun[:, 2]


def forward_kinematics(chain: SerialChain, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip poses for joint configurations (:class:`ChainWalk`, float64).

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
    p, R, _, _ = chain.walk(q.T)
    return np.ascontiguousarray(p.T), np.ascontiguousarray(R.transpose(2, 0, 1))


def pose_residuals(
    position_m: np.ndarray, rotation: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance (M,) in metres and rotation angle (M,) in degrees between poses and targets."""
    return np.linalg.norm(position_m - target_position_m, axis=-1), rotation_angle_deg(target_rotation, rotation)


def within_limits(chain: SerialChain, q_rad: np.ndarray, tolerance_rad: float = 1e-9) -> np.ndarray:
    """(M,) True where every joint of ``q_rad`` (M, N) lies inside the chain's limits."""
    lo, hi = chain.limits_rad[:, 0], chain.limits_rad[:, 1]
    return np.all((q_rad >= lo - tolerance_rad) & (q_rad <= hi + tolerance_rad), axis=-1)
