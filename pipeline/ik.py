"""Stage 7: Baxter right-arm inverse kinematics for the cleaned endpoint poses.

Two modes (``IkConfig.mode``):

``sequential``
    The thesis's: pose i is seeded with the solution of pose i-1, pose 0 with ``first_seed``.
    A failed solve is never used as a seed: the chain goes on from its last good solution (or
    ``first_seed`` again), and a failed first solve is reported in the stats.
``tracks`` (default)
    K seeded tracks solved together in one batch, each started from a different solution of
    the first solvable pose; a track that fails is re-seeded near its last state. Dynamic
    programming over all track states then picks, per pose, the state that minimises the
    summed joint motion plus a penalty for coming closer than ``limit_margin_rad`` to a limit.

Solving is damped least squares in float32 on pytorch-kinematics' Jacobian, every step
projected onto the joint limits. Every reported solution is then verified by the independent
float64 forward kinematics of :mod:`pipeline.kinematics`: success means position and orientation
residuals within tolerance and every joint within its limits. Failures are reported per pose
with a reason (``unreachable``, ``joint_limits``, ``not_converged``), never dropped.

torch and pytorch-kinematics are imported inside the solver only, so light commands that
import this module's package do not pay for them.
"""

from __future__ import annotations

import contextlib
import functools
import io
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline import kinematics
from pipeline.config import IkConfig

REASON_OK = "ok"
REASON_UNREACHABLE = "unreachable"
REASON_JOINT_LIMITS = "joint_limits"
REASON_NOT_CONVERGED = "not_converged"

# Orientation error weight in the least-squares step (m per rad): a 1 degree error then weighs
# like 1.7 mm, so neither tolerance dominates the step.
_ORIENTATION_WEIGHT_M = 0.1
_DAMPING_SQ = 1e-4
_MAX_STEP_RAD = 0.5
_LIMIT_GAIN = 0.2
_LIMIT_ZONE_RAD = 0.3
_MID_GAIN = 0.2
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


