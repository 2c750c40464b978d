"""The path choice: which of a take's track states to use at each pose (no torch).

A take solved in ``tracks`` mode has K candidate joint states per pose (M, K, 7), each
verified or not. :func:`choose_path` picks one per pose by dynamic programming (Viterbi):
the cost of a path is its summed |joint motion| between consecutive poses, plus a penalty
per state for coming closer than a margin to a joint limit, plus :data:`FAIL_COST` per
failed state, so a verified state always beats a failed one.
"""

from __future__ import annotations

import numpy as np

# Per-pose penalty of a failed track state: larger than any joint motion (7 x 2 pi).
FAIL_COST = 1e3


def max_joint_jump_rad(q_rad: np.ndarray) -> float:
    """Largest |change| of any joint between consecutive rows of ``q_rad`` (M, 7); 0 for M < 2."""
    return float(np.abs(np.diff(q_rad, axis=0)).max()) if len(q_rad) > 1 else 0.0


def limit_penalty(q_rad: np.ndarray, limits_rad: np.ndarray, margin_rad: float) -> np.ndarray:
    """(...,) summed shortfall below ``margin_rad`` of every joint's distance to its nearest
    limit, in margins: 0 for a state at least a margin inside every limit."""
    d = np.minimum(q_rad - limits_rad[:, 0], limits_rad[:, 1] - q_rad)
    return np.clip(margin_rad - d, 0.0, None).sum(axis=-1) / max(margin_rad, 1e-9)


def choose_path(states: np.ndarray, ok: np.ndarray, limits_rad: np.ndarray, margin_rad: float) -> np.ndarray:
    """Index (M,) of the chosen track per pose: Viterbi over states (M, K, 7) of one take.

    ``ok`` (M, K): the verified states; ``limits_rad`` (7, 2); ``margin_rad`` the limit margin.
    The recursion over poses is inherently sequential; each step is a (K, K) array op.
    """
    m, k, _ = states.shape
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    node = limit_penalty(states, limits_rad, margin_rad) + FAIL_COST * ~ok  # (M, K)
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
