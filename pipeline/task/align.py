"""Bringing takes onto one phase: time normalisation, and dynamic time warping after it.

A take's samples at times t (seconds since its first sample, T its last) lie at phase
``z = t / T`` once time is normalised (:func:`normalised_phase`): the takes' durations differ
by 10% and more, their shapes much less. Dynamic time warping (:func:`dtw_phases`) then moves
each take's samples along the phase to where they best match the takes' mean: a take that
lingers before its turn has its turn moved to where the others have it.

Which one ``learn`` uses is ``[task] alignment``; the held-out evaluation of both is on
docs/stages/task.md (on the synthetic takes, where timing varies by at most 0.15 s at a knot,
time normalisation predicts a left-out take as well as DTW does, and is the default).
"""

from __future__ import annotations

import numpy as np

# The common grid a take is matched against: phases and samples of the takes' mean.
_GRID = 50


def normalised_phase(time_s: np.ndarray) -> np.ndarray:
    """(N,) phases in [0, 1] of samples at ``time_s`` (N,), seconds from the first."""
    t = np.asarray(time_s, np.float64) - float(time_s[0])
    return t / t[-1] if t[-1] > 0 else np.linspace(0.0, 1.0, len(t))


def on_grid(phase: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """(G, J) ``values`` (N, J) at ``phase`` (N,) linearly interpolated onto ``grid`` (G,)."""
    return np.stack([np.interp(grid, phase, values[:, j]) for j in range(values.shape[1])], axis=1)


def dtw_path(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The dynamic-time-warping path between sequences ``a`` (N, J) and ``b`` (G, J): index
    pairs (i, g) from (0, 0) to (N - 1, G - 1), each step moving one or both forward,
    minimising the summed squared distance. Rows of the cost table are filled one at a time
    (a running minimum along each row is the one sequential part)."""
    n, g = len(a), len(b)
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)
    acc = np.full((n, g), np.inf)
    acc[0] = np.cumsum(cost[0])
    for i in range(1, n):
        diag = np.concatenate([[np.inf], acc[i - 1, :-1]])
        best = np.minimum(acc[i - 1], diag) + cost[i]
        # a step along the row (b advances, a stays): a running minimum of best - cumsum
        row = np.cumsum(cost[i])
        acc[i] = np.minimum.accumulate(best - row) + row
    i, j = n - 1, g - 1
    path = [(i, j)]
    while i or j:
        options = [(i - 1, j - 1), (i - 1, j), (i, j - 1)]
        i, j = min((p for p in options if p[0] >= 0 and p[1] >= 0), key=lambda p: acc[p])
        path.append((i, j))
    ia, ib = np.array(path[::-1]).T
    return ia, ib


def dtw_phases(phases: list[np.ndarray], values: list[np.ndarray]) -> list[np.ndarray]:
    """Each take's phases moved onto the takes' mean by dynamic time warping.

    The mean of the time-normalised takes on a grid of 50 phases is the reference; each
    sample's new phase is the mean grid phase it is matched with, made increasing, with the
    take's first and last samples kept at 0 and 1.
    """
    grid = np.linspace(0.0, 1.0, _GRID)
    reference = np.mean([on_grid(z, y, grid) for z, y in zip(phases, values, strict=True)], axis=0)
    out = []
    for y in values:
        ia, ib = dtw_path(y, reference)
        z = np.bincount(ia, weights=grid[ib], minlength=len(y)) / np.bincount(ia, minlength=len(y))
        z = np.maximum.accumulate(z)
        z[0], z[-1] = 0.0, 1.0
        out.append(np.clip(z, 0.0, 1.0))
    return out
