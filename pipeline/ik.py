"""Stage 7: Baxter right-arm inverse kinematics for the cleaned endpoint poses.

Two modes (``IkConfig.mode``):

``sequential``
    The thesis's: pose i is seeded with the solution of pose i-1, pose 0 with ``first_seed``.
    A failed solve is never used as a seed: the chain goes on from its last good solution (or
    ``first_seed`` again), and a failed first solve is reported in the stats.
``tracks`` (default)
    K seeded tracks solved together in one batch, each started from a different solution of
    the first solvable pose; a track that fails is re-seeded near its last state (and when
    the best path still jumps, tracks also run backward from the last pose). Dynamic
    programming over all track states then picks, per pose, the state that minimises the
    summed joint motion plus a penalty for coming closer than ``limit_margin_rad`` to a limit.

Solving is damped least squares in float32 on the geometric Jacobian of a fused kernel
(:class:`_ArmKernel`, built from pytorch-kinematics' parse of the chain), every step
projected onto the joint limits. Every solution is checked by the independent float64 forward
kinematics of :mod:`demoreel.pipeline.kinematics`: success means position and orientation residuals
within tolerance and every joint within its limits. Failures are reported per pose with a
reason (``unreachable``, ``joint_limits``, ``not_converged``), never dropped.

Structure: each take's solver is a generator (:func:`_solve_take`) that yields batches of
seeds and targets and reads back their checked solutions; :func:`_drive` runs all takes' pending
requests as rows of one pool (:class:`_Pool`), one batched iteration at a time, each row leaving
as soon as it is done. A take solved alone or among others gets the same answer.

torch and pytorch-kinematics are imported inside the solver only, so light commands that
import this module's package do not pay for them.
"""

from __future__ import annotations

import contextlib
import functools
import io
import time
from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline import kinematics
from demoreel.pipeline.config import IkConfig

REASON_OK = "ok"
REASON_UNREACHABLE = "unreachable"
REASON_JOINT_LIMITS = "joint_limits"
REASON_NOT_CONVERGED = "not_converged"

# Orientation error weight in the least-squares step (m per rad): a 1 degree error then weighs
# like 1.7 mm, so neither tolerance dominates the step.
_ORIENTATION_WEIGHT_M = 0.1
# Damping (lambda^2) keeps steps finite near singularities; small enough that convergence
# from a neighbouring pose's solution stays at 2-3 iterations.
_DAMPING_SQ = 1e-4
# No joint moves more than this in one iteration: big steps from random seeds overshoot.
_MAX_STEP_RAD = 0.5
# Null-space drift per iteration: a push of up to _LIMIT_GAIN rad away from a limit closer than
# _LIMIT_ZONE_RAD, and a weak pull to mid-range. Without it seeded tracks slide into limits and
# stall there (tried on the bench set: more re-seeds, larger jumps).
_LIMIT_GAIN = 0.2
_LIMIT_ZONE_RAD = 0.3
_MID_GAIN = 0.2
# A row whose weighted error fails to shrink below 0.8x its previous value 3 times is stuck.
_STALL_RATIO = 0.8
_STALL_STEPS = 3
# The float32 solve stops at half the tolerances so the float64 check has room to spare.
_SOLVE_MARGIN = 0.5
# Per-pose penalty of a failed track state in the DP: larger than any joint motion (7 x 2 pi).
_FAIL_COST = 1e3
_CLASSIFY_SEEDS = 32


@dataclass(frozen=True)
class IkResult:
    """IK outcome for M poses.

    Attributes
    ----------
    q_rad : (M, 7) float64 joint positions, ``baxter.RIGHT_ARM_JOINTS`` order; for a failed
        pose the best attempt found (always within the joint limits)
    success : (M,) bool, position and orientation within tolerance and within limits
    position_residual_m : (M,) float64 distance of the tip from its target, metres
    orientation_residual_deg : (M,) float64 rotation angle between tip and target, degrees
    reason : (M,) str, ``"ok"`` or why the pose failed
    """

    q_rad: np.ndarray
    success: np.ndarray
    position_residual_m: np.ndarray
    orientation_residual_deg: np.ndarray
    reason: np.ndarray


def tool_target_rotation(quat_xyzw: np.ndarray, config: IkConfig) -> np.ndarray:
    """(M, 3, 3) target tip rotations: the pose's rotation times the fixed hand-to-tool rotation."""
    hand = Rotation.from_quat(np.asarray(quat_xyzw, dtype=np.float64).reshape(-1, 4))
    tool = Rotation.from_euler("xyz", config.tool_rotation_rpy_deg, degrees=True)
    return (hand * tool).as_matrix()


