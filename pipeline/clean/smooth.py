"""Stage 6: the per-demonstration offset and a Gaussian filter along time on the wrist.

The offset (metres, robot frame) moves the demonstrator's wrist into the robot's workspace;
it is added before the filter (the filter is linear and keeps constants, so the order does
not change the numbers). The filter runs over the sequence of windows that have a pose, sigma
counted in those windows, on the three wrist coordinates only: orientations are left as the
medians made them. Ends use ``mode="nearest"`` so the first and last poses are not pulled
toward a mirrored copy of the motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SmoothStats:
    """Stage 6: ``max_shift_m``, the largest change (metres, any axis) the filter made to an
    offset wrist position."""

    max_shift_m: float


def offset_and_smooth(
    wrist_robot_m: np.ndarray, offsets_m: tuple[float, float, float], sigma_windows: float
) -> tuple[np.ndarray, SmoothStats]:
    """Stage 6.

    Parameters
    ----------
    wrist_robot_m : (M, 3) wrist medians of the M windows with a pose, robot frame, metres
    offsets_m : (3,) added to every wrist position
    sigma_windows : Gaussian sigma in windows; 0 turns the filter off

    Returns
    -------
    (M, 3) float64 positions, and their :class:`SmoothStats`
    """
    p = np.asarray(wrist_robot_m, np.float64) + np.asarray(offsets_m, np.float64)
    if sigma_windows > 0 and len(p) > 1:
        from scipy.ndimage import gaussian_filter1d  # here: only cleaning a take pays for scipy.ndimage

        out = gaussian_filter1d(p, sigma_windows, axis=0, mode="nearest")
    else:
        out = p.copy()
    shift = float(np.abs(out - p).max()) if len(p) else 0.0
    return out, SmoothStats(shift)
