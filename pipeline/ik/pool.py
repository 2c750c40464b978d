"""The row pool: every take's pending IK requests descending together, one batched step at a time.

A :class:`Request` is B seeds with their targets, an iteration budget and whether steps are
projected onto the joint limits (without: a free solve, used only to tell unreachable poses
from poses blocked by the limits). Its B rows join the pool's :class:`Rows`; each row leaves
as soon as it has converged (float32 residuals within half the tolerances), stalled, or used
its budget, so a request never waits for another's slow rows: the batch mixes requests at
whatever stage each has reached. Rows retiring together are checked by the float64 FK in one
call (:func:`~demoreel.pipeline.ik.targets.verify`); a finished request's :class:`Solved`
lands in ``Pool.finished``.

The step is damped least squares on the fused kernel's geometric Jacobian, in float32, with
a null-space drift away from the joint limits. torch is imported when a :class:`Descent` is
built, not with this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.ik.kernel import ArmKernel, torch_chain
from demoreel.pipeline.ik.targets import verify
from demoreel.pipeline.robot import kinematics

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


@dataclass(frozen=True)
class Request:
    """B rows to solve: seeds (B, 7) rad, target positions (B, 3) m and rotations (B, 3, 3) in
    ``base``, an iteration budget, and whether each step is projected onto the joint limits."""

    seeds_rad: np.ndarray
    target_position_m: np.ndarray
    target_rotation: np.ndarray
    iterations: int
    clamp: bool = True

    def __len__(self) -> int:
        return len(self.seeds_rad)


@dataclass(frozen=True)
class Solved:
    """A finished request: solutions (B, 7) and their float64 check (see ``verify``)."""

    q: np.ndarray
    ok: np.ndarray
    position_residual_m: np.ndarray
    orientation_residual_deg: np.ndarray
    in_limits: np.ndarray


@dataclass
class Rows:
    """The pool's live rows as parallel arrays: torch (float32) for the descent, numpy
    (float64) for the check. R rows; ``req`` and ``pos`` say which request and which of its
    rows each one is."""

    q: Any  # (R, 7) float32 rad
    p_goal: Any  # (R, 3) float32 m
    R_goal: Any  # (R, 3, 3) float32
    budget: Any  # (R,) int32 iterations left
    stalled: Any  # (R,) int32 steps that did not shrink the error enough
    prev: Any  # (R,) float32 weighted error of the previous step
    clamp: Any  # (R,) bool, projected onto the limits
    req: np.ndarray  # (R,) int64 request id
    pos: np.ndarray  # (R,) int64 row within the request
    p64: np.ndarray  # (R, 3) float64 target position
    R64: np.ndarray  # (R, 3, 3) float64 target rotation
    clamp64: np.ndarray  # (R,) bool

    def __len__(self) -> int:
        return len(self.req)

    @classmethod
    def of_requests(cls, torch: Any, requests: list[tuple[int, Request]]) -> Rows:
        """The rows of ``(request id, request)`` pairs, in order: one array op per field."""
        sizes = [len(r) for _, r in requests]
        q0 = np.concatenate([np.asarray(r.seeds_rad, np.float64) for _, r in requests])
        p = np.concatenate([np.asarray(r.target_position_m, np.float64) for _, r in requests])
        R = np.concatenate([np.asarray(r.target_rotation, np.float64) for _, r in requests])
        clamp = np.repeat([r.clamp for _, r in requests], sizes)
        n = len(q0)
        return cls(
            q=torch.from_numpy(q0.astype(np.float32)),
            p_goal=torch.from_numpy(p.astype(np.float32)),
            R_goal=torch.from_numpy(R.astype(np.float32)),
            budget=torch.from_numpy(np.repeat([r.iterations for _, r in requests], sizes).astype(np.int32)),
            stalled=torch.zeros(n, dtype=torch.int32),
            prev=torch.full((n,), float("inf")),
            clamp=torch.from_numpy(clamp),
            req=np.repeat([j for j, _ in requests], sizes).astype(np.int64),
            pos=np.concatenate([np.arange(s) for s in sizes]),
            p64=p,
            R64=R,
            clamp64=clamp,
        )

    @classmethod
    def empty(cls, torch: Any) -> Rows:
        return cls(
            q=torch.zeros(0, 7),
            p_goal=torch.zeros(0, 3),
            R_goal=torch.zeros(0, 3, 3),
            budget=torch.zeros(0, dtype=torch.int32),
            stalled=torch.zeros(0, dtype=torch.int32),
            prev=torch.zeros(0),
            clamp=torch.zeros(0, dtype=torch.bool),
            req=np.zeros(0, dtype=np.int64),
            pos=np.zeros(0, dtype=np.int64),
            p64=np.zeros((0, 3)),
            R64=np.zeros((0, 3, 3)),
            clamp64=np.zeros(0, dtype=bool),
        )

    @staticmethod
    def concatenate(torch: Any, parts: list[Rows]) -> Rows:
        """The rows of ``parts`` one after another."""
        cat = {"q", "p_goal", "R_goal", "budget", "stalled", "prev", "clamp"}
        return Rows(
            **{
                name: (torch.cat if name in cat else np.concatenate)([getattr(p, name) for p in parts])
                for name in Rows.__dataclass_fields__
            }
        )

    def select(self, keep: Any, keep_np: np.ndarray) -> Rows:
        """The rows where ``keep`` (torch bool, (R,)) is true; ``keep_np`` is the same mask in numpy."""
        return Rows(
            q=self.q[keep],
            p_goal=self.p_goal[keep],
            R_goal=self.R_goal[keep],
            budget=self.budget[keep],
            stalled=self.stalled[keep],
            prev=self.prev[keep],
            clamp=self.clamp[keep],
            req=self.req[keep_np],
            pos=self.pos[keep_np],
            p64=self.p64[keep_np],
            R64=self.R64[keep_np],
            clamp64=self.clamp64[keep_np],
        )


class Descent:
    """Batched damped least squares, float32, on the fused kernel's geometric Jacobian."""

    def __init__(self, config: IkConfig) -> None:
        import torch

        self.torch = torch
        self.kernel = ArmKernel(torch_chain(config.tip))
        limits = kinematics.baxter_right_arm(config.tip).limits_rad
        self.lo = torch.tensor(limits[:, 0], dtype=torch.float32)
        self.hi = torch.tensor(limits[:, 1], dtype=torch.float32)
        self.limits_rad = limits
        self.pos_tol = config.position_tolerance_m * _SOLVE_MARGIN
        self.ang_tol = np.radians(config.orientation_tolerance_deg) * _SOLVE_MARGIN
        self.config = config
        self.calls = 0

    def new_pool(self) -> Pool:
        return Pool(self, self.config)


