"""Stage 5: the hand's orientation from wrist W, hand H and thumb T (thesis eq. 3.11-3.15),
and (beyond the thesis, docs/method.md step 6b) its outliers and its smoothing on SO(3).

    a = WH / |WH|,   n = (a x WT) / |a x WT|,   o = (a x n) / |a x n|,   R = [n o a]

with n, o, a as the columns of R (eq. 3.15's bottom row is n_z o_z a_z). The quaternion comes
from a sign-correct conversion (Shepperd's method, vectorised), not eq. 3.16-3.19, whose
positive roots lose the signs of x, y, z. q and -q are the same rotation; consecutive windows
are kept in one hemisphere (``q_k . q_{k-1} >= 0``) so that interpolation and IK seeds do not
see a jump. Order: ROS x, y, z, w (``quat_xyzw``).

Where a window's orientation comes from (``[clean] orientation_source``):

``medians``
    R of the window's per-coordinate medians of W, H and T: the thesis's method, and what the
    position uses too.
``points``
    R of the window's robust (Huber) mean of the kept records' W, H and T
    (:func:`demoreel.pipeline.clean.windows.window_means`): on Kinect-like noise a mean wastes less of
    the records than a median (docs/stages/clean.md has the figures).
``rotations``
    The robust mean of the kept records' own rotations R_i (:func:`mean_rotation`).

Then, over the windows that have one, in window-index time (a window without a pose is a gap,
not a neighbour):

1. **outliers** (:func:`outlier_windows`): a window more than ``orientation_outlier_deg`` from
   the robust median of itself and its neighbours within :data:`OUTLIER_RADIUS_WINDOWS` is
   flagged and gets its orientation from its nearest unflagged neighbours
   (:func:`fill_from_neighbours`, slerp by window index); the check repeats on the filled
   orientations, so a run of bad windows is eaten from its edges;
2. **smoothing** (:func:`gaussian_so3`): a Gaussian-weighted mean over neighbouring windows of
   hemisphere-continuous quaternions, each weighted by its window's inverse variance (kept
   records over spread squared, :func:`window_weights`; 0 for an outlier), renormalised: the
   chordal mean on SO(3), which on a constant rotation gives it back and which sees q and -q
   alike. With ``orientation_adaptive`` (:func:`adaptive_so3`) each window takes the widest of
   several sigmas up to ``orientation_sigma`` that agrees with the narrower ones: wide where
   the hand holds its orientation, narrow where it turns.

With ``orientation_source = "medians"``, ``orientation_sigma = 0`` and
``orientation_outlier_deg = 0`` the stage is the thesis's, bit for bit (:func:`orientation`).
Per window the stage also reports the angular spread of the kept records' rotations around the
window's own orientation (:func:`angular_spread_deg`), a quality figure the thesis lacked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.ndimage import correlate1d
from scipy.spatial.transform import Rotation

# Half-width, in windows, of the neighbourhood an outlier is judged against (itself included,
# up to 2 r + 1 windows): a median of 5 stays right with 2 bad windows among them.
OUTLIER_RADIUS_WINDOWS = 2
# Passes of the outlier check, each with the windows flagged so far filled from their neighbours.
OUTLIER_PASSES = 4
# The adaptive SO(3) filter: its sigmas, as fractions of orientation_sigma, and how far (in
# summed standard errors) a wider estimate may lie from a narrower one and still be taken.
ADAPTIVE_LADDER = (0.25, 0.375, 0.5, 0.75, 1.0)
ADAPTIVE_AGREEMENT = 0.5
# The least spread a window's weight assumes, degrees: Kinect's records of a still hand scatter
# by 20-60 deg (thumb jitter), so this only matters for takes far cleaner than that.
SPREAD_FLOOR_DEG = 10.0
# Robust means: iterations of the reweighting, and the angle below which a record counts fully.
ROBUST_ITERATIONS = 3
ROBUST_FLOOR_DEG = 2.0


@dataclass(frozen=True)
class OrientationStats:
    """Stage 5's counts.

    Attributes
    ----------
    windows_without_orientation : windows with records kept that give no orientation (with
        ``medians`` or ``points``: the thumb on the wrist-hand line)
    outlier_windows : windows flagged as orientation outliers and filled from their neighbours
    max_smoothing_deg : the largest angle the SO(3) filter turned a window's orientation
        (outliers' fills not counted); 0 with ``orientation_sigma = 0``
    narrowed_windows : windows where the adaptive filter took a sigma below
        ``orientation_sigma`` (the hand turning)
    """

    windows_without_orientation: int
    outlier_windows: int = 0
    max_smoothing_deg: float = 0.0
    narrowed_windows: int = 0


@dataclass(frozen=True)
class WindowOrientation:
    """Stage 5's output for K windows, M of them with an orientation.

    Attributes
    ----------
    quat_xyzw : (M, 4) float64, the orientation of each window that has one, after outliers
        and smoothing, hemisphere-continuous
    valid : (K,) bool, the windows that have one
    outlier : (K,) bool, flagged as an orientation outlier (its orientation is its neighbours')
    spread_deg : (K,) float64, RMS angle between the kept records' rotations and the window's
        own orientation (before outliers and smoothing); NaN without an orientation
    """

    quat_xyzw: np.ndarray
    valid: np.ndarray
    outlier: np.ndarray
    spread_deg: np.ndarray


def hand_frame(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices R = [n o a] from wrist, hand and thumb.

    Parameters
    ----------
    points_m : (K, 3, 3) ``[window, point, axis]``, points wrist, hand, thumb, robot frame

    Returns
    -------
    R : (K, 3, 3) float64, columns n, o, a; identity where undefined
    valid : (K,) bool, false where a point is non-finite, WH has zero length or WT is
        parallel to WH (no orientation)
    """
    wh = points_m[:, 1] - points_m[:, 0]
    wt = points_m[:, 2] - points_m[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        a = wh / np.linalg.norm(wh, axis=1, keepdims=True)
        n = np.cross(a, wt)
        n_len = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / n_len
    # a and n are orthonormal, so a x n is already unit; its norm would be 1 up to rounding
    o = np.cross(a, n)
    R = np.stack([n, o, a], axis=2)
    valid = np.isfinite(R).all(axis=(1, 2)) & (n_len[:, 0] > 1e-12)
    R[~valid] = np.eye(3)
    return R, valid


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(K, 4) unit quaternions, order x, y, z, w, of (K, 3, 3) rotation matrices; sign-correct.

    Shepperd's method: per matrix, solve from the largest of 1 + trace and 1 + 2 R_ii - trace
    (that component is at least 1/2, so nothing cancels), then take the others from the
    off-diagonal sums and differences, which carry the signs eq. 3.16-3.19 throw away.
    """
    R = np.asarray(R, np.float64)
    k = len(R)
    if k == 0:
        return np.zeros((0, 4))
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    trace = r00 + r11 + r22
    # 4 q_i^2 for i = x, y, z, w
    four_sq = np.stack([1 + 2 * r00 - trace, 1 + 2 * r11 - trace, 1 + 2 * r22 - trace, 1 + trace], axis=1)
    big = np.argmax(four_sq, axis=1)
    s = 2.0 * np.sqrt(four_sq[np.arange(k), big])  # 4 |q_big|
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    # rows: the four numerators of (x, y, z, w) for each choice of the big component
    num = np.stack([
        np.stack([s * s / 4, s01, s02, d21], axis=1),  # x largest
        np.stack([s01, s * s / 4, s12, d02], axis=1),  # y largest
        np.stack([s02, s12, s * s / 4, d10], axis=1),  # z largest
        np.stack([d21, d02, d10, s * s / 4], axis=1),  # w largest
    ], axis=1)  # fmt: skip
    q = num[np.arange(k), big] / s[:, None]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def hemisphere_continuous(quat_xyzw: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions have a non-negative dot product and the first
    has w >= 0. (K, 4) -> (K, 4); each row is the same rotation as before."""
    q = np.asarray(quat_xyzw, np.float64)
    if len(q) == 0:
        return q.copy()
    step = np.sign((q[1:] * q[:-1]).sum(axis=1))
    step[step == 0] = 1.0
    flips = np.cumprod(np.concatenate([[1.0 if q[0, 3] >= 0 else -1.0], step]))
    return q * flips[:, None]


def orientation(median_points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, OrientationStats]:
    """Stage 5: one quaternion per window from its median W, H, T.

    Parameters
    ----------
    median_points_m : (K, 3, 3) ``[window, point, axis]``, NaN rows for windows without records

    Returns
    -------
    quat_xyzw : (M, 4) for the M windows with an orientation, hemisphere-continuous
    valid : (K,) bool, the windows that have one
    stats : :class:`OrientationStats`
    """
    R, valid = hand_frame(median_points_m)
    q = hemisphere_continuous(matrix_to_quat_xyzw(R[valid]))
    had_records = np.isfinite(median_points_m).all(axis=(1, 2))
    return q, valid, OrientationStats(int((had_records & ~valid).sum()))


# ------------------------------------------------------------------ beyond the thesis (6b)


def angle_deg(qa_xyzw: np.ndarray, qb_xyzw: np.ndarray) -> np.ndarray:
    """(...,) rotation angle in degrees between unit quaternions (..., 4), either sign.

    ``4 atan2(|a - b|, |a + b|)`` with b in a's hemisphere: exact near 0 and near 180 deg,
    where ``2 acos |a . b|`` loses half its digits.
    """
    qa, qb = np.asarray(qa_xyzw, np.float64), np.asarray(qb_xyzw, np.float64)
    qb = np.where((qa * qb).sum(axis=-1, keepdims=True) < 0, -qb, qb)
    d, s = qa - qb, qa + qb
    return np.degrees(4 * np.arctan2(np.sqrt((d * d).sum(axis=-1)), np.sqrt((s * s).sum(axis=-1))))


def record_frames(points_pam: np.ndarray) -> np.ndarray:
    """Each record's own R = [n o a], in the layout the cleaning keeps records in.

    Parameters
    ----------
    points_pam : (3, 3, N) ``[point, axis, record]``, points wrist, hand, thumb, robot frame

    Returns
    -------
    (3, 3, N) float64 ``[column, axis, record]``, columns n, o, a; NaN where undefined (a
    record the cosine rule keeps always has one). The same numbers as :func:`hand_frame`,
    computed on contiguous rows of N.
    """
    w, h, t = np.asarray(points_pam, np.float64)
    wh, wt = h - w, t - w
    with np.errstate(invalid="ignore", divide="ignore"):
        a = wh / np.sqrt(wh[0] * wh[0] + wh[1] * wh[1] + wh[2] * wh[2])
        n = np.stack([a[1] * wt[2] - a[2] * wt[1], a[2] * wt[0] - a[0] * wt[2], a[0] * wt[1] - a[1] * wt[0]])
        n /= np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    o = np.stack([a[1] * n[2] - a[2] * n[1], a[2] * n[0] - a[0] * n[2], a[0] * n[1] - a[1] * n[0]])
    return np.stack([n, o, a])


def frames_to_quat_xyzw(record_R: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions of (3, 3, N) ``[column, axis, record]`` rotations (:func:`record_frames`)."""
    return matrix_to_quat_xyzw(np.transpose(record_R, (2, 1, 0)))


def _group_sum(group: np.ndarray, values: np.ndarray, n_groups: int) -> np.ndarray:
    """(G, C) sums of the rows of ``values`` (N, C) per group (N,)."""
    return np.stack([np.bincount(group, values[:, c], n_groups) for c in range(values.shape[1])], axis=1)


def mean_rotation(quat_xyzw: np.ndarray, group: np.ndarray, n_groups: int, anchor_xyzw: np.ndarray) -> np.ndarray:
    """Robust mean rotation of each group of records.

    Parameters
    ----------
    quat_xyzw : (N, 4) unit quaternions of N records
    group : (N,) int64 group (window) of each record
    n_groups : G
    anchor_xyzw : (G, 4) a rotation near each group's, which picks the records' hemisphere

    Returns
    -------
    (G, 4) unit quaternions, NaN for groups without records. The chordal mean (normalised sum
    of same-hemisphere quaternions), reweighted :data:`ROBUST_ITERATIONS` times by
    1 / max(angle to the mean, :data:`ROBUST_FLOOR_DEG`): a few records far off pull little.
    """
    q = np.asarray(quat_xyzw, np.float64)
    q = np.where((q * anchor_xyzw[group]).sum(axis=1, keepdims=True) < 0, -q, q)
    w = np.ones(len(q))
    for it in range(ROBUST_ITERATIONS + 1):
        total = _group_sum(group, q * w[:, None], n_groups)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = total / np.linalg.norm(total, axis=1, keepdims=True)
        if it < ROBUST_ITERATIONS:
            w = 1.0 / np.maximum(angle_deg(q, mean[group]), ROBUST_FLOOR_DEG)
    return mean


def angular_spread_deg(record_R: np.ndarray, group: np.ndarray, window_R: np.ndarray) -> np.ndarray:
    """(G,) RMS angle, degrees, between records' rotations and their group's rotation.

    Parameters
    ----------
    record_R : (3, 3, N) ``[column, axis, record]`` the records' R (:func:`record_frames`)
    group : (N,) int64 the group (window) of each
    window_R : (G, 3, 3) each group's rotation (columns n, o, a); NaN for a group without one

    The angle of R_k^T R_i from its trace, ``acos((tr - 1) / 2)``: imprecise only within a
    fraction of a degree of 0, far below the tens of degrees a window of Kinect records spreads.
    NaN for a group without records or rotation.
    """
    n_groups = len(window_R)
    count = np.bincount(group, minlength=n_groups)
    Rk = np.take(np.transpose(window_R, (2, 1, 0)), group, axis=2)  # (3, 3, N) like record_R
    trace = (Rk * record_R).sum(axis=(0, 1))
    a = np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.degrees(np.sqrt(np.bincount(group, a * a, n_groups) / count))


def _dense(quat_xyzw: np.ndarray, index: np.ndarray, pad: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M quaternions at window ``index`` (M,) laid out on every window from the first minus
    ``pad`` to the last plus ``pad``: (S, 4) quaternions (0 where none), (S,) presence, and the
    row of each of the M."""
    rows = np.asarray(index, np.int64) - int(index[0]) + pad
    span = int(rows[-1]) + 1 + pad
    dense = np.zeros((span, 4))
    dense[rows] = quat_xyzw
    present = np.zeros(span, bool)
    present[rows] = True
    return dense, present, rows


def outlier_windows(quat_xyzw: np.ndarray, index: np.ndarray, threshold_deg: float) -> np.ndarray:
    """(M,) bool: orientation outliers among M windows (a Hampel filter on SO(3)).

    Parameters
    ----------
    quat_xyzw : (M, 4) the windows' orientations, any signs
    index : (M,) int64 their window indices, increasing
    threshold_deg : a window is an outlier when it is farther than this from its
        neighbourhood's median; 0 flags none

    The neighbourhood of window k is every window with an orientation within
    :data:`OUTLIER_RADIUS_WINDOWS` of k, itself included; one of fewer than 3 windows judges
    nothing (:func:`_hampel_pass`). A run of bad windows can outvote its good neighbours, so
    the check is repeated (at most :data:`OUTLIER_PASSES` times) on the orientations with the
    windows flagged so far filled from their neighbours (:func:`fill_from_neighbours`): the
    run is eaten from its edges inwards.
    """
    m = len(quat_xyzw)
    bad = np.zeros(m, bool)
    if threshold_deg <= 0 or m < 3:
        return bad
    check = np.arange(m)
    for _ in range(OUTLIER_PASSES):
        far = _hampel_pass(fill_from_neighbours(quat_xyzw, index, bad), index, threshold_deg, check)
        new = check[far & ~bad[check]]
        if not len(new):
            break
        bad[new] = True
        # only the windows near a new flag see a different neighbourhood next time
        flagged = np.zeros(int(index[-1] - index[0]) + 1)
        flagged[index[new] - index[0]] = 1.0
        near = correlate1d(flagged, np.ones(2 * OUTLIER_RADIUS_WINDOWS + 1), mode="constant")[index - index[0]]
        check = np.flatnonzero((near > 0) & ~bad)
    return bad


def _hampel_pass(quat_xyzw: np.ndarray, index: np.ndarray, threshold_deg: float, check: np.ndarray) -> np.ndarray:
    """One pass of :func:`outlier_windows` over the windows ``check`` (C,) (positions in the
    M): which of them lie farther than the threshold from their neighbourhood's median. The
    median: the member nearest all others (largest sum of |q_i . q_j|, a medoid) picks the
    hemisphere, then the per-component median of the aligned members, normalised."""
    m = len(check)
    r = OUTLIER_RADIUS_WINDOWS
    dense, present, rows = _dense(quat_xyzw, index, r)
    rows = rows[check]
    taps = np.arange(-r, r + 1)
    members = dense[rows[:, None] + taps]  # (M, 2r+1, 4)
    here = present[rows[:, None] + taps]  # (M, 2r+1)
    closeness = np.abs(np.einsum("mic,mjc->mij", members, members)) * here[:, None, :]
    medoid = members[np.arange(m), np.argmax(np.where(here, closeness.sum(axis=2), -1.0), axis=1)]
    aligned = np.where((members * medoid[:, None]).sum(axis=2, keepdims=True) < 0, -members, members)
    aligned[~here] = np.inf  # sorts last: the c present members come first
    aligned.sort(axis=1)
    c = here.sum(axis=1)
    mid = lambda i: np.take_along_axis(aligned, np.maximum(i, 0)[:, None, None], axis=1)[:, 0]
    median = 0.5 * (mid((c - 1) // 2) + mid(c // 2))
    median /= np.linalg.norm(median, axis=1, keepdims=True)
    return (c >= 3) & (angle_deg(quat_xyzw[check], median) > threshold_deg)


def slerp(qa_xyzw: np.ndarray, qb_xyzw: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(M, 4) the rotations a fraction ``t`` (M,) of the way from (M, 4) a to b, on the
    shorter arc; t = 0 gives a, t = 1 gives b (up to sign)."""
    qa, qb = np.asarray(qa_xyzw, np.float64), np.asarray(qb_xyzw, np.float64)
    qb = np.where((qa * qb).sum(axis=1, keepdims=True) < 0, -qb, qb)
    omega = np.radians(angle_deg(qa, qb)) / 2  # the arc on the unit sphere of quaternions
    t = np.asarray(t, np.float64)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sin(omega)[:, None]
        out = np.where(s > 1e-9, (np.sin((1 - t) * omega[:, None]) * qa + np.sin(t * omega[:, None]) * qb) / s, qa)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def fill_from_neighbours(quat_xyzw: np.ndarray, index: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """(M, 4): each ``bad`` window's orientation replaced by the slerp, at its window index,
    between the nearest good windows before and after it (the nearest one where it has only
    one); good windows unchanged, and everything as is when no window is good."""
    q = np.asarray(quat_xyzw, np.float64).copy()
    good = ~np.asarray(bad, bool)
    if good.all() or not good.any():
        return q
    pos = np.arange(len(q))
    before = np.maximum.accumulate(np.where(good, pos, -1))
    after = np.minimum.accumulate(np.where(good, pos, len(q))[::-1])[::-1]
    b = np.flatnonzero(~good)
    lo, hi = before[b], after[b]
    lo_ok, hi_ok = lo >= 0, hi < len(q)
    lo, hi = np.where(lo_ok, lo, hi), np.where(hi_ok, hi, lo)
    span = (index[hi] - index[lo]).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(span > 0, (index[b] - index[lo]) / span, 0.0)
    q[b] = slerp(q[lo], q[hi], t)
    return q


def _kernel_sums(
    q: np.ndarray, index: np.ndarray, sigma_windows: float, weight: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per window, over the windows within 4 sigma (kernel g = exp(-d^2 / 2 sigma^2) of the
    index distance d): the sums of g w q (M, 4), of g w (M,) and of g^2 w (M,)."""
    r = int(np.ceil(4 * sigma_windows))
    g = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_windows) ** 2)
    dense, _, rows = _dense(q, index, 0)
    w = np.zeros(len(dense))
    w[rows] = weight
    # one correlation along the windows per column: w q (4), w with g, w with g^2
    cols = np.column_stack([dense * w[:, None], w, w])
    out = np.empty_like(cols)
    correlate1d(cols[:, :5], g, axis=0, output=out[:, :5], mode="constant")
    correlate1d(cols[:, 5], g * g, output=out[:, 5], mode="constant")
    out = out[rows]
    return out[:, :4], out[:, 4], out[:, 5]


def gaussian_so3(quat_xyzw: np.ndarray, index: np.ndarray, sigma_windows: float, weight: np.ndarray) -> np.ndarray:
    """(M, 4) Gaussian filter along time on SO(3).

    Parameters
    ----------
    quat_xyzw : (M, 4) the windows' orientations, any signs
    index : (M,) int64 their window indices, increasing: the kernel is exp(-d^2 / 2 sigma^2)
        over the index distance d, so the windows of a gap are missing neighbours, not
        skipped ones
    sigma_windows : sigma in windows; 0 returns the input
    weight : (M,) non-negative weight of each window (:func:`window_weights`; 0 for an outlier)

    Each output is the weighted sum of the hemisphere-continuous quaternions within 4 sigma,
    normalised: the chordal mean, so a constant rotation comes out unchanged and a sequence
    through 180 deg (w crossing 0) does not flip. A window whose neighbourhood has no weight
    keeps its own orientation.
    """
    return hemisphere_continuous(_gaussian(hemisphere_continuous(quat_xyzw), index, sigma_windows, weight)[0])


def _gaussian(
    q: np.ndarray, index: np.ndarray, sigma_windows: float, weight: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`gaussian_so3` of hemisphere-continuous ``q`` (signs of the output as they come),
    and the standard error (M,) of each estimate in the units of ``weight ** -0.5``, when a
    window of weight w has variance 1 / w (NaN where no weight)."""
    if sigma_windows <= 0 or len(q) < 2:
        with np.errstate(divide="ignore"):
            return q, np.sqrt(1.0 / np.asarray(weight, np.float64))
    total, mass, square = _kernel_sums(q, index, sigma_windows, weight)
    norm = np.sqrt((total * total).sum(axis=1))[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 1e-12, total / norm, q), np.sqrt(square) / mass


def adaptive_so3(
    quat_xyzw: np.ndarray, index: np.ndarray, sigma_windows: float, weight: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian filter on SO(3) whose sigma adapts per window: wide where the hand holds its
    orientation, narrow where it turns.

    Every window is filtered with each sigma of :data:`ADAPTIVE_LADDER` times
    ``sigma_windows`` (:func:`gaussian_so3`); each estimate has a standard error, from the
    weights taken as inverse variances (degrees^-2, :func:`window_weights`). A window keeps
    the widest sigma whose estimate, and every narrower one's, lies within
    :data:`ADAPTIVE_AGREEMENT` times the summed standard errors of every narrower estimate
    (Lepski's method, the intersection of confidence intervals): a wider filter that starts to
    round off a turn moves away from the narrow ones faster than their noise explains.

    Returns (M, 4) quaternions, hemisphere-continuous, and (M,) the sigma each window got.
    """
    q = hemisphere_continuous(quat_xyzw)
    sigmas = np.asarray(ADAPTIVE_LADDER) * sigma_windows
    if sigma_windows <= 0 or len(q) < 2:
        return q, np.zeros(len(q))
    est, se = zip(*(_gaussian(q, index, s, weight) for s in sigmas), strict=True)
    choice = np.zeros(len(q), np.int64)
    alive = np.ones(len(q), bool)
    for j in range(1, len(sigmas)):
        for i in range(j):
            # angle <= limit  <=>  |q_i . q_j| >= cos(limit / 2), limits past 360 deg always pass
            limit = np.radians(np.minimum(ADAPTIVE_AGREEMENT * (se[i] + se[j]), 360.0))
            with np.errstate(invalid="ignore"):
                alive &= np.abs((est[j] * est[i]).sum(axis=1)) >= np.cos(limit / 2) - 1e-12
        choice[alive] = j
    out = np.stack(est)[choice, np.arange(len(q))]
    return hemisphere_continuous(out), sigmas[choice]


def window_weights(kept: np.ndarray, spread_deg: np.ndarray) -> np.ndarray:
    """(M,) the smoothing's weight of each window, an inverse variance in deg^-2:
    kept records / max(spread, the take's median spread, :data:`SPREAD_FLOOR_DEG`)^2.

    The mean of n records scattered by s degrees is uncertain by about s / sqrt(n). The take's
    median spread as a floor keeps a window whose few records happen to agree from
    outweighing its neighbours, so only windows that scatter more than is usual for the take
    (an Inferred thumb, a burst) count for less; the fixed floor keeps a take with almost no
    jitter from weighting its still windows millions of times over the ones in a turn, whose
    records spread by the turn itself.
    """
    s = np.asarray(spread_deg, np.float64)
    finite = np.isfinite(s)
    floor = max(float(np.median(s[finite])) if finite.any() else 0.0, SPREAD_FLOOR_DEG)
    return np.asarray(kept, np.float64) / np.maximum(np.where(finite, s, floor), floor) ** 2


Source = Literal["medians", "points", "rotations"]


def window_orientation(
    points_m: np.ndarray,
    record_R: np.ndarray,
    record_window: np.ndarray,
    kept: np.ndarray,
    *,
    source: Source,
    sigma_windows: float,
    outlier_deg: float,
    adaptive: bool = True,
) -> tuple[WindowOrientation, OrientationStats]:
    """Stage 5 with outliers and smoothing: one orientation per window that has one.

    Parameters
    ----------
    points_m : (K, 3, 3) ``[window, point, axis]`` the windows' W, H, T: their medians
        (``medians``; with ``rotations`` they pick the records' hemisphere) or robust means
        (``points``); NaN rows for windows without records
    record_R : (3, 3, N) ``[column, axis, record]`` the kept records' own R (:func:`record_frames`)
    record_window : (N,) int64 the window of each, ascending
    kept : (K,) int64 kept records per window
    source, sigma_windows, outlier_deg, adaptive : ``[clean] orientation_source``,
        ``orientation_sigma``, ``orientation_outlier_deg`` and ``orientation_adaptive``

    Returns
    -------
    :class:`WindowOrientation` and :class:`OrientationStats`
    """
    k = len(points_m)
    R, valid = hand_frame(points_m)
    own = np.full((k, 4), np.nan)
    own[valid] = matrix_to_quat_xyzw(R[valid])
    if source == "rotations":
        # every kept record has a rotation (the cosine rule keeps no thumb on the wrist-hand
        # line); a window whose medians give none is anchored at its first record instead
        record_quat = frames_to_quat_xyzw(record_R)
        first = np.full(k, -1)
        first[record_window[::-1]] = np.arange(len(record_window))[::-1]
        anchor = np.where(valid[:, None], own, np.where(first[:, None] >= 0, record_quat[first], 1.0))
        own = mean_rotation(record_quat, record_window, k, anchor)
        valid = kept > 0
        R = np.full((k, 3, 3), np.nan)
        R[valid] = Rotation.from_quat(own[valid]).as_matrix()
    spread = angular_spread_deg(record_R, record_window, np.where(valid[:, None, None], R, np.nan))
    index = np.flatnonzero(valid)
    q = own[valid]
    outlier = np.zeros(k, bool)
    moved = np.zeros(0)
    narrowed = 0
    if len(q):
        bad = outlier_windows(q, index, outlier_deg)
        outlier[index] = bad
        q = hemisphere_continuous(fill_from_neighbours(q, index, bad))
        if sigma_windows > 0:
            weight = np.where(bad, 0.0, window_weights(kept[index], spread[index]))
            if adaptive:
                smooth, sigma = adaptive_so3(q, index, sigma_windows, weight)
                narrowed = int((sigma < sigma_windows).sum())
            else:
                smooth = gaussian_so3(q, index, sigma_windows, weight)
            moved, q = angle_deg(smooth, q)[~bad], smooth
    stats = OrientationStats(
        windows_without_orientation=int(((kept > 0) & ~valid).sum()),
        outlier_windows=int(outlier.sum()),
        max_smoothing_deg=float(moved.max()) if moved.size else 0.0,
        narrowed_windows=narrowed,
    )
    return WindowOrientation(q, valid, outlier, spread), stats