def verify(q_rad: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray,
           config: IkConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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

    from pipeline import baxter

    # urdf_parser_py complains on stderr about gripper tags it does not know; they do not matter here.
    with contextlib.redirect_stderr(io.StringIO()):
        return pk.build_serial_chain_from_urdf(baxter.urdf_text(), tip, baxter.BASE_LINK)


class _Descent:
    """Batched damped least squares, float32, on pytorch-kinematics' geometric Jacobian."""

    def __init__(self, config: IkConfig) -> None:
        import torch

        self.torch = torch
        self.chain = _torch_chain(config.tip)
        limits = kinematics.baxter_right_arm(config.tip).limits_rad
        self.lo = torch.tensor(limits[:, 0], dtype=torch.float32)
        self.hi = torch.tensor(limits[:, 1], dtype=torch.float32)
        self.limits_rad = limits
        self.pos_tol = config.position_tolerance_m * _SOLVE_MARGIN
        self.ang_tol = np.radians(config.orientation_tolerance_deg) * _SOLVE_MARGIN
        self.calls = 0

    def run(self, q0_rad: np.ndarray, target_position_m: np.ndarray, target_rotation: np.ndarray,
            iterations: int, clamp: bool = True) -> np.ndarray:
        """Descend from ``q0_rad`` (B, 7) towards targets (B, 3), (B, 3, 3); returns q (B, 7) float64.

        With ``clamp`` every step is projected onto the joint limits; without it the solve is
        free (used only to tell unreachable poses from poses blocked by the limits).
        """
        torch = self.torch
        q = torch.tensor(q0_rad, dtype=torch.float32)
        p_goal = torch.tensor(target_position_m, dtype=torch.float32)
        R_goal = torch.tensor(target_rotation, dtype=torch.float32)
        eye = torch.eye(6) * _DAMPING_SQ
        w = torch.tensor([1.0, 1.0, 1.0, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M, _ORIENTATION_WEIGHT_M])
        active = torch.arange(len(q))
        prev = torch.full((len(q),), float("inf"))
        stalled = torch.zeros(len(q), dtype=torch.int32)
        mid, span = (self.lo + self.hi) / 2, self.hi - self.lo
        for _ in range(iterations):
            if len(active) == 0:
                break
            self.calls += 1
            qa = q[active]
            J, T = self.chain.jacobian_tensor(qa, ret_eef_pose=True)
            R = T[:, :3, :3]
            e_pos = p_goal[active] - T[:, :3, 3]
            # sin(angle) * axis of the rotation from R to R_goal (Siciliano's orientation error).
            e_rot = 0.5 * torch.linalg.cross(R, R_goal[active], dim=1).sum(dim=2)
            done = (e_pos.norm(dim=1) <= self.pos_tol) & (e_rot.norm(dim=1) <= np.sin(self.ang_tol))
            done &= (R * R_goal[active]).sum(dim=(1, 2)) > 1.0  # trace > 1: the small angle, not pi - angle
            e = torch.cat([e_pos, e_rot], dim=1) * w
            err = e.norm(dim=1)
            # A row whose error stops shrinking is stuck (pinned at a limit, or the pose is out
            # of reach): give it up after a few such steps instead of holding the batch.
            stalled[active] += (err > _STALL_RATIO * prev[active]).to(stalled.dtype)
            prev[active] = err
            keep = ~done & (stalled[active] < _STALL_STEPS)
            active, qa, J, e = active[keep], qa[keep], J[keep], e[keep]
            if len(active) == 0:
                break
            Jw = J * w[None, :, None]
            if clamp:
                # A joint pinned at a limit and pushed outward is taken out of the step, so the
                # other joints make up for it instead of the projection undoing their work.
                pinned = ((qa <= self.lo + 1e-6) & (mid > qa)) | ((qa >= self.hi - 1e-6) & (mid < qa))
                Jw = Jw * (~pinned)[:, None, :]
            Jt = Jw.transpose(1, 2)
            A = Jw @ Jt + eye
            dq = (Jt @ torch.linalg.solve(A, e.unsqueeze(2))).squeeze(2)
            if clamp:
                # Redundancy (7 joints, 6 constraints): drift towards mid-range in the null space,
                # away from the limits where a seeded chain would otherwise get stuck.
                zone = torch.clamp(_LIMIT_ZONE_RAD - (qa - self.lo), min=0) - torch.clamp(_LIMIT_ZONE_RAD - (self.hi - qa), min=0)
                grad = zone / _LIMIT_ZONE_RAD * _LIMIT_GAIN - (qa - mid) / (span * span) * _MID_GAIN
                dq = dq + grad - (Jt @ torch.linalg.solve(A, (Jw @ grad.unsqueeze(2)))).squeeze(2)
            scale = (_MAX_STEP_RAD / dq.abs().amax(dim=1).clamp_min(1e-12)).clamp(max=1.0)
            qa = qa + dq * scale[:, None]
            if clamp:
                qa = torch.minimum(torch.maximum(qa, self.lo), self.hi)
            q[active] = qa
        q64 = q.numpy().astype(np.float64)
        # float32 rounding of a limit can sit 1e-7 rad outside it; snap back (no pose effect).
        return np.clip(q64, self.limits_rad[:, 0], self.limits_rad[:, 1]) if clamp else q64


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
    for i in range(1, m):
        step = np.abs(states[i][None, :, :] - states[i - 1][:, None, :]).sum(axis=2)  # (K_prev, K)
        total = cost[:, None] + step
        back[i] = np.argmin(total, axis=0)
        cost = total[back[i], np.arange(k)] + node[i]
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
    repaired: bool = False  # backward tracks were added (see _repair)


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


def _multistart(takes: list[_Take], js: list[int], i: int, last: np.ndarray, solver: _Descent,
                config: IkConfig, rng: np.random.Generator) -> None:
    """(Re)start the K tracks of takes ``js`` at pose i from their last states plus random seeds.

    Used for the first solvable pose and whenever every track of a take is lost. The tracks
    start from distinct solutions, the first one nearest to a last state.
    """
    k, n = config.tracks, config.first_pose_seeds
    seeds = np.concatenate([np.vstack([last[j], _random_configs(rng, solver.limits_rad, n)]) for j in js])
    p = np.repeat(np.stack([takes[j].position_m[i] for j in js]), k + n, axis=0)
    R = np.repeat(np.stack([takes[j].rotation[i] for j in js]), k + n, axis=0)
    q = solver.run(seeds, p, R, config.max_iterations)
    ok, pos_res = verify(q, p, R, config)[:2]
    for slot, j in enumerate(js):
        rows = slice(slot * (k + n), (slot + 1) * (k + n))
        qs, oks = q[rows], ok[rows]
        if oks.any():
            near = np.abs(qs[:, None, :] - last[j][None]).sum(axis=2).min(axis=1)
            picks = _diverse(qs, oks, qs[np.argmin(np.where(oks, near, np.inf))], k)
            takes[j].states[i], takes[j].ok[i] = picks, True
            takes[j].first_solved = i if takes[j].first_solved < 0 else takes[j].first_solved
            last[j] = picks
        else:
            # Not solvable here: the closest attempts become (failed) states; retry next pose.
            order = np.argsort(pos_res[rows])
            takes[j].states[i], takes[j].ok[i] = qs[order[np.arange(k) % len(qs)]], False


def _solve_tracks(takes: list[_Take], solver: _Descent, config: IkConfig, rng: np.random.Generator,
                  last: np.ndarray | None = None) -> None:
    """Fill every take's (M, K, 7) track states, all takes' tracks in one batch per pose.

    ``last`` (T, K, 7): the tracks' starting states (default ``first_seed``); a take whose
    ``first_solved`` is already >= 0 tracks from them at once, without a multi-start.
    """
    k, limits = config.tracks, solver.limits_rad
    if last is None:
        last = np.broadcast_to(np.asarray(config.first_seed, dtype=np.float64), (len(takes), k, 7)).copy()
    for i in range(max((len(t.position_m) for t in takes), default=0)):
        live = [j for j, t in enumerate(takes) if i < len(t.position_m)]
        tracking = [j for j in live if takes[j].first_solved >= 0]
        restart = [j for j in live if takes[j].first_solved < 0]
        if tracking:
            seeds = np.concatenate([last[j] for j in tracking])
            owners = np.repeat(tracking, k)
            p = np.stack([takes[j].position_m[i] for j in owners])
            R = np.stack([takes[j].rotation[i] for j in owners])
            q = solver.run(seeds, p, R, config.track_iterations)
            ok = verify(q, p, R, config)[0]
            failed = np.flatnonzero(~ok)
            if len(failed) and config.retries:
                # Re-seed failed tracks near their last good state, all retries in one batch.
                r = config.retries
                base = np.repeat(seeds[failed], r, axis=0)
                retry = np.clip(base + rng.normal(scale=config.reseed_noise_rad, size=base.shape),
                                limits[:, 0], limits[:, 1])
                rp, rR = np.repeat(p[failed], r, axis=0), np.repeat(R[failed], r, axis=0)
                rq = solver.run(retry, rp, rR, config.track_iterations)
                rok = verify(rq, rp, rR, config)[0]
                # Of each track's successful retries keep the one nearest its last state.
                d = np.abs(rq - base).sum(axis=1) + np.where(rok, 0.0, np.inf)
                pick = np.arange(len(failed)) * r + d.reshape(-1, r).argmin(axis=1)
                found = np.isfinite(d[pick])
                q[failed[found]], ok[failed[found]] = rq[pick[found]], True
                for j, c in zip(*np.unique(owners[failed[found]], return_counts=True)):
                    takes[j].reseeded += int(c)
            for slot, j in enumerate(tracking):
                qt, okt = q[slot * k:(slot + 1) * k], ok[slot * k:(slot + 1) * k]
                if not okt.any():
                    restart.append(j)
                    continue
                if not okt.all():
                    # A track lost even after re-seeding (its branch ended at a limit) takes
                    # over the nearest surviving track's state, so K tracks stay alive.
                    alive, lost = np.flatnonzero(okt), np.flatnonzero(~okt)
                    d = np.abs(last[j][lost][:, None, :] - qt[alive][None, :, :]).sum(axis=2)
                    qt[lost], okt[lost] = qt[alive[d.argmin(axis=1)]], True
                    takes[j].adopted += len(lost)
                takes[j].states[i], takes[j].ok[i] = qt, okt
                last[j] = qt
        if restart:
            takes_restarted = [j for j in restart if takes[j].first_solved >= 0]
            for j in takes_restarted:
                takes[j].restarts += 1
            _multistart(takes, restart, i, last, solver, config, rng)


def _repair(takes: list[_Take], paths: list[np.ndarray], solver: _Descent, config: IkConfig,
            rng: np.random.Generator) -> None:
    """Backward tracks for takes whose best forward path jumps or fails somewhere.

    A forward track follows one branch of solutions; when every tracked branch ends (at a
    joint limit) the tracks restart on another, and the path jumps there. Tracks run backward
    from the last pose's states follow the branches that survive to the end, so the DP over
    both sets finds a continuous path whenever one branch spans the whole take.
    """
    need = [j for j, (t, path) in enumerate(zip(takes, paths)) if len(path) > 1 and (
        max_joint_jump_rad(t.states[np.arange(len(path)), path]) > config.repair_jump_rad
        or not t.ok.any(axis=1).all())]
    if not need:
        return
    back = []
    for j in need:
        t = takes[j]
        m, k = t.ok.shape
        back.append(_Take(t.position_m[::-1], t.rotation[::-1], np.zeros_like(t.states), np.zeros_like(t.ok),
                          first_solved=0 if t.ok[-1].any() else -1))
    _solve_tracks(back, solver, config, rng, last=np.stack([takes[j].states[-1] for j in need]))
    for j, b in zip(need, back):
        t = takes[j]
        t.states = np.concatenate([t.states, b.states[::-1]], axis=1)
        t.ok = np.concatenate([t.ok, b.ok[::-1]], axis=1)
        t.reseeded += b.reseeded
        t.adopted += b.adopted
        t.restarts += b.restarts
        t.repaired = True


def _solve_sequential(takes: list[_Take], solver: _Descent, config: IkConfig) -> None:
    """The thesis's chain, one per take, all takes in one batch per pose; states have K = 1."""
    first_seed = np.asarray(config.first_seed, dtype=np.float64)
    seed = np.broadcast_to(first_seed, (len(takes), 7)).copy()
    for i in range(max((len(t.position_m) for t in takes), default=0)):
        live = np.array([j for j, t in enumerate(takes) if i < len(t.position_m)])
        p = np.stack([takes[j].position_m[i] for j in live])
        R = np.stack([takes[j].rotation[i] for j in live])
        q = solver.run(seed[live], p, R, config.max_iterations)
        ok = verify(q, p, R, config)[0]
        for slot, j in enumerate(live):
            takes[j].states[i, 0], takes[j].ok[i, 0] = q[slot], ok[slot]
            if ok[slot]:
                takes[j].first_solved = i if takes[j].first_solved < 0 else takes[j].first_solved
                seed[j] = q[slot]  # a failed answer is never a seed


def _classify(q_rad: np.ndarray, position_m: np.ndarray, rotation: np.ndarray, in_limits_ok: np.ndarray,
              solver: _Descent, config: IkConfig, rng: np.random.Generator) -> np.ndarray:
    """Reasons (F,) for F failed poses: solve again without limits from many seeds.

    No free solution -> unreachable; free solutions exist but all outside the limits ->
    joint_limits; a free solution inside the limits (the constrained solve missed it) ->
    not_converged.
    """
    f = len(q_rad)
    s = _CLASSIFY_SEEDS
    seeds = np.concatenate([q_rad[:, None], _random_configs(rng, solver.limits_rad, f * (s - 1)).reshape(f, s - 1, 7)], 1)
    p, R = np.repeat(position_m, s, axis=0), np.repeat(rotation, s, axis=0)
    free = solver.run(seeds.reshape(-1, 7), p, R, config.max_iterations, clamp=False)
    _, pos_res, ang_res, in_limits = verify(free, p, R, config)
    reached = ((pos_res <= config.position_tolerance_m) & (ang_res <= config.orientation_tolerance_deg)).reshape(f, s)
    inside = (reached & in_limits.reshape(f, s)).any(axis=1)
    reason = np.where(reached.any(axis=1), REASON_JOINT_LIMITS, REASON_UNREACHABLE).astype(object)
    reason[inside] = REASON_NOT_CONVERGED
    return reason


def _solve(targets: Sequence[tuple[np.ndarray, np.ndarray]], config: IkConfig) -> tuple[list[IkResult], dict]:
    import torch

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        rng = np.random.default_rng(config.seed)
        solver = _Descent(config)
        k = config.tracks if config.mode == "tracks" else 1
        takes = []
        for position_m, quat_xyzw in targets:
            p, R = _targets(position_m, quat_xyzw, config)
            takes.append(_Take(p, R, np.zeros((len(p), k, 7)), np.zeros((len(p), k), dtype=bool)))
        limits = kinematics.baxter_right_arm(config.tip).limits_rad
        if config.mode == "tracks":
            _solve_tracks(takes, solver, config, rng)
            paths = [_dp(t.states, t.ok, limits, config.limit_margin_rad) for t in takes]
            _repair(takes, paths, solver, config, rng)
            paths = [_dp(t.states, t.ok, limits, config.limit_margin_rad) for t in takes]
        else:
            _solve_sequential(takes, solver, config)
            paths = [np.zeros(len(t.position_m), dtype=np.int64) for t in takes]
        results = []
        for take, path in zip(takes, paths):
            m = len(take.position_m)
            q = take.states[np.arange(m), path]
            ok, pos_res, ang_res, _ = verify(q, take.position_m, take.rotation, config)
            reason = np.full(m, REASON_OK, dtype=object)
            if (~ok).any():
                reason[~ok] = _classify(q[~ok], take.position_m[~ok], take.rotation[~ok], ok[~ok], solver, config, rng)
            results.append(IkResult(q, ok, pos_res, ang_res, reason))
    finally:
        torch.set_num_threads(threads)
    stats = _stats(results, takes, config)
    stats.update(cpu_s=time.process_time() - t_cpu, wall_s=time.perf_counter() - t_wall,
                 solver_iterations=solver.calls, torch_threads=config.torch_threads)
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
        "failures": {str(r): int(c) for r, c in zip(reasons, counts)},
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
    per_take = [_take_stats(r, t, config) for r, t in zip(results, takes)]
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
        stats = {"takes": [{k: v for k, v in stats.items() if k not in ("cpu_s", "wall_s", "solver_iterations", "torch_threads")}],
                 **{k: stats[k] for k in ("cpu_s", "wall_s", "solver_iterations", "torch_threads")}}
    return results, stats
