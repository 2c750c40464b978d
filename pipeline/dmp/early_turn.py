"""The early-turn measure: how much of a plan's turn is done when its translation is.

The thesis's failure (its Figure 5.17): asked for a new end orientation only, the wrist starts
turning while the hand is still travelling. Measured on a plan's endpoint (the forward
kinematics of its joints, or a Cartesian plan's poses):

- t_T, the translation's end: the first time after which the endpoint stays within 5% of
  the start-to-goal distance of its final position;
- pi_R(t) = angle(R(0), R(t)) / angle(R(0), R(tau)), the fraction of the turn done by t;
- rho = pi_R(t_T).

``rho`` is 0 for a hand that turns only after it arrives, and about 1 (or more: the angle at
t_T can exceed the final one) for one that turns on the way. It is meant for smooth plans,
never raw IK samples, whose jitter makes any threshold meaningless.

``rho_relative`` measures the same against a reference orientation path (the planner's own
reproduction of the demonstration): the fraction of the plan's final orientation change
*relative to the demonstration* already made at t_T, the thesis's own criterion ("the
curves similar at the beginning, diverging just at the end"). Orientation noise the plan
shares with its reproduction cancels in it, where it does not in ``rho``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.robot.rotations import rotation_angle_deg

# t_T's band: within this fraction of the start-to-goal distance of the final position.
BAND_FRACTION = 0.05
# Below this total turn (degrees) pi_R is noise over noise: rho is not defined (NaN).
MIN_TURN_DEG = 1.0


@dataclass(frozen=True)
class EarlyTurn:
    """The measure on one path: ``translation_done_s`` (t_T), ``rho`` and ``rho_relative``
    (NaN without a reference or when the turn is below :data:`MIN_TURN_DEG`), and the turn
    itself, ``turn_deg`` = angle(R(0), R(tau))."""

    translation_done_s: float
    rho: float
    rho_relative: float
    turn_deg: float


def translation_done_index(position_m: np.ndarray, band_fraction: float = BAND_FRACTION) -> int:
    """Index of t_T in an (M, 3) endpoint path: the first sample after which every sample lies
    within ``band_fraction`` of the start-to-goal distance of the last one."""
    dist = float(np.linalg.norm(position_m[-1] - position_m[0]))
    outside = np.flatnonzero(np.linalg.norm(position_m - position_m[-1], axis=1) > band_fraction * dist)
    return int(outside[-1] + 1) if len(outside) else 0


def early_turn(
    time_s: np.ndarray, position_m: np.ndarray, rotation: np.ndarray, reference: np.ndarray | None = None
) -> EarlyTurn:
    """The early-turn measure of an endpoint path.

    Parameters
    ----------
    time_s : (M,) seconds
    position_m : (M, 3) endpoint positions, metres
    rotation : (M, 3, 3) endpoint orientations (columns: the frame's axes)
    reference : (M, 3, 3) the reproduction's orientations at the same times, for ``rho_relative``
    """
    i = translation_done_index(position_m)
    turn = rotation_angle_deg(rotation[0], rotation)
    rho = float(turn[i] / turn[-1]) if turn[-1] >= MIN_TURN_DEG else float("nan")
    rel = float("nan")
    if reference is not None:
        change = rotation_angle_deg(reference, rotation)
        rel = float(change[i] / change[-1]) if change[-1] >= MIN_TURN_DEG else float("nan")
    return EarlyTurn(float(time_s[i]), rho, rel, float(turn[-1]))
