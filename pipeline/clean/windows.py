"""Stages 2-4: windows, the cosine filter, and per-window medians and statistics.

Records are grouped by device time into windows ``[t0 + k*w, t0 + (k+1)*w)``, t0 the first
frame's stamp (docs/method.md, step 2), every window from the first record's to the last's; a take
with more than ``MAX_GAP_S`` (60 s) between two frames is refused, so the windows a take can
ask for are bounded by its records. A record is discarded when cos(WT, WH) > ``cosine_max``,
when W, H or T is non-finite, when WH or WT has zero length (step 3), or, with
``reject_not_tracked`` (``reject_inferred``), when a joint it uses (SpineBase, W, H, T) is
NotTracked (NotTracked or Inferred). Per window and coordinate, the median,
range (max - min) and population std are taken over the kept records (step 4).

Everything is one pass of array operations over all records: an integer window index, one
stable sort by it, and one (windows, coordinates, records-per-window) block padded with
+inf whose row sums give means and stds and whose row-wise sort gives min, max and median.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.clean.frames import ArmRecords, TakeError
from demoreel.pipeline.config import CleanConfig
from demoreel.pipeline.contents import AXES, POINTS, Histogram, WindowStats
from demoreel.schemas.arrays import MAX_GAP_S, NS
from demoreel.schemas.layouts import INFERRED, NOT_TRACKED

# Why a record was discarded, or not: one code per record (:func:`record_verdicts`); a frame
# of another body than the take's (:func:`demoreel.schemas.take.first_body`) is no record.
KEPT, COSINE, UNDEFINED, TRACKING_STATE, OTHER_BODY = 0, 1, 2, 3, 4
VERDICTS: tuple[str, ...] = ("kept", "cosine", "undefined", "tracking_state", "other_body")


@dataclass(frozen=True)
class CleanStats:
    """Stages 2-4's counts.

    Attributes
    ----------
    windows : K, from the first record's window to the last's
    windows_without_records_kept : windows where every record was discarded (or none fell)
    records_in : records the stage saw
    records_discarded : by any rule
    discarded_by_cosine : by the cosine rule, a non-finite point or a zero-length WH/WT (a
        record both rules reject counts here)
    discarded_by_tracking_state : by ``reject_not_tracked`` / ``reject_inferred`` alone
    """

    windows: int
    windows_without_records_kept: int
    records_in: int
    records_discarded: int
    discarded_by_cosine: int
    discarded_by_tracking_state: int


@dataclass(frozen=True)
class Windows:
    """Assignment of N records to K windows.

    Attributes
    ----------
    index : (N,) int64, window of each record
    t0_ns : stamp of the first frame
    window_ns : window length, ns
    count : K, number of windows (the last one holds the last record)
    """

    index: np.ndarray
    t0_ns: int
    window_ns: int
    count: int

    def start_ns(self) -> np.ndarray:
        return self.t0_ns + np.arange(self.count, dtype=np.int64) * self.window_ns

    def centre_ns(self) -> np.ndarray:
        """(K,) int64 window centres ``t0 + (k + 1/2) w`` (rounded down to the ns)."""
        return self.t0_ns + (2 * np.arange(self.count, dtype=np.int64) + 1) * self.window_ns // 2


@dataclass(frozen=True)
class WindowedArm:
    """Output of stages 2-4.

    Attributes
    ----------
    windows : the record-to-window assignment
    stats : per-window statistics; ``has_pose`` here means "some record kept", and the
        orientation fields are stage 5's to fill (no outlier, NaN spread)
    median_m : (K, 3, 3) float64 median per ``[window, point, axis]``, NaN where nothing kept
    keep : (N,) bool, the records that passed the filters
    kept : those records, grouped by window (:class:`KeptRecords`)
    """

    windows: Windows
    stats: WindowStats
    median_m: np.ndarray
    keep: np.ndarray
    kept: KeptRecords


def window_ns_of(window_s: float) -> int:
    """A window's length in integer nanoseconds (every window boundary is computed from it)."""
    return int(round(window_s * 1e9))


def window_index(stamp_ns: np.ndarray, window_s: float) -> np.ndarray:
    """(N,) int64 window ``k`` of each stamp: ``(stamp - t0) // window``, t0 the first stamp
    (negative for a stamp before the first frame's)."""
    st = np.asarray(stamp_ns, np.int64)
    return (st - st[0]) // window_ns_of(window_s)


