"""The fused float32 forward kinematics and geometric Jacobian the IK descends on.

Built from pytorch-kinematics' parse of the URDF (:func:`torch_chain`), then carried as a few
constant tensors per joint (:class:`ArmKernel`): about 20 tensor ops per call instead of
pytorch-kinematics' 4x4 product over all 13 frames. Frames: positions in ``base``, metres;
joint angles rad; rotations as (3, 3) matrices whose columns are the tip's axes. torch is
imported when a kernel is built, not with this module.
"""

from __future__ import annotations

import contextlib
import functools
import io
from typing import Any

import numpy as np


@functools.cache
def torch_chain(tip: str) -> Any:
    import pytorch_kinematics as pk

    from demoreel.pipeline.robot import baxter

    # urdf_parser_py complains on stderr about gripper tags it does not know; they do not matter here.
    with contextlib.redirect_stderr(io.StringIO()):
        return pk.build_serial_chain_from_urdf(baxter.urdf_text(), tip, baxter.BASE_LINK)


def serial_constants(chain: Any) -> tuple[np.ndarray, np.ndarray]:
    """Fixed transforms (N + 1, 4, 4) and unit joint axes (N, 3) of a pytorch-kinematics serial chain.

    Walks the chain's frames from root to tip, folding every fixed joint's link and joint
    offsets into the origin of the next revolute joint (index N: last joint to the tip), the
    layout of :class:`demoreel.pipeline.robot.kinematics.SerialChain`, but from pytorch-kinematics' own parse.
    """
    origins, axes = [], []
    pending = np.eye(4)
    frame = chain._root
    while True:
        for offset in (frame.link.offset, frame.joint.offset):
            if offset is not None:
                pending = pending @ offset.get_matrix()[0].double().numpy()
        if frame.joint.joint_type == "revolute":
            origins.append(pending)
            axes.append(frame.joint.axis.double().numpy())
            pending = np.eye(4)
        elif frame.joint.joint_type != "fixed":
            raise ValueError(f"joint {frame.joint.name!r} is {frame.joint.joint_type}, not revolute")
        if not frame.children:
            break
        frame = frame.children[0]  # a serial chain: one child per frame
    origins.append(pending)
    unit = np.array(axes).reshape(-1, 3)
    return np.stack(origins), unit / np.linalg.norm(unit, axis=1, keepdims=True)


class ArmKernel:
    """Fused float32 tip pose and geometric Jacobian of a serial revolute chain.

    Does what ``chain.jacobian_tensor(q, ret_eef_pose=True)`` does for the arm in about 20
    tensor ops instead of composing every frame's 4x4 transform: joint i's fixed origin
    rotation times its Rodrigues rotation is ``A_i + sin(q_i) B_i + (1 - cos(q_i)) C_i`` with
    constant A = R0, B = R0 K, C = R0 K^2 (K the axis' cross-product matrix). With R_i the
    rotation of joint i's frame, one product R_i [axis_i | t_(i+1)] gives both the joint axis
    z_i and the step d_i to the next origin (the tip after the last joint), so
    p_tip - p_i = sum_(j >= i) d_j and J_v,i = z_i x (p_tip - p_i), J_w,i = z_i (base frame).
    """

    def __init__(self, chain: Any) -> None:
        import torch

        origins, axes = serial_constants(chain)
        n = len(axes)
        K = np.zeros((n, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
        K -= np.swapaxes(K, 1, 2)
        R0 = origins[:n, :3, :3]
        f32 = functools.partial(torch.tensor, dtype=torch.float32)
        self.torch, self.n = torch, n
        self.A, self.B, self.C = f32(R0)[:, None], f32(R0 @ K)[:, None], f32(R0 @ K @ K)[:, None]  # (N, 1, 3, 3)
        self.G = f32(np.stack([axes, origins[1:, :3, 3]], axis=2))  # (N, 3, 2): axis_i | t_(i+1)
        self.t0 = f32(origins[0, :3, 3])
        self.R_tip = f32(origins[n, :3, :3])

    def __call__(self, q: Any) -> tuple[Any, Any, Any]:
        """Jacobian (B, 6, N), tip position (B, 3) and rotation (B, 3, 3) for q (B, N) float32 rad."""
        torch = self.torch
        # Elementwise, not as one (B, 3) @ (3, 9) product per joint: that GEMM's rounding changed
        # with the number of rows, and a take must get the same answer in any batch (the
        # products below do not; the kernel test checks rows alone against rows in a batch).
        qt = q.T[:, :, None, None]  # (N, B, 1, 1)
        M = torch.addcmul(torch.addcmul(self.A, torch.sin(qt), self.B), 1.0 - torch.cos(qt), self.C)  # (N, B, 3, 3)
        R = M[0]
        W = [R @ self.G[0]]
        for i in range(1, self.n):
            R = R @ M[i]
            W.append(R @ self.G[i])
        W = torch.stack(W, dim=3)  # (B, 3, 2, N)
        z, d = W[:, :, 0], W[:, :, 1]  # (B, 3, N)
        total = d.sum(dim=2)
        to_tip = total[:, :, None] - d.cumsum(dim=2) + d  # p_tip - p_i
        J = torch.cat([torch.linalg.cross(z, to_tip, dim=1), z], dim=1)
        return J, self.t0 + total, R @ self.R_tip
