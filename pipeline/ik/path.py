"""The path choice: which of a take's track states to use at each pose .

A take solved in ``tracks`` mode has K candidate joint states per pose (M, K, 7), each
verified or not. :func:`choose_path` picks one per pose by dynamic programming (Viterbi):
the cost of a path is the sum over its steps of the joint speed (summed |joint motion| over
the time between the poses, times the take's median time between poses, so that on evenly
spaced poses it is the joint motion, in rad), plus :data:`OVER_SPEED_COST` per unit by which
a joint's speed exceeds its velocity limit, plus a penalty per state for coming closer than a
margin to a joint limit, plus :data:`FAIL_COST` per failed state, so a verified state always
beats a failed one. A gap of windows without a pose is thus not penalised as one window: the
arm has the gap's time to move.
"""

from __future__ import annotations

import numpy as np

from demoreel.pipeline.ik.speed import step_durations_s

# Per-pose penalty of a failed track state: larger than any joint motion (7 x 2 pi).
FAIL_COST = 1e3
# Penalty per unit of speed / velocity limit above 1, summed over the joints of a step (a
# step 10 % too fast on one joint costs as much as 10 rad of motion), at most a quarter of a
# failure per step: into and out of a verified state costs less than failing it.
OVER_SPEED_COST = 100.0


def max_joint_jump_rad(q_rad: np.ndarray) -> float:
    """Largest |change| of any joint between consecutive rows of ``q_rad`` (M, 7); 0 for M < 2."""
    return float(np.abs(np.diff(q_rad, axis=0)).max()) if len(q_rad) > 1 else 0.0


def limit_penalty(q_rad: np.ndarray, limits_rad: np.ndarray, margin_rad: float) -> np.ndarray:
    """(...,) summed shortfall below ``margin_rad`` of every joint's distance to its nearest
    limit, in margins: 0 for a state at least a margin inside every limit."""
    d = np.minimum(q_rad - limits_rad[:, 0], limits_rad[:, 1] - q_rad)
    return np.clip(margin_rad - d, 0.0, None).sum(axis=-1) / max(margin_rad, 1e-9)


def step_costs(states: np.ndarray, stamp_ns: np.ndarray | None, velocity_limits_rad_s: np.ndarray | None) -> np.ndarray:
    """(M - 1, K_prev, K) the cost of every step between the track states (M, K, 7) of
    consecutive poses: summed |joint motion|, rad, scaled to the take's median time between
    poses, plus the over-speed penalty. Without stamps (or limits) every step takes the same
    time (and no speed is too fast)."""
    motion = np.abs(states[1:, None, :, :] - states[:-1, :, None, :])  # (M - 1, K_prev, K, 7)
    cost = motion.sum(axis=3)
    if stamp_ns is None or len(states) < 2:
        return cost
    dt = step_durations_s(stamp_ns)
    cost *= (np.median(dt) / dt)[:, None, None]
    if velocity_limits_rad_s is not None:
        # in place: the (M - 1, K, K, 7) block is the largest array of the path choice
        motion /= dt[:, None, None, None] * velocity_limits_rad_s
        motion -= 1.0
        np.clip(motion, 0.0, None, out=motion)
        cost += np.minimum(OVER_SPEED_COST * motion.sum(axis=3), FAIL_COST / 4)
    return cost


def choose_path(
    states: np.ndarray,
    ok: np.ndarray,
    limits_rad: np.ndarray,
    margin_rad: float,
    stamp_ns: np.ndarray | None = None,
    velocity_limits_rad_s: np.ndarray | None = None,
) -> np.ndarray:
    """Index (M,) of the chosen track per pose: Viterbi over states (M, K, 7) of one take.

    ``ok`` (M, K): the verified states; ``limits_rad`` (7, 2); ``margin_rad`` the limit margin;
    ``stamp_ns`` (M,) the poses' stamps and ``velocity_limits_rad_s`` (7,) the joints' limits
    (:func:`step_costs`). The recursion over poses is inherently sequential; each step is a
    (K, K) array op.
    """
    m, k, _ = states.shape
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    node = limit_penalty(states, limits_rad, margin_rad) + FAIL_COST * ~ok  # (M, K)
    cost = node[0].copy()
    back = np.zeros((m, k), dtype=np.int64)
    steps = step_costs(states, stamp_ns, velocity_limits_rad_s)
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