class Pool:
    """Rows of many requests descending together, one batched iteration per :meth:`step`."""

    BUFFER_ROWS = 1 << 14  # initial rows of the result buffers; they grow when live rows need it

    def __init__(self, solver: Descent, config: IkConfig) -> None:
        torch = solver.torch
        self.s, self.torch, self.config = solver, torch, config
        self.rows = Rows.empty(torch)
        self.pending: list[tuple[int, Request]] = []
        # Checked rows land in flat buffers, request r owning rows [base[r], base[r] + size[r]),
        # so retiring rows of many requests is one scatter per array, not a loop over requests.
        self.out: dict[int, tuple[int, int]] = {}  # request -> (base, size), while unfinished
        self.base = np.zeros(0, dtype=np.int64)  # per request id
        self.left = np.zeros(0, dtype=np.int64)  # rows not yet retired, per request id
        self.top = 0
        self.buf = self._buffers(self.BUFFER_ROWS)
        self.finished: dict[int, Solved] = {}
        self.eye = torch.eye(6) * _DAMPING_SQ
        self.w = torch.tensor([1.0, 1.0, 1.0, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M])
        self.mid, self.span = (solver.lo + solver.hi) / 2, solver.hi - solver.lo

    def add(self, req: int, request: Request) -> None:
        """Queue ``request`` under the id ``req``; its rows join the batch at the next step."""
        b = len(request)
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
            self.pending.append((req, request))

    def active(self) -> int:
        return len(self.rows) + sum(len(r) for _, r in self.pending)

    @staticmethod
    def _buffers(n: int) -> tuple[np.ndarray, ...]:
        """Result buffers in :class:`Solved`'s field order."""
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
        self.finished[req] = Solved(*(a[base : base + size].copy() for a in self.buf))

    def _retire(self, gone: np.ndarray, q_done: np.ndarray) -> None:
        rows, lim = self.rows, self.s.limits_rad
        # float32 rounding of a limit can sit 1e-7 rad outside it; snap back (no pose effect).
        q_done = np.where(rows.clamp64[gone, None], np.clip(q_done, lim[:, 0], lim[:, 1]), q_done)
        checks = verify(q_done, rows.p64[gone], rows.R64[gone], self.config)
        reqs = rows.req[gone]
        at = self.base[reqs] + rows.pos[gone]
        for buf, values in zip(self.buf, (q_done, *checks), strict=True):
            buf[at] = values
        done, count = np.unique(reqs, return_counts=True)
        self.left[done] -= count
        for r in done[self.left[done] == 0]:
            self._finish(int(r))

    def step(self) -> None:
        """One damped least-squares iteration of every active row; retire the rows that are done."""
        torch, s = self.torch, self.s
        if self.pending:
            self.rows = Rows.concatenate(torch, [self.rows, Rows.of_requests(torch, self.pending)])
            self.pending = []
        s.calls += 1
        rows = self.rows
        q = rows.q
        J, p, R = s.kernel(q)
        e_pos = rows.p_goal - p
        # sin(angle) * axis of the rotation from R to R_goal (Siciliano's orientation error).
        e_rot = 0.5 * torch.linalg.cross(R, rows.R_goal, dim=1).sum(dim=2)
        done = (e_pos.norm(dim=1) <= s.pos_tol) & (e_rot.norm(dim=1) <= np.sin(s.ang_tol))
        done &= (R * rows.R_goal).sum(dim=(1, 2)) > 1.0  # trace > 1: the small angle, not pi - angle
        e = torch.cat([e_pos, e_rot], dim=1) * self.w
        err = e.norm(dim=1)
        # A row whose error stops shrinking is stuck (pinned at a limit, or the pose is out of
        # reach): give it up after a few such steps instead of spending its whole budget.
        rows.stalled += (err > _STALL_RATIO * rows.prev).to(torch.int32)
        rows.prev = err
        retire = done | (rows.stalled >= _STALL_STEPS) | (rows.budget <= 0)
        if bool(retire.any()):
            gone = retire.numpy()
            self._retire(gone, q[retire].numpy().astype(np.float64))
            keep = ~retire
            rows = self.rows = rows.select(keep, ~gone)
            q, J, e = q[keep], J[keep], e[keep]
        if len(q) == 0:
            return
        clamp = rows.clamp[:, None]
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
        rows.q = torch.where(clamp, torch.minimum(torch.maximum(q, lo), hi), q)
        rows.budget -= 1
