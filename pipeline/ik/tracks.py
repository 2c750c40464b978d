"""One take's IK solver, as a generator of requests to the row pool.

A take's solver yields :class:`~demoreel.pipeline.ik.pool.Request` s and is sent back each
request's checked :class:`~demoreel.pipeline.ik.pool.Solved` rows, so every take's logic reads
sequentially while the driver batches all takes' requests together. Modes:

``tracks``
    K seeded tracks, each started from a different solution of the first solvable pose
    (:func:`multistart`), followed pose by pose (:func:`track`); a track that fails is re-seeded
    near its last state, one still lost takes over the nearest surviving track's state; when
    the best path still jumps, tracks also run backward from the last pose (:func:`backward`).
    :func:`~demoreel.pipeline.ik.path.choose_path` then picks a state per pose.
``sequential``
    The thesis's chain (:func:`sequential`).

Failed poses get their reason from a free re-solve (:func:`classify`). Every take draws from
its own random stream, so it gets the same answer alone or in any batch.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.ik.path import choose_path, max_joint_jump_rad
from demoreel.pipeline.ik.pool import Request, Solved
from demoreel.pipeline.ik.speed import speed_check
from demoreel.pipeline.ik.targets import (
    REASON_JOINT_LIMITS,
    REASON_NOT_CONVERGED,
    REASON_OK,
    REASON_UNREACHABLE,
    IkResult,
    verify,
)
from demoreel.pipeline.robot import kinematics

# Seeds of the free re-solve that tells why a pose failed.
CLASSIFY_SEEDS = 32


def random_configs(rng: np.random.Generator, limits_rad: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(limits_rad[:, 0], limits_rad[:, 1], size=(n, limits_rad.shape[0]))


def diverse(candidates: np.ndarray, ok: np.ndarray, start: np.ndarray, k: int) -> np.ndarray:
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


@dataclass
class TakeState:
    """One take's targets and per-pose track states while solving."""

    position_m: np.ndarray  # (M, 3)
    rotation: np.ndarray  # (M, 3, 3)
    states: np.ndarray  # (M, K, 7)
    ok: np.ndarray  # (M, K)
    first_solved: int = -1  # first pose with a verified solution, -1 while none
    reseeded: int = 0  # failed track steps rescued by re-seeding near the last state
    adopted: int = 0  # track steps that took over another track's state
    restarts: int = 0  # poses where every track was lost and all were started afresh
    repaired: bool = False  # backward tracks were added (see backward)
    stamp_ns: np.ndarray | None = None  # (M,) the poses' stamps: the path choice's step times


