"""What every figure of a report is built of: the :class:`Figure` itself, colours, numbers
rounded for the page, downsampling, axes, layouts, lines, marks and bars as plotly dicts."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from demoreel.pipeline.clean.accuracy import truth_at
from demoreel.pipeline.clean.windows import COSINE, OTHER_BODY, TRACKING_STATE, UNDEFINED
from demoreel.pipeline.contents import Histogram
from demoreel.replay.take_view import TakeView

AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z as in the viewer: red, green, blue


QUAT_COLOURS = ("#d62728", "#2ca02c", "#1f77b4", "#7f7f7f")  # x, y, z, w


POINT_COLOURS = ("#e6a700", "#0097b8", "#c4008f")  # wrist, hand, thumb (the viewer's yellow, cyan, magenta)


# Plans: no red (the limits' marks, the x axis) and no grey or black (the limits, the source)
PLAN_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")
PLAN_DASHES = ("solid", "dash", "dashdot", "longdash", "longdashdot")  # never "dot": the limits'
# A joint's limits (and every limit line): dotted grey, a style no plan uses.
LIMIT_COLOUR, LIMIT_DASH = "#7f7f7f", "dot"


VERDICT_COLOURS = {COSINE: "#d62728", UNDEFINED: "#7f7f7f", TRACKING_STATE: "#ff7f0e", OTHER_BODY: "#8c564b"}


VERDICT_LABELS = {
    COSINE: "cosine rule",
    UNDEFINED: "undefined (non-finite point)",
    TRACKING_STATE: "tracking state",
    OTHER_BODY: "another body",
}


ROW_PX = 170


@dataclass(frozen=True)
class Figure:
    """One figure of a report: ``key`` unique within its section, ``title`` its caption,
    ``spec`` the plotly figure, ``height_px`` the height it is drawn at."""

    key: str
    title: str
    spec: dict
    height_px: int


class Rounded(list):
    """A JSON-ready list of numbers rounded to ``decimals`` places (None where missing) that
    keeps its rounded ``array`` (NaN where missing), so the page's packing
    (:func:`demoreel.replay.report.packing.pack_numbers`) need not parse it back. It is a list to
    JSON and to plotly."""

    decimals: int
    array: np.ndarray


def values(a: npt.ArrayLike, decimals: int) -> Rounded:
    """A 1-D array as a JSON-ready list rounded to ``decimals``; None where not finite."""
    a = np.round(np.asarray(a, np.float64), decimals)
    out = Rounded(a.tolist())
    for i in np.flatnonzero(~np.isfinite(a)):
        out[i] = None
    out.decimals, out.array = decimals, a
    return out


def downsample(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray, str]:
    """``y`` (N, S) over ``t`` (N,) cut to at most ``max_points`` rows: the minimum and the
    maximum of each of ``max_points // 2`` bins of consecutive rows, at the bin's middle time
    (NaN only where a bin has no finite value). Returns ``(t, y, note)``, the note empty when
    nothing was cut."""
    n = len(t)
    if n <= max_points:
        return t, y, ""
    bins = max(max_points // 2, 1)
    edges = np.linspace(0, n, bins + 1).astype(np.int64)
    starts = edges[:-1]
    with np.errstate(invalid="ignore"):
        lo, hi = np.fmin.reduceat(y, starts, axis=0), np.fmax.reduceat(y, starts, axis=0)
    mid = 0.5 * (t[starts] + t[edges[1:] - 1])
    out = np.empty((2 * bins, y.shape[1]))
    out[0::2], out[1::2] = lo, hi
    return np.repeat(mid, 2), out, f"shown: min and max of {bins:,} bins of {n:,} points"


def decimate(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray, str]:
    """``y`` (N, S) over ``t`` (N,) cut to at most about ``max_points`` rows by keeping every
    k-th and the last: for series smooth by construction (a DMP plan, sampled every 10 ms) and
    for curves drawn one coordinate against another (an endpoint path), where the min and max
    of each coordinate apart (:func:`downsample`) would pair values of different samples.
    Returns ``(t, y, note)``, the note empty when nothing was cut."""
    n = len(t)
    if n <= max_points:
        return t, y, ""
    k = -(-(n - 1) // max(max_points - 1, 1))
    idx = np.unique(np.append(np.arange(0, n, k), n - 1))
    return t[idx], y[idx], f"shown: one in {k} of {n:,} samples"


def axes(rows: int, titles: Sequence[str], *, gap: float = 0.04, heights: Sequence[float] | None = None) -> dict:
    """Layout axes for ``rows`` plots stacked on one shared time axis ``x`` (traces on ``y``,
    ``y2``, ...), top to bottom."""
    share = np.asarray(heights if heights is not None else [1.0] * rows, np.float64)
    span = (1.0 - gap * (rows - 1)) * share / share.sum()
    layout: dict = {
        "xaxis": {"anchor": f"y{rows if rows > 1 else ''}", "title": {"text": "time (s)"}, "zeroline": False}
    }
    top = 1.0
    for r in range(rows):
        name = "yaxis" if r == 0 else f"yaxis{r + 1}"
        layout[name] = {"domain": [max(top - span[r], 0.0), top], "anchor": "x", "title": {"text": titles[r]}}
        top -= span[r] + gap
    return layout


def yref(row: int) -> str:
    return "y" if row == 0 else f"y{row + 1}"


def grid(cols: int, x_titles: Sequence[str], y_title: str, gap: float = 0.06) -> dict:
    """Layout axes for ``cols`` plots side by side (traces on ``x``/``y``, ``x2``/``y2``, ...),
    each named by its x axis title."""
    width = (1.0 - gap * (cols - 1)) / cols
    layout: dict = {}
    for c in range(cols):
        sfx = "" if c == 0 else str(c + 1)
        left = c * (width + gap)
        layout[f"xaxis{sfx}"] = {"domain": [left, left + width], "anchor": f"y{sfx}", "title": {"text": x_titles[c]}}
        layout[f"yaxis{sfx}"] = {"anchor": f"x{sfx}", "title": {"text": y_title if c == 0 else ""}}
    return layout


def label(text: str, x: float, y: float, anchor: str = "right") -> dict:
    return {
        "text": text,
        "xref": "paper",
        "yref": "paper",
        "x": x,
        "y": y,
        "xanchor": anchor,
        "yanchor": "bottom",
        "showarrow": False,
        "font": {"size": 11, "color": "#555"},
    }


def legend_rows(data: Sequence[dict], width_px: float = 1150.0) -> int:
    """About how many rows a horizontal legend of ``data``'s entries takes at the page's width
    (plotly wraps it; an entry is its symbol plus ~6.5 px a character)."""
    rows, used = 1, 0.0
    for trace in data:
        if trace.get("showlegend") is False:
            continue
        w = 45.0 + 6.5 * len(str(trace.get("name", "")))
        if used and used + w > width_px:
            rows, used = rows + 1, 0.0
        used += w
    return rows


def layout(axes: dict, height: int, notes: Sequence[str] = (), legend: Sequence[dict] = (), **extra: Any) -> dict:
    """A figure's layout: its axes, a legend on top (the top margin grows with the rows the
    entries of ``legend``, the figure's traces, will take), and each note (e.g. downsampling)
    written on the figure, top left, above the legend."""
    notes = [n for n in notes if n]
    top = 30 + 20 * max(legend_rows(legend) if legend else 1, 1) + (18 if notes else 0)
    bottom = 45
    layout = {
        "height": height,
        "margin": {"l": 70, "r": 20, "t": top, "b": bottom},
        "legend": {"orientation": "h", "x": 0.0, "y": 1.0, "yanchor": "bottom", "font": {"size": 11}},
        "hovermode": "x",
        **axes,
        **extra,
    }
    if notes:
        # top left: plotly's mode bar takes the top right
        note = label("; ".join(notes), 0.0, 1.0 + (top - 4) / max(height - top - bottom, 1), "left")
        note["yanchor"] = "top"
        layout["annotations"] = [*layout.get("annotations", []), note]
    return layout


def line(
    x: Sequence[float | None],
    y: npt.ArrayLike,
    name: str,
    colour: str,
    row: int,
    *,
    decimals: int = 3,
    dash: str | None = None,
    width: float = 1.4,
    **kw: Any,
) -> dict:
    trace = {
        "type": "scatter",
        "mode": "lines",
        "x": x,
        "y": values(y, decimals),
        "name": name,
        "line": {"color": colour, "width": width, **({"dash": dash} if dash else {})},
        "xaxis": "x",
        "yaxis": yref(row),
    }
    trace.update(kw)
    return trace


def plan_style(n: int) -> tuple[str, str]:
    """The colour and dash of a figure's ``n``-th plan: one pair per plan for the first
    ``len(PLAN_COLOURS) * len(PLAN_DASHES)`` (40) plans, colours first."""
    return PLAN_COLOURS[n % len(PLAN_COLOURS)], PLAN_DASHES[n // len(PLAN_COLOURS) % len(PLAN_DASHES)]


def limit_line(y: float, row: int) -> dict:
    """A limit at ``y`` on ``row``: dotted grey (:data:`LIMIT_DASH`), as no plan is drawn."""
    return hline(y, row, LIMIT_COLOUR, LIMIT_DASH)


def hline(y: float, row: int, colour: str = "#444", dash: str = "dash") -> dict:
    return {
        "type": "line",
        "xref": "x domain",
        "x0": 0,
        "x1": 1,
        "yref": yref(row),
        "y0": y,
        "y1": y,
        "line": {"color": colour, "width": 1, "dash": dash},
    }


def marks(x: npt.ArrayLike, y: npt.ArrayLike, name: str, row: int, *, show: bool, size: int = 7, **kw: Any) -> dict:
    """Red crosses at (x, y) on ``row``: failed poses."""
    return {
        "type": "scatter",
        "mode": "markers",
        "x": values(x, 2),
        "y": values(y, 3),
        "name": name,
        "legendgroup": "failed",
        "showlegend": show,
        "marker": {"symbol": "x", "size": size, "color": "#d62728"},
        "xaxis": "x",
        "yaxis": yref(row),
        **kw,
    }


def window_grid(view: TakeView) -> np.ndarray:
    """(K,) the windows' centres, seconds since the take's first frame."""
    assert view.derived is not None  # the report draws it only with a derived file
    return view.seconds(view.derived.windows.stamp_ns)


def on_windows(view: TakeView, stamp_ns: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows of ``y`` stamped ``stamp_ns`` (a window's centre) spread onto every window, NaN
    where a window has none, so lines break where there is no pose."""
    assert view.derived is not None  # the report draws it only with a derived file
    ws = view.derived.windows
    out = np.full((len(ws), *y.shape[1:]), np.nan)
    at = np.searchsorted(ws.stamp_ns, stamp_ns)
    ok = (at < len(ws)) & (ws.stamp_ns[np.minimum(at, len(ws) - 1)] == stamp_ns)
    out[at[ok]] = y[ok]
    return out


