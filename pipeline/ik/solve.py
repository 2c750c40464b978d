"""Solving takes: every take's solver driven through one row pool, and the stage's statistics.

:func:`solve_ik_batch` makes one :func:`~demoreel.pipeline.ik.tracks.solve_take` generator per
take and runs all their pending requests as rows of one :class:`~demoreel.pipeline.ik.pool.Pool`,
one batched iteration at a time (:func:`drive`). A take solved alone or among others gets the
same answer. torch is imported here, when solving starts.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.ik.pool import Descent, Request, Solved
from demoreel.pipeline.ik.summary import IkSummary, ik_summary
from demoreel.pipeline.ik.targets import IkResult, tip_targets
from demoreel.pipeline.ik.tracks import TakeState, solve_take

_Seed = tuple[float, float, float, float, float, float, float]  # one angle per joint


@dataclass(frozen=True)
class IkRunStats:
    """One solve (all takes of a batch together): CPU and wall seconds, batched solver
    iterations, torch threads used."""

    cpu_s: float
    wall_s: float
    solver_iterations: int
    torch_threads: int


@dataclass(frozen=True)
class IkStats:
    """The IK stage's statistics for one take.

    Attributes
    ----------
    mode, tip : the config's
    summary : success, failures, residuals, largest joint step and joint speeds (:func:`ik_summary`)
    first_solved : first pose with a verified solution, -1 when none
    tracks_reseeded : failed track steps rescued by re-seeding near the last state
    tracks_adopted : track steps that took over another track's state
    tracks_restarted : poses where every track was lost and all were started afresh
    backward_pass : backward tracks were added
    message : said when pose 0 failed (the thesis's chain then starts elsewhere), else None
    run : the solve this take was part of (shared by every take of a batch)
    """

    mode: str
    tip: str
    summary: IkSummary
    first_solved: int
    tracks_reseeded: int
    tracks_adopted: int
    tracks_restarted: int
    backward_pass: bool
    message: str | None
    run: IkRunStats


def drive(solvers: list[Generator[Request, Solved, IkResult]], descent: Descent) -> list[IkResult]:
    """Run every take's solver to its end, all their pending requests in one row pool."""
    pool = descent.new_pool()
    results: list[IkResult | None] = [None] * len(solvers)

    def advance(j: int, value: Solved | None) -> None:
        try:
            request = next(solvers[j]) if value is None else solvers[j].send(value)  # next: send(None)
        except StopIteration as stop:
            results[j] = stop.value
            return
        pool.add(j, request)

    for j in range(len(solvers)):
        advance(j, None)
    while True:
        while pool.finished:
            j = min(pool.finished)
            advance(j, pool.finished.pop(j))
        if not pool.active():
            break
        pool.step()
    done = [r for r in results if r is not None]
    assert len(done) == len(results), "the pool runs every solver to its end"
    return done


def _take_stats(result: IkResult, take: TakeState, config: IkConfig, run: IkRunStats) -> IkStats:
    message = None
    if len(result.success) and not result.success[0]:
        seed = "first_seed" if config.mode == "sequential" else f"{config.first_pose_seeds} seeds"
        nxt = f"first solved pose: {take.first_solved}" if take.first_solved >= 0 else "no pose solved"
        message = f"first pose not solved from {seed} ({result.reason[0]}); {nxt}"
    summary = ik_summary(
        result.success,
        result.position_residual_m,
        result.orientation_residual_deg,
        result.reason,
        result.q_rad,
        config.tip,
        take.stamp_ns,
    )
    return IkStats(
        mode=config.mode,
        tip=config.tip,
        summary=summary,
        first_solved=take.first_solved,
        tracks_reseeded=take.reseeded,
        tracks_adopted=take.adopted,
        tracks_restarted=take.restarts,
        backward_pass=take.repaired,
        message=message,
        run=run,
    )


def solve_ik_batch(
    targets: Sequence[tuple[np.ndarray, np.ndarray]],
    config: IkConfig,
    stamps_ns: Sequence[np.ndarray | None] | None = None,
    *,
    seeds_rad: Sequence[np.ndarray] | None = None,
) -> tuple[list[IkResult], list[IkStats]]:
    """:func:`solve_ik` for several takes at once, in one row pool.

    ``stamps_ns``: per take the poses' stamps (or None), see :func:`solve_ik`. ``seeds_rad``:
    one (7,) seed per take in place of ``config.first_seed`` (the DMP planner seeds a plan's
    start and goal with the demonstration's first and last joints). Each take is solved exactly
    as alone (its own random stream with the config's seed), and gets its own :class:`IkStats`;
    their ``run`` is the whole batch's.
    """
    import torch

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    try:
        descent = Descent(config)
        limits = descent.limits_rad
        k = config.tracks if config.mode == "tracks" else 1
        takes, configs = [], []
        for i, ((position_m, quat_xyzw), stamp_ns) in enumerate(
            zip(targets, stamps_ns or [None] * len(targets), strict=True)
        ):
            p, R = tip_targets(position_m, quat_xyzw, config)
            if stamp_ns is not None:
                stamp_ns = np.asarray(stamp_ns, np.int64)
                if stamp_ns.shape != (len(p),) or (np.diff(stamp_ns) <= 0).any():
                    raise ValueError(f"stamps must be {len(p)} increasing integers (ns), one per pose")
            take = TakeState(p, R, np.zeros((len(p), k, 7)), np.zeros((len(p), k), dtype=bool), stamp_ns=stamp_ns)
            takes.append(take)
            seed = None
            if seeds_rad is not None:  # seven angles: clipped to the seven joints' (7, 2) limits
                seed = cast(_Seed, tuple(float(v) for v in np.clip(seeds_rad[i], *limits.T)))
            configs.append(config if seed is None else dataclasses.replace(config, first_seed=seed))
        results = drive([solve_take(t, limits, c) for t, c in zip(takes, configs, strict=True)], descent)
    finally:
        torch.set_num_threads(threads)
    run = IkRunStats(
        cpu_s=time.process_time() - t_cpu,
        wall_s=time.perf_counter() - t_wall,
        solver_iterations=descent.calls,
        torch_threads=config.torch_threads,
    )
    return results, [_take_stats(r, t, c, run) for r, t, c in zip(results, takes, configs, strict=True)]


def solve_ik(
    position_m: np.ndarray, quat_xyzw: np.ndarray, config: IkConfig, stamp_ns: np.ndarray | None = None
) -> tuple[IkResult, IkStats]:
    """Joint configurations of Baxter's right arm for M endpoint poses.

    Parameters
    ----------
    position_m : (M, 3) target positions of the hand in the ``base`` frame, metres
    quat_xyzw : (M, 4) target hand orientations, ``base`` frame, x y z w; the tip's target is
        this rotation times ``config.tool_rotation_rpy_deg``
    config : the ``[ik]`` stage config
    stamp_ns : (M,) increasing int64 stamps of the poses, or None: with them the path choice
        weighs each step by its joint speed against the URDF's velocity limits, and the
        summary checks those limits; without them every step counts as one time unit

    Returns
    -------
    result : :class:`IkResult` for the M poses, in order
    stats : :class:`IkStats`
    """
    results, stats = solve_ik_batch([(position_m, quat_xyzw)], config, [stamp_ns])
    return results[0], stats[0]