def at(take: TakeState, i: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pose i's target repeated n times: (n, 3), (n, 3, 3)."""
    return np.repeat(take.position_m[i][None], n, axis=0), np.repeat(take.rotation[i][None], n, axis=0)


def multistart(
    take: TakeState, i: int, last: np.ndarray, limits: np.ndarray, config: IkConfig, rng: np.random.Generator
) -> Generator[Request, Solved, np.ndarray | None]:
    """(Re)start the K tracks at pose i from their ``last`` states (K, 7) plus random seeds.

    Used for the first solvable pose and whenever every track is lost. The tracks start from
    distinct solutions, the first one nearest to a last state. Returns the K new states, or
    None when pose i has no solution from any seed (its closest attempts are kept as failed).
    """
    k, n = config.tracks, config.first_pose_seeds
    seeds = np.vstack([last, random_configs(rng, limits, n)])
    p, R = at(take, i, k + n)
    sol = yield Request(seeds, p, R, config.max_iterations, True)
    q, ok, pos_res = sol.q, sol.ok, sol.position_residual_m
    if not ok.any():
        take.states[i], take.ok[i] = q[np.argsort(pos_res)[np.arange(k) % len(q)]], False
        return None
    near = np.abs(q[:, None, :] - last[None]).sum(axis=2).min(axis=1)
    picks = diverse(q, ok, q[np.argmin(np.where(ok, near, np.inf))], k)
    take.states[i], take.ok[i] = picks, True
    take.first_solved = i if take.first_solved < 0 else take.first_solved
    return picks


def track(
    take: TakeState, last: np.ndarray, started: bool, limits: np.ndarray, config: IkConfig, rng: np.random.Generator
) -> Generator[Request, Solved, None]:
    """Fill ``take.states`` (M, K, 7) and ``take.ok`` pose by pose with K seeded tracks.

    ``last`` (K, 7): the tracks' starting states; with ``started`` they are tracked from at
    once (the backward pass), otherwise the first solvable pose gets a multi-start.
    """
    k = config.tracks
    for i in range(len(take.position_m)):
        if take.first_solved < 0 and not started:
            picks = yield from multistart(take, i, last, limits, config, rng)
            last = last if picks is None else picks
            continue
        p, R = at(take, i, k)
        sol = yield Request(last, p, R, config.track_iterations, True)
        q, ok = sol.q.copy(), sol.ok.copy()
        failed = np.flatnonzero(~ok)
        if len(failed) and config.retries:
            # Re-seed failed tracks near their last good state, all retries in one request.
            r = config.retries
            base = np.repeat(last[failed], r, axis=0)
            retry = np.clip(
                base + rng.normal(scale=config.reseed_noise_rad, size=base.shape), limits[:, 0], limits[:, 1]
            )
            rp, rR = at(take, i, len(retry))
            rsol = yield Request(retry, rp, rR, config.track_iterations, True)
            rq, rok = rsol.q, rsol.ok
            # Of each track's successful retries keep the one nearest its last state.
            d = np.abs(rq - base).sum(axis=1) + np.where(rok, 0.0, np.inf)
            pick = np.arange(len(failed)) * r + d.reshape(-1, r).argmin(axis=1)
            found = np.isfinite(d[pick])
            q[failed[found]], ok[failed[found]] = rq[pick[found]], True
            take.reseeded += int(found.sum())
        if not ok.any():
            take.restarts += take.first_solved >= 0
            picks = yield from multistart(take, i, last, limits, config, rng)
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


def needs_backward(take: TakeState, path: np.ndarray, config: IkConfig, velocity_limits: np.ndarray) -> bool:
    """Whether the best forward path jumps by more than ``repair_jump_rad``, moves a joint
    faster than its velocity limit (when the poses have stamps) or fails somewhere."""
    if len(path) < 2:
        return False
    q = take.states[np.arange(len(path)), path]
    too_fast = take.stamp_ns is not None and not speed_check(q, take.stamp_ns, velocity_limits).within.all()
    return max_joint_jump_rad(q) > config.repair_jump_rad or too_fast or not take.ok.any(axis=1).all()


def backward(
    take: TakeState, limits: np.ndarray, config: IkConfig, rng: np.random.Generator
) -> Generator[Request, Solved, None]:
    """Add K backward tracks to ``take``'s states, run from its last pose's states to pose 0.

    A forward track follows one branch of solutions; when every tracked branch ends (at a
    joint limit) the tracks restart on another, and the path jumps there. Tracks run backward
    from the last pose follow the branches that survive to the end, so the DP over both sets
    finds a continuous path whenever one branch spans the whole take.
    """
    back = TakeState(take.position_m[::-1], take.rotation[::-1], np.zeros_like(take.states), np.zeros_like(take.ok))
    # (the backward tracks need no stamps: only the path choice over both sets uses them)
    yield from track(back, take.states[-1].copy(), bool(take.ok[-1].any()), limits, config, rng)
    take.states = np.concatenate([take.states, back.states[::-1]], axis=1)
    take.ok = np.concatenate([take.ok, back.ok[::-1]], axis=1)
    take.reseeded += back.reseeded
    take.adopted += back.adopted
    take.restarts += back.restarts
    take.repaired = True


def sequential(take: TakeState, config: IkConfig) -> Generator[Request, Solved, None]:
    """The thesis's chain: pose i seeded with the last good solution (first_seed at first),
    one chain request (the pool follows it pose by pose)."""
    seed = np.asarray(config.first_seed, dtype=np.float64)
    sol = yield Request(seed[None], take.position_m, take.rotation, config.max_iterations, True, chain=True)
    take.states[:, 0], take.ok[:, 0] = sol.q, sol.ok
    solved = np.flatnonzero(sol.ok)
    if len(solved) and take.first_solved < 0:
        take.first_solved = int(solved[0])


def classify(
    q_rad: np.ndarray,
    position_m: np.ndarray,
    rotation: np.ndarray,
    limits: np.ndarray,
    config: IkConfig,
    rng: np.random.Generator,
) -> Generator[Request, Solved, np.ndarray]:
    """Reasons (F,) for F failed poses: solve again without limits from many seeds.

    No free solution -> unreachable; free solutions exist but all outside the limits ->
    joint_limits; a free solution inside the limits (the constrained solve missed it) ->
    not_converged.
    """
    f, s = len(q_rad), CLASSIFY_SEEDS
    seeds = np.concatenate([q_rad[:, None], random_configs(rng, limits, f * (s - 1)).reshape(f, s - 1, 7)], 1)
    p, R = np.repeat(position_m, s, axis=0), np.repeat(rotation, s, axis=0)
    free = yield Request(seeds.reshape(-1, 7), p, R, config.max_iterations, False)
    pos_res, ang_res, in_limits = free.position_residual_m, free.orientation_residual_deg, free.in_limits
    reached = ((pos_res <= config.position_tolerance_m) & (ang_res <= config.orientation_tolerance_deg)).reshape(f, s)
    inside = (reached & in_limits.reshape(f, s)).any(axis=1)
    reason = np.where(reached.any(axis=1), REASON_JOINT_LIMITS, REASON_UNREACHABLE).astype(object)
    reason[inside] = REASON_NOT_CONVERGED
    return reason


def solve_take(take: TakeState, limits: np.ndarray, config: IkConfig) -> Generator[Request, Solved, IkResult]:
    """One take from targets to verified :class:`IkResult`, as a generator of solver requests."""
    # Every take draws from its own stream with the same seed: solved alone or in a batch of
    # takes, a take gets the same random seeds and so the same answer.
    rng = np.random.default_rng(config.seed)
    m = len(take.position_m)
    if config.mode == "tracks":
        speeds = kinematics.baxter_right_arm(config.tip).velocity_limits_rad_s
        first = np.broadcast_to(np.asarray(config.first_seed, dtype=np.float64), (config.tracks, 7)).copy()
        yield from track(take, first, False, limits, config, rng)
        path = choose_path(take.states, take.ok, limits, config.limit_margin_rad, take.stamp_ns, speeds)
        if needs_backward(take, path, config, speeds):
            yield from backward(take, limits, config, rng)
            path = choose_path(take.states, take.ok, limits, config.limit_margin_rad, take.stamp_ns, speeds)
    else:
        yield from sequential(take, config)
        path = np.zeros(m, dtype=np.int64)
    q = take.states[np.arange(m), path]
    ok, pos_res, ang_res, _ = verify(q, take.position_m, take.rotation, config)
    reason = np.full(m, REASON_OK, dtype=object)
    if (~ok).any():
        reason[~ok] = yield from classify(q[~ok], take.position_m[~ok], take.rotation[~ok], limits, config, rng)
    return IkResult(q, ok, pos_res, ang_res, reason)