def verify(
    q_rad: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray, config: IkConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Float64 check of joint configurations (M, 7) against targets (M, 3), (M, 3, 3).

    Returns
    -------
    success (M,) bool, position_residual_m (M,), orientation_residual_deg (M,), in_limits (M,) bool
    """
    chain = kinematics.baxter_right_arm(config.tip)
    position_m, rotation = kinematics.forward_kinematics(chain, q_rad)
    pos_res, ang_res = kinematics.pose_residuals(position_m, rotation, target_position_m, target_rotation)
    in_limits = kinematics.within_limits(chain, q_rad)
    ok = (pos_res <= config.position_tolerance_m) & (ang_res <= config.orientation_tolerance_deg) & in_limits
    return ok, pos_res, ang_res, in_limits


@functools.cache
def _torch_chain(tip: str) -> Any:
    import pytorch_kinematics as pk

    from demoreel.pipeline import baxter

    # urdf_parser_py complains on stderr about gripper tags it does not know; they do not matter here.
    with contextlib.redirect_stderr(io.StringIO()):
        return pk.build_serial_chain_from_urdf(baxter.urdf_text(), tip, baxter.BASE_LINK)


def _serial_constants(chain: Any) -> tuple[np.ndarray, np.ndarray]:
    """Fixed transforms (N + 1, 4, 4) and unit joint axes (N, 3) of a pytorch-kinematics serial chain.

    Walks the chain's frames from root to tip, folding every fixed joint's link and joint
    offsets into the origin of the next revolute joint (index N: last joint to the tip), the
    layout of :class:`demoreel.pipeline.kinematics.SerialChain`, but from pytorch-kinematics' own parse.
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
    axes = np.array(axes).reshape(-1, 3)
    return np.stack(origins), axes / np.linalg.norm(axes, axis=1, keepdims=True)


class _ArmKernel:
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

        origins, axes = _serial_constants(chain)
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


class _Descent:
    """Batched damped least squares, float32, on the fused kernel's geometric Jacobian."""

    def __init__(self, config: IkConfig) -> None:
        import torch

        self.torch = torch
        self.kernel = _ArmKernel(_torch_chain(config.tip))
        limits = kinematics.baxter_right_arm(config.tip).limits_rad
        self.lo = torch.tensor(limits[:, 0], dtype=torch.float32)
        self.hi = torch.tensor(limits[:, 1], dtype=torch.float32)
        self.limits_rad = limits
        self.pos_tol = config.position_tolerance_m * _SOLVE_MARGIN
        self.ang_tol = np.radians(config.orientation_tolerance_deg) * _SOLVE_MARGIN
        self.config = config
        self.calls = 0

    def new_pool(self) -> _Pool:
        return _Pool(self, self.config)


@dataclass(frozen=True)
class _Solved:
    """A finished request: solutions (B, 7) and their float64 check (see :func:`verify`)."""

    q: np.ndarray
    ok: np.ndarray
    position_residual_m: np.ndarray
    orientation_residual_deg: np.ndarray
    in_limits: np.ndarray


class _Pool:
    """Rows of many requests descending together, one batched iteration per :meth:`step`.

    A request is B seeds with their targets, an iteration budget and whether steps are
    projected onto the joint limits (without: a free solve, used only to tell unreachable
    poses from poses blocked by the limits). Each row leaves the batch as soon as it has
    converged (float32 residuals within half the tolerances), stalled, or used its budget, so
    a request never waits for another's slow rows: the batch mixes requests at whatever stage
    each has reached. Rows retiring together are checked by the float64 FK in one call; a
    finished request's :class:`_Solved` lands in ``finished``.
    """

    BUFFER_ROWS = 1 << 14  # initial rows of the result buffers; they grow when live rows need it

    def __init__(self, solver: _Descent, config: IkConfig) -> None:
        torch = solver.torch
        self.s, self.torch, self.config = solver, torch, config
        self.q = torch.zeros(0, 7)
        self.p_goal = torch.zeros(0, 3)
        self.R_goal = torch.zeros(0, 3, 3)
        self.budget = torch.zeros(0, dtype=torch.int32)
        self.stalled = torch.zeros(0, dtype=torch.int32)
        self.prev = torch.zeros(0)
        self.clamp = torch.zeros(0, dtype=torch.bool)
        # per row, numpy: request, position in it, float64 targets, clamp flag
        self.req = np.zeros(0, dtype=np.int64)
        self.pos = np.zeros(0, dtype=np.int64)
        self.p64 = np.zeros((0, 3))
        self.R64 = np.zeros((0, 3, 3))
        self.clamp64 = np.zeros(0, dtype=bool)
        self.pending: list[tuple] = []
        # Checked rows land in flat buffers, request r owning rows [base[r], base[r] + size[r]),
        # so retiring rows of many requests is one scatter per array, not a loop over requests.
        self.out: dict[int, tuple[int, int]] = {}  # request -> (base, size), while unfinished
        self.base = np.zeros(0, dtype=np.int64)  # per request id
        self.left = np.zeros(0, dtype=np.int64)  # rows not yet retired, per request id
        self.top = 0
        self.buf = self._buffers(self.BUFFER_ROWS)
        self.finished: dict[int, _Solved] = {}
        self.eye = torch.eye(6) * _DAMPING_SQ
        self.w = torch.tensor([1.0, 1.0, 1.0, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M])
        self.mid, self.span = (solver.lo + solver.hi) / 2, solver.hi - solver.lo

    def add(
        self,
        req: int,
        q0_rad: np.ndarray,
        target_position_m: np.ndarray,
        target_rotation: np.ndarray,
        iterations: int,
        clamp: bool = True,
    ) -> None:
        """Queue request ``req``: descend from ``q0_rad`` (B, 7) towards (B, 3), (B, 3, 3) targets."""
        b = len(q0_rad)
        if req >= len(self.base):
            grow = max(req + 1, 2 * len(self.base)) - len(self.base)
            self.base = np.append(self.base, np.zeros(grow, np.int64))
            self.left = np.append(self.left, np.zeros(grow, np.int64))
        if self.top + b > len(self.buf[0]):
            self._compact(b)
        self.out[req] = (self.top, b)
        self.base[req], self.left[req] = self.top, b
        self.top += b
        if b == 0:
            self._finish(req)
        else:
            self.pending.append(
                (
                    req,
                    np.asarray(q0_rad, np.float64),
                    np.asarray(target_position_m, np.float64),
                    np.asarray(target_rotation, np.float64),
                    iterations,
                    clamp,
                )
            )

    def _flush(self) -> None:
        """Append the queued requests' rows: one concatenation per array, not one per request."""
        torch, pend = self.torch, self.pending
        self.pending = []
        sizes = [len(r[1]) for r in pend]
        q0 = np.concatenate([r[1] for r in pend])
        p = np.concatenate([r[2] for r in pend])
        R = np.concatenate([r[3] for r in pend])
        clamp = np.repeat([r[5] for r in pend], sizes)
        self.q = torch.cat([self.q, torch.from_numpy(q0.astype(np.float32))])
        self.p_goal = torch.cat([self.p_goal, torch.from_numpy(p.astype(np.float32))])
        self.R_goal = torch.cat([self.R_goal, torch.from_numpy(R.astype(np.float32))])
        self.budget = torch.cat(
            [self.budget, torch.from_numpy(np.repeat([r[4] for r in pend], sizes).astype(np.int32))]
        )
        self.stalled = torch.cat([self.stalled, torch.zeros(len(q0), dtype=torch.int32)])
        self.prev = torch.cat([self.prev, torch.full((len(q0),), float("inf"))])
        self.clamp = torch.cat([self.clamp, torch.from_numpy(clamp)])
        self.req = np.concatenate([self.req, np.repeat([r[0] for r in pend], sizes)])
        self.pos = np.concatenate([self.pos] + [np.arange(n) for n in sizes])
        self.p64 = np.concatenate([self.p64, p])
        self.R64 = np.concatenate([self.R64, R])
        self.clamp64 = np.concatenate([self.clamp64, clamp])

    def active(self) -> int:
        return len(self.req) + sum(len(r[1]) for r in self.pending)

    @staticmethod
    def _buffers(n: int) -> tuple[np.ndarray, ...]:
        return np.zeros((n, 7)), np.zeros(n, bool), np.zeros(n), np.zeros(n), np.zeros(n, bool)

    def _compact(self, b: int) -> None:
        """Move the unfinished requests' rows to the front of (possibly larger) buffers."""
        live = sum(size for _, size in self.out.values())
        new = self._buffers(max(len(self.buf[0]), 2 * (live + b)))
        top = 0
        for req, (base, size) in self.out.items():
            for old, fresh in zip(self.buf, new, strict=True):
                fresh[top : top + size] = old[base : base + size]
            self.out[req] = (top, size)
            self.base[req] = top
            top += size
        self.buf, self.top = new, top

    def _finish(self, req: int) -> None:
        base, size = self.out.pop(req)
        self.finished[req] = _Solved(*(a[base : base + size].copy() for a in self.buf))

    def _retire(self, gone: np.ndarray, q_done: np.ndarray) -> None:
        lim = self.s.limits_rad
        # float32 rounding of a limit can sit 1e-7 rad outside it; snap back (no pose effect).
        q_done = np.where(self.clamp64[gone, None], np.clip(q_done, lim[:, 0], lim[:, 1]), q_done)
        checks = verify(q_done, self.p64[gone], self.R64[gone], self.config)
        reqs = self.req[gone]
        rows = self.base[reqs] + self.pos[gone]
        for buf, values in zip(self.buf, (q_done, *checks), strict=True):
            buf[rows] = values
        done, count = np.unique(reqs, return_counts=True)
        self.left[done] -= count
        for r in done[self.left[done] == 0]:
            self._finish(int(r))

    def step(self) -> None:
        """One damped least-squares iteration of every active row; retire the rows that are done."""
        if self.pending:
            self._flush()
        torch, s = self.torch, self.s
        s.calls += 1
        q = self.q
        J, p, R = s.kernel(q)
        e_pos = self.p_goal - p
        # sin(angle) * axis of the rotation from R to R_goal (Siciliano's orientation error).
        e_rot = 0.5 * torch.linalg.cross(R, self.R_goal, dim=1).sum(dim=2)
        done = (e_pos.norm(dim=1) <= s.pos_tol) & (e_rot.norm(dim=1) <= np.sin(s.ang_tol))
        done &= (R * self.R_goal).sum(dim=(1, 2)) > 1.0  # trace > 1: the small angle, not pi - angle
        e = torch.cat([e_pos, e_rot], dim=1) * self.w
        err = e.norm(dim=1)
        # A row whose error stops shrinking is stuck (pinned at a limit, or the pose is out of
        # reach): give it up after a few such steps instead of spending its whole budget.
        self.stalled += (err > _STALL_RATIO * self.prev).to(torch.int32)
        self.prev = err
        retire = done | (self.stalled >= _STALL_STEPS) | (self.budget <= 0)
        if bool(retire.any()):
            gone = retire.numpy()
            self._retire(gone, q[retire].numpy().astype(np.float64))
            keep, kept = ~retire, ~gone
            self.req, self.pos, self.p64, self.R64 = self.req[kept], self.pos[kept], self.p64[kept], self.R64[kept]
            self.clamp64 = self.clamp64[kept]
            q, J, e = q[keep], J[keep], e[keep]
            self.p_goal, self.R_goal = self.p_goal[keep], self.R_goal[keep]
            self.budget, self.stalled, self.prev = self.budget[keep], self.stalled[keep], self.prev[keep]
            self.clamp = self.clamp[keep]
        if len(q) == 0:
            self.q = q
            return
        clamp = self.clamp[:, None]
        lo, hi, mid = s.lo, s.hi, self.mid
        Jw = J * self.w[None, :, None]
        # A joint pinned at a limit is taken out of the step, so the other joints make up for
        # it instead of the projection undoing their work.
        pinned = clamp & (((q <= lo + 1e-6) & (mid > q)) | ((q >= hi - 1e-6) & (mid < q)))
        Jw = Jw * (~pinned)[:, None, :]
        Jt = Jw.transpose(1, 2)
        # Redundancy (7 joints, 6 constraints): drift in the null space away from the limits,
        # where a seeded chain would otherwise get stuck, and gently towards mid-range.
        zone = torch.clamp(_LIMIT_ZONE_RAD - (q - lo), min=0) - torch.clamp(_LIMIT_ZONE_RAD - (hi - q), min=0)
        grad = (zone / _LIMIT_ZONE_RAD * _LIMIT_GAIN - (q - mid) / (self.span * self.span) * _MID_GAIN) * clamp
        # dq = J+ e + (I - J+ J) grad with J+ = J^T (J J^T + damping)^-1: one 6x6 solve for both
        # terms (LU beat Cholesky, which pays for a tril copy, and the explicit inverse here).
        rhs = e.unsqueeze(2) - Jw @ grad.unsqueeze(2)
        dq = grad + (Jt @ torch.linalg.solve(Jw @ Jt + self.eye, rhs)).squeeze(2)
        scale = (_MAX_STEP_RAD / dq.abs().amax(dim=1).clamp_min(1e-12)).clamp(max=1.0)
        q = q + dq * scale[:, None]
        self.q = torch.where(clamp, torch.minimum(torch.maximum(q, lo), hi), q)
        self.budget -= 1


def _random_configs(rng: np.random.Generator, limits_rad: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(limits_rad[:, 0], limits_rad[:, 1], size=(n, limits_rad.shape[0]))


def _diverse(candidates: np.ndarray, ok: np.ndarray, start: np.ndarray, k: int) -> np.ndarray:
    """K rows of ``candidates`` (S, 7) where ``ok``: nearest to ``start`` first, then farthest-point."""
    good = candidates[ok]
    chosen = [int(np.argmin(np.abs(good - start).sum(axis=1)))]
    dist = np.abs(good - good[chosen[0]]).sum(axis=1)
    while len(chosen) < min(k, len(good)):
        nxt = int(np.argmax(dist))
        if dist[nxt] < 1e-3:
            break
        chosen.append(nxt)
        dist = np.minimum(dist, np.abs(good - good[nxt]).sum(axis=1))
    picks = good[chosen]
    # Fewer distinct solutions than tracks: repeat them; the duplicates are harmless states.
    return picks[np.arange(k) % len(picks)]


def _limit_penalty(q_rad: np.ndarray, limits_rad: np.ndarray, margin_rad: float) -> np.ndarray:
    """(...,) summed shortfall below ``margin_rad`` of every joint's distance to its nearest limit."""
    d = np.minimum(q_rad - limits_rad[:, 0], limits_rad[:, 1] - q_rad)
    return np.clip(margin_rad - d, 0.0, None).sum(axis=-1) / max(margin_rad, 1e-9)


def _dp(states: np.ndarray, ok: np.ndarray, limits_rad: np.ndarray, margin_rad: float) -> np.ndarray:
    """Index (M,) of the chosen track per pose: Viterbi over states (M, K, 7) of one take.

    Cost = summed |joint motion| between consecutive chosen states + limit-margin penalty per
    state + ``_FAIL_COST`` per failed state. The recursion over poses is inherently sequential;
    each step is a (K, K) array op.
    """
    m, k, _ = states.shape
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    node = _limit_penalty(states, limits_rad, margin_rad) + _FAIL_COST * ~ok  # (M, K)
    cost = node[0].copy()
    back = np.zeros((m, k), dtype=np.int64)
    steps = np.abs(states[1:, None, :, :] - states[:-1, :, None, :]).sum(axis=3)  # (M - 1, K_prev, K)
    cols = np.arange(k)
    for i in range(1, m):
        total = cost[:, None] + steps[i - 1]
        back[i] = np.argmin(total, axis=0)
        cost = total[back[i], cols] + node[i]
    path = np.empty(m, dtype=np.int64)
    path[-1] = int(np.argmin(cost))
    for i in range(m - 1, 0, -1):
        path[i - 1] = back[i, path[i]]
    return path


@dataclass
class _Take:
    """One take's targets and per-pose track states while solving."""

    position_m: np.ndarray  # (M, 3)
    rotation: np.ndarray  # (M, 3, 3)
    states: np.ndarray  # (M, K, 7)
    ok: np.ndarray  # (M, K)
    first_solved: int = -1  # first pose with a verified solution, -1 while none
    reseeded: int = 0  # failed track steps rescued by re-seeding near the last state
    adopted: int = 0  # track steps that took over another track's state
    restarts: int = 0  # poses where every track was lost and all were started afresh
    repaired: bool = False  # backward tracks were added (see _backward)


def _targets(position_m: np.ndarray, quat_xyzw: np.ndarray, config: IkConfig) -> tuple[np.ndarray, np.ndarray]:
    position_m = np.asarray(position_m, dtype=np.float64).reshape(-1, 3)
    quat_xyzw = np.asarray(quat_xyzw, dtype=np.float64).reshape(-1, 4)
    if len(position_m) != len(quat_xyzw):
        raise ValueError(f"{len(position_m)} positions but {len(quat_xyzw)} quaternions")
    if not (np.isfinite(position_m).all() and np.isfinite(quat_xyzw).all()):
        raise ValueError("IK targets must be finite")
    if len(quat_xyzw) and np.any(np.linalg.norm(quat_xyzw, axis=1) < 1e-9):
        raise ValueError("IK target quaternion of zero length")
    return position_m, tool_target_rotation(quat_xyzw, config) if len(quat_xyzw) else np.zeros((0, 3, 3))


# A request to the row pool: seeds (B, 7), target positions (B, 3) and rotations (B, 3, 3),
# iteration budget, projected onto the limits or not. A take's solver is a generator that
# yields requests and is sent back each request's checked solutions, so every take's logic reads
# sequentially while the driver batches all takes' requests together (see _drive).
Request = tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]
Solver = Generator[Request, "_Solved", Any]


def _at(take: _Take, i: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pose i's target repeated n times: (n, 3), (n, 3, 3)."""
    return np.repeat(take.position_m[i][None], n, axis=0), np.repeat(take.rotation[i][None], n, axis=0)


def _multistart(
    take: _Take, i: int, last: np.ndarray, limits: np.ndarray, config: IkConfig, rng: np.random.Generator
) -> Generator[Request, _Solved, np.ndarray | None]:
    """(Re)start the K tracks at pose i from their ``last`` states (K, 7) plus random seeds.

    Used for the first solvable pose and whenever every track is lost. The tracks start from
    distinct solutions, the first one nearest to a last state. Returns the K new states, or
    None when pose i has no solution from any seed (its closest attempts are kept as failed).
    """
    k, n = config.tracks, config.first_pose_seeds
    seeds = np.vstack([last, _random_configs(rng, limits, n)])
    p, R = _at(take, i, k + n)
    sol = yield seeds, p, R, config.max_iterations, True
    q, ok, pos_res = sol.q, sol.ok, sol.position_residual_m
    if not ok.any():
        take.states[i], take.ok[i] = q[np.argsort(pos_res)[np.arange(k) % len(q)]], False
        return None
    near = np.abs(q[:, None, :] - last[None]).sum(axis=2).min(axis=1)
    picks = _diverse(q, ok, q[np.argmin(np.where(ok, near, np.inf))], k)
    take.states[i], take.ok[i] = picks, True
    take.first_solved = i if take.first_solved < 0 else take.first_solved
    return picks


def _track(
    take: _Take, last: np.ndarray, started: bool, limits: np.ndarray, config: IkConfig, rng: np.random.Generator
) -> Generator[Request, _Solved, None]:
    """Fill ``take.states`` (M, K, 7) and ``take.ok`` pose by pose with K seeded tracks.

    ``last`` (K, 7): the tracks' starting states; with ``started`` they are tracked from at
    once (the backward pass), otherwise the first solvable pose gets a multi-start.
    """
    k = config.tracks
    for i in range(len(take.position_m)):
        if take.first_solved < 0 and not started:
            picks = yield from _multistart(take, i, last, limits, config, rng)
            last = last if picks is None else picks
            continue
        p, R = _at(take, i, k)
        sol = yield last, p, R, config.track_iterations, True
        q, ok = sol.q.copy(), sol.ok.copy()
        failed = np.flatnonzero(~ok)
        if len(failed) and config.retries:
            # Re-seed failed tracks near their last good state, all retries in one request.
            r = config.retries
            base = np.repeat(last[failed], r, axis=0)
            retry = np.clip(
                base + rng.normal(scale=config.reseed_noise_rad, size=base.shape), limits[:, 0], limits[:, 1]
            )
            rp, rR = _at(take, i, len(retry))
            rsol = yield retry, rp, rR, config.track_iterations, True
            rq, rok = rsol.q, rsol.ok
            # Of each track's successful retries keep the one nearest its last state.
            d = np.abs(rq - base).sum(axis=1) + np.where(rok, 0.0, np.inf)
            pick = np.arange(len(failed)) * r + d.reshape(-1, r).argmin(axis=1)
            found = np.isfinite(d[pick])
            q[failed[found]], ok[failed[found]] = rq[pick[found]], True
            take.reseeded += int(found.sum())
        if not ok.any():
            take.restarts += take.first_solved >= 0
            picks = yield from _multistart(take, i, last, limits, config, rng)
            last = last if picks is None else picks
            continue
        if not ok.all():
            # A track lost even after re-seeding (its branch ended at a limit) takes over the
            # nearest surviving track's state, so K tracks stay alive.
            alive, lost = np.flatnonzero(ok), np.flatnonzero(~ok)
            d = np.abs(last[lost][:, None, :] - q[alive][None, :, :]).sum(axis=2)
            q[lost], ok[lost] = q[alive[d.argmin(axis=1)]], True
            take.adopted += len(lost)
        take.states[i], take.ok[i] = q, ok
        last = q


def _needs_backward(take: _Take, path: np.ndarray, config: IkConfig) -> bool:
    """Whether the best forward path jumps by more than ``repair_jump_rad`` or fails somewhere."""
    if len(path) < 2:
        return False
    q = take.states[np.arange(len(path)), path]
    return max_joint_jump_rad(q) > config.repair_jump_rad or not take.ok.any(axis=1).all()


def _backward(take: _Take, limits: np.ndarray, config: IkConfig, rng: np.random.Generator) -> Solver:
    """Add K backward tracks to ``take``'s states, run from its last pose's states to pose 0.

    A forward track follows one branch of solutions; when every tracked branch ends (at a
    joint limit) the tracks restart on another, and the path jumps there. Tracks run backward
    from the last pose follow the branches that survive to the end, so the DP over both sets
    finds a continuous path whenever one branch spans the whole take.
    """
    back = _Take(take.position_m[::-1], take.rotation[::-1], np.zeros_like(take.states), np.zeros_like(take.ok))
    yield from _track(back, take.states[-1].copy(), bool(take.ok[-1].any()), limits, config, rng)
    take.states = np.concatenate([take.states, back.states[::-1]], axis=1)
    take.ok = np.concatenate([take.ok, back.ok[::-1]], axis=1)
    take.reseeded += back.reseeded
    take.adopted += back.adopted
    take.restarts += back.restarts
    take.repaired = True


def _sequential(take: _Take, config: IkConfig) -> Solver:
    """The thesis's chain: pose i seeded with the last good solution (first_seed at first)."""
    seed = np.asarray(config.first_seed, dtype=np.float64)
    for i in range(len(take.position_m)):
        p, R = _at(take, i, 1)
        sol = yield seed[None], p, R, config.max_iterations, True
        q, ok = sol.q, sol.ok
        take.states[i, 0], take.ok[i, 0] = q[0], ok[0]
        if ok[0]:
            take.first_solved = i if take.first_solved < 0 else take.first_solved
            seed = q[0]  # a failed answer is never a seed


def _classify(
    q_rad: np.ndarray,
    position_m: np.ndarray,
    rotation: np.ndarray,
    limits: np.ndarray,
    config: IkConfig,
    rng: np.random.Generator,
) -> Generator[Request, _Solved, np.ndarray]:
    """Reasons (F,) for F failed poses: solve again without limits from many seeds.

    No free solution -> unreachable; free solutions exist but all outside the limits ->
    joint_limits; a free solution inside the limits (the constrained solve missed it) ->
    not_converged.
    """
    f, s = len(q_rad), _CLASSIFY_SEEDS
    seeds = np.concatenate([q_rad[:, None], _random_configs(rng, limits, f * (s - 1)).reshape(f, s - 1, 7)], 1)
    p, R = np.repeat(position_m, s, axis=0), np.repeat(rotation, s, axis=0)
    free = yield seeds.reshape(-1, 7), p, R, config.max_iterations, False
    pos_res, ang_res, in_limits = free.position_residual_m, free.orientation_residual_deg, free.in_limits
    reached = ((pos_res <= config.position_tolerance_m) & (ang_res <= config.orientation_tolerance_deg)).reshape(f, s)
    inside = (reached & in_limits.reshape(f, s)).any(axis=1)
    reason = np.where(reached.any(axis=1), REASON_JOINT_LIMITS, REASON_UNREACHABLE).astype(object)
    reason[inside] = REASON_NOT_CONVERGED
    return reason


def _solve_take(take: _Take, limits: np.ndarray, config: IkConfig) -> Generator[Request, _Solved, IkResult]:
    """One take from targets to verified :class:`IkResult`, as a generator of solver requests."""
    # Every take draws from its own stream with the same seed: solved alone or in a batch of
    # takes, a take gets the same random seeds and so the same answer.
    rng = np.random.default_rng(config.seed)
    m = len(take.position_m)
    if config.mode == "tracks":
        first = np.broadcast_to(np.asarray(config.first_seed, dtype=np.float64), (config.tracks, 7)).copy()
        yield from _track(take, first, False, limits, config, rng)
        path = _dp(take.states, take.ok, limits, config.limit_margin_rad)
        if _needs_backward(take, path, config):
            yield from _backward(take, limits, config, rng)
            path = _dp(take.states, take.ok, limits, config.limit_margin_rad)
    else:
        yield from _sequential(take, config)
        path = np.zeros(m, dtype=np.int64)
    q = take.states[np.arange(m), path]
    ok, pos_res, ang_res, _ = verify(q, take.position_m, take.rotation, config)
    reason = np.full(m, REASON_OK, dtype=object)
    if (~ok).any():
        reason[~ok] = yield from _classify(q[~ok], take.position_m[~ok], take.rotation[~ok], limits, config, rng)
    return IkResult(q, ok, pos_res, ang_res, reason)


def _drive(solvers: list[Generator[Request, _Solved, IkResult]], descent: _Descent) -> list[IkResult]:
    """Run every take's solver to its end, all their pending requests in one row pool."""
    pool = descent.new_pool()
    results: list[IkResult | None] = [None] * len(solvers)

    def advance(j: int, value: _Solved | None) -> None:
        try:
            request = solvers[j].send(value)
        except StopIteration as stop:
            results[j] = stop.value
            return
        pool.add(j, *request)

    for j in range(len(solvers)):
        advance(j, None)
    while True:
        while pool.finished:
            j = min(pool.finished)
            advance(j, pool.finished.pop(j))
        if not pool.active():
            break
        pool.step()
    return results  # type: ignore[return-value]


def _solve(targets: Sequence[tuple[np.ndarray, np.ndarray]], config: IkConfig) -> tuple[list[IkResult], dict]:
    import torch

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        descent = _Descent(config)
        limits = descent.limits_rad
        k = config.tracks if config.mode == "tracks" else 1
        takes = []
        for position_m, quat_xyzw in targets:
            p, R = _targets(position_m, quat_xyzw, config)
            takes.append(_Take(p, R, np.zeros((len(p), k, 7)), np.zeros((len(p), k), dtype=bool)))
        results = _drive([_solve_take(t, limits, config) for t in takes], descent)
    finally:
        torch.set_num_threads(threads)
    stats = _stats(results, takes, config)
    stats.update(
        cpu_s=time.process_time() - t_cpu,
        wall_s=time.perf_counter() - t_wall,
        solver_iterations=descent.calls,
        torch_threads=config.torch_threads,
    )
    return results, stats


def max_joint_jump_rad(q_rad: np.ndarray) -> float:
    """Largest |change| of any joint between consecutive rows of ``q_rad`` (M, 7); 0 for M < 2."""
    return float(np.abs(np.diff(q_rad, axis=0)).max()) if len(q_rad) > 1 else 0.0


def _take_stats(result: IkResult, take: _Take, config: IkConfig) -> dict:
    m = len(result.success)
    reasons, counts = np.unique(result.reason[~result.success].astype(str), return_counts=True)
    stats: dict[str, Any] = {
        "mode": config.mode,
        "tip": config.tip,
        "poses": m,
        "solved": int(result.success.sum()),
        "success_rate": float(result.success.mean()) if m else 1.0,
        "failures": {str(r): int(c) for r, c in zip(reasons, counts, strict=True)},
        "max_position_residual_m": float(result.position_residual_m.max()) if m else 0.0,
        "max_orientation_residual_deg": float(result.orientation_residual_deg.max()) if m else 0.0,
        "max_joint_jump_rad": max_joint_jump_rad(result.q_rad),
        "first_solved": take.first_solved,
        "tracks_reseeded": take.reseeded,
        "tracks_adopted": take.adopted,
        "tracks_restarted": take.restarts,
        "backward_pass": take.repaired,
    }
    if m and not result.success[0]:
        seed = "first_seed" if config.mode == "sequential" else f"{config.first_pose_seeds} seeds"
        nxt = f"first solved pose: {take.first_solved}" if take.first_solved >= 0 else "no pose solved"
        stats["message"] = f"first pose not solved from {seed} ({result.reason[0]}); {nxt}"
    return stats


def _stats(results: list[IkResult], takes: list[_Take], config: IkConfig) -> dict:
    per_take = [_take_stats(r, t, config) for r, t in zip(results, takes, strict=True)]
    return {"takes": per_take} if len(per_take) != 1 else per_take[0]


def solve_ik(position_m: np.ndarray, quat_xyzw: np.ndarray, config: IkConfig) -> tuple[IkResult, dict]:
    """Joint configurations of Baxter's right arm for M endpoint poses.

    Parameters
    ----------
    position_m : (M, 3) target positions of the hand in the ``base`` frame, metres
    quat_xyzw : (M, 4) target hand orientations, ``base`` frame, x y z w; the tip's target is
        this rotation times ``config.tool_rotation_rpy_deg``
    config : the ``[ik]`` stage config

    Returns
    -------
    result : :class:`IkResult` for the M poses, in order
    stats : success count and rate, failures per reason, largest residuals and joint jump,
        ``message`` when the first pose failed, CPU and wall seconds
    """
    results, stats = _solve([(position_m, quat_xyzw)], config)
    return results[0], stats


def solve_ik_batch(targets: Sequence[tuple[np.ndarray, np.ndarray]], config: IkConfig) -> tuple[list[IkResult], dict]:
    """:func:`solve_ik` for several takes at once (archive reprocessing): one batch per pose index.

    Each take is solved exactly as alone would (same seeds apart from the random stream);
    ``stats["takes"]`` holds one :func:`solve_ik` stats dict per take.
    """
    results, stats = _solve(list(targets), config)
    if "takes" not in stats:
        stats = {
            "takes": [
                {k: v for k, v in stats.items() if k not in ("cpu_s", "wall_s", "solver_iterations", "torch_threads")}
            ],
            **{k: stats[k] for k in ("cpu_s", "wall_s", "solver_iterations", "torch_threads")},
        }
    return results, stats