def truth_on_windows(view: TakeView) -> tuple[np.ndarray, np.ndarray] | None:
    """The ground truth at the window centres, positions (K, 3) plus the config's offsets
    (as ``/clean/pose`` has them) and ``quat_xyzw`` (K, 4); None for a take without truth."""
    gt = view.take.ground_truth
    if gt is None or len(gt) < 2 or view.derived is None:
        return None
    p, r = truth_at(gt, view.derived.windows.stamp_ns)
    return p + np.asarray(view.clean.offsets), r


NOT_GIVEN = object()


def bars(h: Histogram, name: str, colour: str, col: int, scale: float = 1.0) -> dict:
    edges = np.asarray(h.bin_edges) * scale
    sfx = "" if col == 0 else str(col + 1)
    return {
        "type": "bar",
        "x": values(0.5 * (edges[:-1] + edges[1:]), 4),
        "y": [int(c) for c in h.counts],
        "name": name,
        "marker": {"color": colour},
        "xaxis": f"x{sfx}",
        "yaxis": f"y{sfx}",
        "legendgroup": name,
        "showlegend": col == 0,
        "hovertemplate": f"{name}: %{{y}} windows at %{{x:.2f}}<extra></extra>",
    }


def histogram(view: TakeView, name: str, key: str, colour: str, x_title: str, title: str) -> Figure | None:
    """One ``/clean/histograms`` histogram as bars as wide as their bins (None without it)."""
    h = None if view.derived is None else view.derived.histograms.get(name)
    if h is None:
        return None
    trace = bars(h, "windows", colour, 0)
    trace["width"] = values(np.diff(h.bin_edges), 4)  # one series: bars as wide as their bins
    spec_axes = {"xaxis": {"title": {"text": x_title}}, "yaxis": {"title": {"text": "windows"}}}
    return Figure(
        key, title, {"data": [trace], "layout": layout(spec_axes, 300, hovermode="closest", showlegend=False)}, 300
    )
