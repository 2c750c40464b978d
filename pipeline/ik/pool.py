"""The row pool: every take's pending IK requests descending together, one batched step at a time.

A :class:`Request` is B seeds with their targets, an iteration budget and whether steps are
projected onto the joint limits (without: a free solve, used only to tell unreachable poses
from poses blocked by the limits). Its B rows join the pool's :class:`Rows`; each row leaves
as soon as it has converged (float32 residuals within half the tolerances), stalled, or used
its budget, so a request never waits for another's slow rows: the batch mixes requests at
whatever stage each has reached. Rows retiring together are checked by the float64 FK in one
call (:func:`~demoreel.pipeline.ik.targets.verify`); a finished request's :class:`Solved`
lands in ``Pool.finished``.

A *chain* request is the thesis's seeded chain over M targets: one row that, each time it
retires, takes the next target, seeded with its last verified solution (the first seed until
there is one). It gets the answers M requests of one row each, sent one after another, would
get, without a round trip through its take's solver per target.

The step is damped least squares on the fused kernel's geometric Jacobian, in float32, with
a null-space drift away from the joint limits. The live rows are laid out rows last (a
joint's values for every row side by side), so each op of a step is one loop over all rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.ik.kernel import ArmKernel
from demoreel.pipeline.ik.targets import verify
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.robot.kinematics import cross3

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
    chain: bool = False  # seeds_rad (1, 7) starts a chain through all the targets (M, 3), (M, 3, 3)

    def __len__(self) -> int:
        """The solutions the request gets: one per target."""
        return len(self.target_position_m)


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
    """The pool's live rows as parallel arrays, rows last: float32 for the descent, float64 for
    the check. R rows; ``req`` and ``pos`` say which request and which of its rows each one is."""

    q: np.ndarray  # (7, R) float32 rad
    p_goal: np.ndarray  # (3, R) float32 m
    R_goal: np.ndarray  # (3, 3, R) float32
    budget: np.ndarray  # (R,) int32 iterations left
    stalled: np.ndarray  # (R,) int32 steps that did not shrink the error enough
    prev: np.ndarray  # (R,) float32 weighted error of the previous step
    clamp: np.ndarray  # (R,) bool, projected onto the limits
    req: np.ndarray  # (R,) int64 request id
    pos: np.ndarray  # (R,) int64 row within the request (a chain's: its current target)
    p64: np.ndarray  # (R, 3) float64 target position
    R64: np.ndarray  # (R, 3, 3) float64 target rotation
    chain: np.ndarray  # (R,) bool, the row of a chain request
    seed64: np.ndarray  # (R, 7) float64, a chain row's last verified solution (its first seed before one)

    # the arrays whose last axis is the row axis; the others are indexed by row first
    ROWS_LAST = ("q", "p_goal", "R_goal")

    def __len__(self) -> int:
        return len(self.req)

    @classmethod
    def of_requests(cls, requests: list[tuple[int, Request]]) -> Rows:
        """The rows of ``(request id, request)`` pairs, in order: one array op per field (a
        chain request is one row, at its first target)."""
        sizes = [len(r.seeds_rad) for _, r in requests]
        q0 = np.concatenate([np.asarray(r.seeds_rad, np.float64) for _, r in requests])
        p = np.concatenate([np.asarray(r.target_position_m[: len(r.seeds_rad)], np.float64) for _, r in requests])
        R = np.concatenate([np.asarray(r.target_rotation[: len(r.seeds_rad)], np.float64) for _, r in requests])
        n = len(q0)
        return cls(
            q=np.ascontiguousarray(q0.T, np.float32),
            p_goal=np.ascontiguousarray(p.T, np.float32),
            R_goal=np.ascontiguousarray(R.transpose(1, 2, 0), np.float32),
            budget=np.repeat([r.iterations for _, r in requests], sizes).astype(np.int32),
            stalled=np.zeros(n, np.int32),
            prev=np.full(n, np.inf, np.float32),
            clamp=np.repeat([r.clamp for _, r in requests], sizes).astype(bool),
            req=np.repeat([j for j, _ in requests], sizes).astype(np.int64),
            pos=np.concatenate([np.arange(s) for s in sizes]),
            p64=p,
            R64=R,
            chain=np.repeat([r.chain for _, r in requests], sizes).astype(bool),
            seed64=q0,
        )

    @classmethod
    def empty(cls) -> Rows:
        return cls(
            q=np.zeros((7, 0), np.float32),
            p_goal=np.zeros((3, 0), np.float32),
            R_goal=np.zeros((3, 3, 0), np.float32),
            budget=np.zeros(0, np.int32),
            stalled=np.zeros(0, np.int32),
            prev=np.zeros(0, np.float32),
            clamp=np.zeros(0, bool),
            req=np.zeros(0, np.int64),
            pos=np.zeros(0, np.int64),
            p64=np.zeros((0, 3)),
            R64=np.zeros((0, 3, 3)),
            chain=np.zeros(0, bool),
            seed64=np.zeros((0, 7)),
        )

    @staticmethod
    def concatenate(parts: list[Rows]) -> Rows:
        """The rows of ``parts`` one after another."""
        return Rows(
            **{
                name: np.concatenate([getattr(p, name) for p in parts], axis=-1 if name in Rows.ROWS_LAST else 0)
                for name in Rows.__dataclass_fields__
            }
        )

    def select(self, keep: np.ndarray) -> Rows:
        """The rows where ``keep`` (R,) is true."""
        return Rows(
            **{
                name: getattr(self, name)[..., keep] if name in Rows.ROWS_LAST else getattr(self, name)[keep]
                for name in Rows.__dataclass_fields__
            }
        )


class Descent:
    """Batched damped least squares, float32, on the fused kernel's geometric Jacobian."""

    def __init__(self, config: IkConfig) -> None:
        chain = kinematics.baxter_right_arm(config.tip)
        self.kernel = ArmKernel(chain, np.float32)
        limits = chain.limits_rad
        self.lo = limits[:, 0, None].astype(np.float32)  # (7, 1): against rows (7, R)
        self.hi = limits[:, 1, None].astype(np.float32)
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
        self.s, self.config = solver, config
        self.rows = Rows.empty()
        self.pending: list[tuple[int, Request]] = []
        # Checked rows land in flat buffers, request r owning rows [base[r], base[r] + size[r]),
        # so retiring rows of many requests is one scatter per array, not a loop over requests.
        self.out: dict[int, tuple[int, int]] = {}  # request -> (base, size), while unfinished
        self.base = np.zeros(0, dtype=np.int64)  # per request id
        self.left = np.zeros(0, dtype=np.int64)  # rows not yet retired, per request id
        self.top = 0
        self.buf = self._buffers(self.BUFFER_ROWS)
        self.finished: dict[int, Solved] = {}
        self.chains: dict[int, Request] = {}  # the chain requests in flight, by id
        self.damping = np.float32(_DAMPING_SQ) * np.eye(6, dtype=np.float32)
        self.w = np.array([1.0, 1.0, 1.0, *[_ORIENTATION_WEIGHT_M] * 3], np.float32)[:, None]  # (6, 1)
        self.mid, self.span = (solver.lo + solver.hi) / 2, solver.hi - solver.lo
        self.sin_ang_tol = np.float32(np.sin(solver.ang_tol))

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
            return
        if request.chain:
            if len(request.seeds_rad) != 1:
                raise ValueError("a chain request starts from one seed")
            self.chains[req] = request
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
        self.chains.pop(req, None)
        self.finished[req] = Solved(*(a[base : base + size].copy() for a in self.buf))

    def _retire(self, gone: np.ndarray, q_done: np.ndarray) -> Rows | None:
        """Check the rows where ``gone`` with their solutions ``q_done`` (G, 7) and file the
        results; returns the chain rows among them that go on, at their next target (or None)."""
        rows, lim = self.rows, self.s.limits_rad
        # float32 rounding of a limit can sit 1e-7 rad outside it; snap back (no pose effect).
        q_done = np.where(rows.clamp[gone, None], np.clip(q_done, lim[:, 0], lim[:, 1]), q_done)
        checks = verify(q_done, rows.p64[gone], rows.R64[gone], self.config)
        reqs = rows.req[gone]
        at = self.base[reqs] + rows.pos[gone]
        for buf, values in zip(self.buf, (q_done, *checks), strict=True):
            buf[at] = values
        done, count = np.unique(reqs, return_counts=True)
        self.left[done] -= count
        for r in done[self.left[done] == 0]:
            self._finish(int(r))
        on = rows.chain[gone] & (self.left[reqs] > 0)
        if not on.any():
            return None
        # A failed answer is never a seed: the chain goes on from its last verified solution.
        idx = np.flatnonzero(gone)[on]
        seed = np.where(checks[0][on, None], q_done[on], rows.seed64[idx])
        pos = rows.pos[idx] + 1
        requests = [self.chains[int(r)] for r in rows.req[idx]]
        p = np.stack([r.target_position_m[i] for r, i in zip(requests, pos, strict=True)]).astype(np.float64)
        R = np.stack([r.target_rotation[i] for r, i in zip(requests, pos, strict=True)]).astype(np.float64)
        n = len(idx)
        return Rows(
            q=np.ascontiguousarray(seed.T, np.float32),
            p_goal=np.ascontiguousarray(p.T, np.float32),
            R_goal=np.ascontiguousarray(R.transpose(1, 2, 0), np.float32),
            budget=np.array([r.iterations for r in requests], np.int32),
            stalled=np.zeros(n, np.int32),
            prev=np.full(n, np.inf, np.float32),
            clamp=rows.clamp[idx],
            req=rows.req[idx],
            pos=pos,
            p64=p,
            R64=R,
            chain=np.ones(n, bool),
            seed64=seed,
        )

    def step(self) -> None:
        """One damped least-squares iteration of every active row; retire the rows that are done."""
        s = self.s
        if self.pending:
            self.rows = Rows.concatenate([self.rows, Rows.of_requests(self.pending)])
            self.pending = []
        s.calls += 1
        rows = self.rows
        q = rows.q
        J, p, R = s.kernel(q)  # (6, 7, R), (3, R), (3, 3, R)
        e_pos = rows.p_goal - p
        # sin(angle) * axis of the rotation from R to R_goal (Siciliano's orientation error).
        e_rot = 0.5 * cross3(R, rows.R_goal).sum(axis=1)
        done = (np.sqrt((e_pos * e_pos).sum(axis=0)) <= s.pos_tol) & (
            np.sqrt((e_rot * e_rot).sum(axis=0)) <= self.sin_ang_tol
        )
        done &= (R * rows.R_goal).sum(axis=(0, 1)) > 1.0  # trace > 1: the small angle, not pi - angle
        e = np.concatenate([e_pos, e_rot]) * self.w  # (6, R)
        err = np.sqrt((e * e).sum(axis=0))
        # A row whose error stops shrinking is stuck (pinned at a limit, or the pose is out of
        # reach): give it up after a few such steps instead of spending its whole budget.
        rows.stalled += err > _STALL_RATIO * rows.prev
        rows.prev = err
        retire = done | (rows.stalled >= _STALL_STEPS) | (rows.budget <= 0)
        onward = None
        if retire.any():
            # chain rows going on start at their next target in the next step, as a request
            # sent now would
            onward = self._retire(retire, q[:, retire].T.astype(np.float64))
            keep = ~retire
            rows = self.rows = rows.select(keep)
            q, J, e = rows.q, J[..., keep], e[:, keep]
        if not len(rows):
            if onward is not None:
                self.rows = onward
            return
        clamp = rows.clamp
        lo, hi, mid = s.lo, s.hi, self.mid
        Jw = J * self.w[:, :, None]
        # A joint pinned at a limit is taken out of the step, so the other joints make up for
        # it instead of the projection undoing their work.
        pinned = clamp & (((q <= lo + 1e-6) & (mid > q)) | ((q >= hi - 1e-6) & (mid < q)))  # (7, R)
        Jw *= ~pinned
        # Redundancy (7 joints, 6 constraints): drift in the null space away from the limits,
        # where a seeded chain would otherwise get stuck, and gently towards mid-range.
        zone = np.maximum(_LIMIT_ZONE_RAD - (q - lo), 0) - np.maximum(_LIMIT_ZONE_RAD - (hi - q), 0)
        grad = (
            zone * np.float32(_LIMIT_GAIN / _LIMIT_ZONE_RAD)
            - (q - mid) / (self.span * self.span) * np.float32(_MID_GAIN)
        ) * clamp
        # dq = J+ e + (I - J+ J) grad with J+ = J^T (J J^T + damping)^-1: one 6x6 solve per row
        # for both terms.
        JJt = (Jw[:, None] * Jw[None]).sum(axis=2).transpose(2, 0, 1) + self.damping  # (R, 6, 6)
        rhs = e - (Jw * grad).sum(axis=1)  # (6, R)
        x = np.linalg.solve(JJt, rhs.T[:, :, None])[:, :, 0].T  # (6, R)
        dq = grad + (Jw * x[:, None]).sum(axis=0)  # (7, R)
        scale = np.minimum(np.float32(_MAX_STEP_RAD) / np.maximum(np.abs(dq).max(axis=0), np.float32(1e-12)), 1)
        q = q + dq * scale
        rows.q = np.where(clamp, np.minimum(np.maximum(q, lo), hi), q)
        rows.budget -= 1
        if onward is not None:
            self.rows = Rows.concatenate([rows, onward])