def assign_windows(stamp_ns: np.ndarray, window_s: float, t0_ns: int | None = None) -> Windows:
    """Window index of every record; ``TakeError`` if the take is shorter than one window or
    a stamp precedes the first frame's.

    ``t0_ns``: where window 0 starts, for records that are a stretch of a longer take (the
    live view's recent windows: ``t0 + j * window`` of the take's own t0, so that the windows
    fall where the whole take's do); None is the first stamp, and only then is the span checked.
    """
    st = np.asarray(stamp_ns, np.int64)
    window_ns = window_ns_of(window_s)
    t0 = int(st[0]) if t0_ns is None else int(t0_ns)
    rel = st - t0
    if (rel < 0).any():
        bad = int(np.flatnonzero(rel < 0)[0])
        raise TakeError(f"frame {bad}", "device time precedes the first frame's")
    # every window from the first record's to the last's is a message, empty ones included:
    # bounding the gaps bounds the windows by the records (at most MAX_GAP_S / window_s + 1 each)
    long = np.flatnonzero(np.diff(st) > round(MAX_GAP_S * NS))
    if len(long):
        i = int(long[0])
        gap = (int(st[i + 1]) - int(st[i])) / NS
        raise TakeError(
            f"frame {i + 1}",
            f"a gap of {duration_text(gap)} at {(int(st[i]) - t0) / NS:.3f} s (more than {MAX_GAP_S:g} s between "
            "frames): the take holds two recordings; split it",
        )
    # The span of N frames is N frame periods: 15 frames at 30 Hz fill one 0.5 s window
    # (half a period of slack for stamps rounded to the ns).
    period = (int(st[-1]) - int(st[0])) // (len(st) - 1) if len(st) > 1 else 0  # mean frame period
    span = int(rel.max()) + period
    if t0_ns is None and span < window_ns - period // 2:
        raise TakeError("/skeleton", f"the take spans {span / 1e9:.3f} s, shorter than one window ({window_s} s)")
    index = rel // window_ns
    return Windows(index, t0, window_ns, int(index.max()) + 1)


def duration_text(seconds: float) -> str:
    """A duration in words: ``75.2 s``, ``12 min 5 s``, ``2 h 59 min``, ``41 days``."""
    if seconds < 600:
        return f"{seconds:.1f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60)} s"
    if seconds < 4 * 86_400:
        return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60)} min"
    return f"{seconds / 86_400:.0f} days"


