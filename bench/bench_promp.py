"""ProMP learning and conditioning: demoreel's against movement_primitives' ProMP, side by side.

The data are real: 20 synthetic pour takes (seeds 1-20, Kinect noise) processed by every
stage with the ``pour`` preset, each take's IK joints time-normalised and resampled onto one
grid of 50 phases (movement_primitives' ``ProMP`` takes demonstrations of one length). Both
learn with the same basis (10 normalised Gaussians, overlap 0.7: movement_primitives' own),
the same ridge (each demonstration's weights by ``(Phi^T Phi + lambda I)^-1 Phi^T y``, its
``ProMP.weights``), the same covariance (the weights' sample covariance, M - 1) and the same
regularisation (``[task] covariance_ridge`` times its mean diagonal added to both): the means
and covariances must agree to 1e-6. Then 2,000 queries (a start and a goal, each take's own
moved by N(0, 0.05 rad) per joint) are conditioned exactly (observation std 1e-3 rad) and each
conditioned mean trajectory and variance evaluated on 100 phases: demoreel all at once
(:func:`demoreel.pipeline.task.promp.condition`, one gain for every query at the same phases),
movement_primitives one query at a time (``condition_position`` at the start then the goal,
``mean_trajectory``, ``var_trajectory``), timed on a subset and scaled. Conditioned means
must agree to 1e-6 as well.

Run: ``.venv/bin/python bench/bench_promp.py [--queries 2000] [--subset 100]`` (needs the bench
extra: ``bash .ci/install --bench``). Goal: learning + 2,000 conditionings >= 20x faster.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from demoreel.pipeline.config import load_config
from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.runner import process_takes
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.task.align import normalised_phase, on_grid
from demoreel.pipeline.task.learn import take_samples
from demoreel.recorder.synthetic import write_synthetic

BASIS, OVERLAP, RIDGE, COV_RIDGE, STD, STEPS = 10, 0.7, 1e-6, 0.01, 1e-3, 100


def aligned_takes() -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """(phases (50,), joints (20, 50, 7), names) of the 20 pour takes."""
    config = load_config(preset="pour")
    with tempfile.TemporaryDirectory() as d:
        takes = [write_synthetic(Path(d, f"pour-{s:02d}.mcap"), "pour", seed=s) for s in range(1, 21)]
        results = process_takes(takes, config, batch=20)
        samples = [take_samples(r.take, "", "kinect_v2", read_derived(r.derived), 0.0) for r in results]
    grid = np.linspace(0.0, 1.0, 50)
    y = np.stack([on_grid(normalised_phase(s.demo.time_s), s.demo.values, grid) for s in samples])
    return grid, y, samples[0].demo.names


def ours(grid, y, names, queries):
    m = pm.learn(list(np.repeat(grid[None], len(y), 0)), list(y), names, BASIS, overlap=OVERLAP, ridge=RIDGE,
                 covariance_ridge=COV_RIDGE, duration_s=1.0)  # fmt: skip
    c = pm.condition(m, np.array([0.0, 1.0]), queries, STD)
    steps = np.linspace(0.0, 1.0, STEPS)
    means = pm.trajectories(m, c.mean, steps)
    var = pm.std_trajectory(c.promp(m), steps) ** 2
    return m, means, var


def their_learning(grid, y):
    from movement_primitives.promp import ProMP

    p = ProMP(n_dims=y.shape[2], n_weights_per_dim=BASIS)
    w = np.array([p.weights(grid.copy(), yi, lmbda=RIDGE) for yi in y])
    cov = np.cov(w, rowvar=False)
    cov = cov + COV_RIDGE * (np.trace(cov) / len(cov)) * np.eye(len(cov))
    return p.from_weight_distribution(w.mean(axis=0), cov)


def their_conditioning(p, queries):
    steps = np.linspace(0.0, 1.0, STEPS)
    y_cov = STD**2 * np.eye(p.n_dims)
    means, var = [], None
    for start, goal in queries:
        c = p.condition_position(start, y_cov, t=0.0).condition_position(goal, y_cov, t=1.0)
        means.append(c.mean_trajectory(steps.copy()))
        var = c.var_trajectory(steps.copy())
    return np.array(means), var


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--subset", type=int, default=100, help="movement_primitives queries timed (scaled)")
    args = ap.parse_args()
    grid, y, names = aligned_takes()
    rng = np.random.default_rng(0)
    pick = rng.integers(0, len(y), args.queries)
    queries = np.stack([y[pick, 0], y[pick, -1]], axis=1) + rng.normal(0, 0.05, (args.queries, 2, y.shape[2]))

    t0 = time.process_time()
    m, our_means, our_var = ours(grid, y, names, queries)
    our_s = time.process_time() - t0
    t0 = time.process_time()
    p = their_learning(grid, y)
    their_learn_s = time.process_time() - t0
    t0 = time.process_time()
    their_means, their_var = their_conditioning(p, queries[: args.subset])
    their_s = their_learn_s + (time.process_time() - t0) * args.queries / args.subset

    dm = np.abs(m.mean - p.weight_mean).max()
    dc = np.abs(m.cov - p.weight_cov).max()
    dq = np.abs(our_means[: args.subset] - their_means).max()
    dv = np.abs(our_var - their_var).max()
    print(f"load: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    print(f"data: {len(y)} takes x {y.shape[1]} phases x {y.shape[2]} joints, {BASIS} basis functions per joint")
    print(f"max |mean difference| {dm:.2e}, max |covariance difference| {dc:.2e} (goal <= 1e-6)")
    print(f"conditioned means: max difference {dq:.2e}, variances {dv:.2e} over {args.subset} queries (goal <= 1e-6)")
    print(f"learning + {args.queries} conditionings: demoreel {our_s:.3f} s CPU, movement_primitives {their_s:.2f} s CPU "
          f"({args.subset} timed, scaled): {their_s / our_s:.0f}x (goal >= 20x)")  # fmt: skip


if __name__ == "__main__":
    main()