def cosine_keep(points_m: np.ndarray, cosine_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Records that pass the cosine filter (eq. 3.9-3.10).

    Parameters
    ----------
    points_m : (N, 3, 3) ``[record, point, axis]``, points wrist, hand, thumb (any frame: the
        cosine is frame independent)
    cosine_max : discard when cos(WT, WH) exceeds it

    Returns
    -------
    keep : (N,) bool
    cosine : (N,) float64, NaN where undefined (non-finite point or zero-length vector)
    """
    # (point, axis, record) layout: contiguous arithmetic per coordinate; no copy when the
    # records come from pipeline.frames, which stores them that way
    w, h, t = np.ascontiguousarray(np.moveaxis(points_m, 0, 2))
    wh, wt = h - w, t - w
    norm = np.sqrt((wh[0] * wh[0] + wh[1] * wh[1] + wh[2] * wh[2]) * (wt[0] * wt[0] + wt[1] * wt[1] + wt[2] * wt[2]))
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = (wh[0] * wt[0] + wh[1] * wt[1] + wh[2] * wt[2]) / norm
    cosine[~(norm > 0)] = np.nan
    return np.isfinite(cosine) & (cosine <= cosine_max), cosine


def min_tracking_state(config: CleanConfig) -> int:
    """The lowest tracking state a kept record's SpineBase, wrist, hand and thumb may have:
    Tracked with ``reject_inferred``, Inferred with ``reject_not_tracked``, else any."""
    return INFERRED + 1 if config.reject_inferred else NOT_TRACKED + 1 if config.reject_not_tracked else 0


def record_verdicts(arm: ArmRecords, config: CleanConfig) -> tuple[np.ndarray, np.ndarray]:
    """Stage 3: why each record is discarded, or not (the one place the rules are written).

    Returns
    -------
    verdict : (N,) uint8, :data:`KEPT`, :data:`COSINE` (cos(WT, WH) > ``cosine_max``),
        :data:`UNDEFINED` (a non-finite point, or WH or WT of zero length) or
        :data:`TRACKING_STATE` (the cosine passes, but a joint it uses is tracked worse than
        :func:`min_tracking_state` allows)
    cosine : (N,) float64 cos(WT, WH), NaN where undefined
    """
    keep, cosine = cosine_keep(arm.points_robot_m, config.cosine_max)
    verdict = np.where(keep, KEPT, np.where(np.isfinite(cosine), COSINE, UNDEFINED)).astype(np.uint8)
    verdict[keep & (arm.min_state < min_tracking_state(config))] = TRACKING_STATE
    return verdict, cosine


def grouped_stats(group: np.ndarray, values: np.ndarray, n_groups: int) -> tuple[np.ndarray, ...]:
    """Median, range, population std and count per group of rows.

    Parameters
    ----------
    group : (M,) int64 group of each row, sorted ascending
    values : (M, C) finite float64
    n_groups : G

    Returns
    -------
    median, range, std : (G, C) float64, NaN for groups without rows
    count : (G,) int64
    """
    m, c = values.shape
    count = np.bincount(group, minlength=n_groups)
    if m == 0:
        nan = np.full((n_groups, c), np.nan)
        return nan, nan.copy(), nan.copy(), count
    start = np.cumsum(count) - count
    vt = np.ascontiguousarray(values.T)  # (C, M): no copy for clean_windows' input
    # sums over each group's run of rows (group is sorted); two passes for a stable std
    nonempty = np.flatnonzero(count)
    runs, n_run = start[nonempty], count[nonempty]
    mean_run = np.add.reduceat(vt, runs, axis=1) / n_run
    dev = vt - np.repeat(mean_run, n_run, axis=1)
    dev *= dev
    std = np.full((c, n_groups), np.nan)
    std[:, nonempty] = np.sqrt(np.add.reduceat(dev, runs, axis=1) / n_run)
    lo, hi, first, last = _order_statistics(vt, group, start, count, nonempty)
    median, rng = (np.full((c, n_groups), np.nan) for _ in range(2))
    median[:, nonempty] = 0.5 * (lo + hi)
    rng[:, nonempty] = last - first
    return median.T, rng.T, std.T, count


def _order_statistics(
    vt: np.ndarray, group: np.ndarray, start: np.ndarray, count: np.ndarray, nonempty: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Per column and non-empty group (``vt`` (C, M), groups sorted): the two middle values
    (the lower and upper median), the minimum and the maximum, each (C, G).

    A padded block (non-empty groups x the largest group, +inf padding sorting last) sorted
    along its contiguous last axis, when it is at most a few times the values' size, as it is
    for a tracker's takes; else, for a file packing thousands of records into a few windows,
    one stable sort of each column by group and value: the memory stays proportional to the
    records either way, and both pick the same elements."""
    c, m = vt.shape
    n = count[nonempty]
    width = int(n.max())
    if len(nonempty) * width <= 4 * m + 1024:
        dense = np.full(len(count), -1)
        dense[nonempty] = np.arange(len(nonempty))
        rank = np.arange(m) - start[group]
        block = np.full((c, len(nonempty), width), np.inf)
        block[:, dense[group], rank] = vt
        block.sort(axis=2)
        at = lambda pos: np.take_along_axis(block, np.broadcast_to(pos[None, :, None], (c, len(n), 1)), 2)[..., 0]
        return at((n - 1) // 2), at(n // 2), block[:, :, 0], at(n - 1)
    order = np.lexsort((vt, np.broadcast_to(group, vt.shape)), axis=-1)
    ranked = np.take_along_axis(vt, order, axis=1)
    s = start[nonempty]
    return ranked[:, s + (n - 1) // 2], ranked[:, s + n // 2], ranked[:, s], ranked[:, s + n - 1]


def clean_windows(arm: ArmRecords, config: CleanConfig, *, t0_ns: int | None = None) -> tuple[WindowedArm, CleanStats]:
    """Stages 2-4 on one take's arm records: windows, :func:`record_verdicts`, and per window
    the median, range and std of the kept records (``t0_ns``: see :func:`assign_windows`)."""
    win = assign_windows(arm.stamp_ns, config.window_s, t0_ns)
    verdict, _ = record_verdicts(arm, config)
    keep = verdict == KEPT
    rows = np.flatnonzero(keep)  # np.take of row numbers: far cheaper than a boolean mask
    if not (np.diff(win.index) >= 0).all():  # stamps out of order: group by a stable sort
        rows = rows[np.argsort(win.index[rows], kind="stable")]
    k = win.count
    coords = np.ascontiguousarray(np.moveaxis(arm.points_robot_m, 0, 2)).reshape(9, -1)  # no copy from frames
    kept = KeptRecords(win.index[rows], np.take(coords, rows, axis=1).reshape(3, 3, -1))
    median, rng, std, kept_count = grouped_stats(kept.window, kept.points_m.reshape(9, -1).T, k)
    records_in = np.bincount(win.index, minlength=k)
    discarded = records_in - kept_count
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = (discarded / records_in).astype(np.float32)
    start = win.start_ns()
    ws = WindowStats(
        index=np.arange(k, dtype=np.int64),
        stamp_ns=win.centre_ns(),
        start_ns=start,
        end_ns=start + win.window_ns,
        records_in=records_in,
        records_discarded=discarded,
        discarded_fraction=fraction,
        has_pose=kept_count > 0,
        range_m=rng.reshape(k, 3, 3),
        std_m=std.reshape(k, 3, 3),
        orientation_outlier=np.zeros(k, bool),
        orientation_spread_deg=np.full(k, np.nan),
    )
    by_state = int((verdict == TRACKING_STATE).sum())
    stats = CleanStats(
        windows=k,
        windows_without_records_kept=int((kept_count == 0).sum()),
        records_in=len(arm),
        records_discarded=int(len(arm) - len(rows)),
        discarded_by_cosine=int(len(arm) - len(rows)) - by_state,
        discarded_by_tracking_state=by_state,
    )
    return WindowedArm(win, ws, median.reshape(k, 3, 3), keep, kept), stats


# Huber's constant, in units of a window's RMS distance of a point from its median: records
# closer count fully, farther ones with weight HUBER_K * rms / distance.
HUBER_K = 1.5


@dataclass(frozen=True)
class KeptRecords:
    """The M records the filters kept, in the (point, axis, record) layout of the cleaning.

    Attributes
    ----------
    window : (M,) int64, window of each, ascending
    points_m : (3, 3, M) float64 ``[point, axis, record]``, wrist, hand, thumb, robot frame
    """

    window: np.ndarray
    points_m: np.ndarray


def window_means(kept: KeptRecords, win: WindowedArm) -> np.ndarray:
    """(K, 3, 3) robust mean per ``[window, point, axis]`` of the kept records, NaN where none.

    One Huber step from the median: a kept record's point at distance d from the window's
    median of that point (metres, 3D) has weight ``min(1, HUBER_K * s / d)``, s the window's
    RMS distance of that point (from its per-axis population std). A single spike moves the
    mean little, yet the mean uses the records the median throws away; the orientation uses
    it with ``orientation_source = "points"``.
    """
    k, g = win.windows.count, kept.window
    out = np.empty((k, 3, 3))
    for p in range(3):
        dev = kept.points_m[p] - np.take(win.median_m[:, p].T, g, axis=1)  # (3, M)
        dist = np.sqrt((dev * dev).sum(axis=0))
        scale = HUBER_K * np.sqrt((win.stats.std_m[:, p] ** 2).sum(axis=1))[g]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(dist > scale, scale / dist, 1.0)
            total = np.bincount(g, w, k)
            for a in range(3):
                out[:, p, a] = np.bincount(g, w * kept.points_m[p, a], k) / total
    return out


def histograms(ws: WindowStats, bins: int) -> dict[str, Histogram]:
    """Histograms over a take's windows: the thesis's Figures 5.2-5.4 as data.

    ``discarded_fraction`` over windows with records, edges on [0, 1]; ``range/POINT/AXIS``
    and ``std/POINT/AXIS`` over windows with a pose, edges on [0, the largest range (std) of
    any point and axis], shared by all range (std) histograms so they compare at a glance;
    ``orientation_spread`` (degrees, beyond the thesis) over windows with a pose, edges on
    [0, 180].
    """
    out: dict[str, Histogram] = {}
    frac = ws.discarded_fraction[ws.records_in > 0].astype(np.float64)
    counts, edges = np.histogram(frac, bins=bins, range=(0.0, 1.0))
    out["discarded_fraction"] = Histogram("discarded_fraction", "1", edges, counts)
    for kind, arr in (("range", ws.range_m), ("std", ws.std_m)):
        vals = arr[ws.has_pose]
        top = float(vals.max()) if vals.size and vals.max() > 0 else 1e-3
        for p, point in enumerate(POINTS):
            for a, axis in enumerate(AXES):
                name = f"{kind}/{point}/{axis}"
                counts, edges = np.histogram(vals[:, p, a], bins=bins, range=(0.0, top))
                out[name] = Histogram(name, "m", edges, counts)
    spread = ws.orientation_spread_deg[ws.has_pose & np.isfinite(ws.orientation_spread_deg)]
    counts, edges = np.histogram(spread, bins=bins, range=(0.0, 180.0))
    out["orientation_spread"] = Histogram("orientation_spread", "deg", edges, counts)
    return out
