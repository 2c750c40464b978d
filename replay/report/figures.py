"""The report's figures as plotly figure specs (``{"data": [...], "layout": {...}}``).

Each function returns a :class:`Figure` whose ``spec`` plotly.js draws as it is (the page
embeds plotly.js once and calls ``Plotly.newPlot(div, spec.data, spec.layout)``). The specs
are built as plain dicts, not ``plotly.graph_objects`` (whose validation costs ~50 ms a
figure, more than reading a take); the tests check each spec with ``plotly.graph_objects``.
Long series are cut to at most ``max_points`` points for display: the minimum and maximum of
each of ``max_points / 2`` bins, so spikes stay visible, and the figure says so.

The thesis's figures for a take: raw coordinates (5.1, 5.9) with the discarded records
marked, the cleaned pose (5.5, 5.13), the histograms per window of the discarded fraction
(5.2, 5.10), of the max - min range (5.3, 5.11) and of the std (5.4, 5.12), and source
against planned joint trajectories (5.6-5.8, 5.14-5.17), each plan with its status; beside
them what it could not show: the hand orientation over time and against the truth with its
outlier windows and the kept records' spread, the spread's histogram, IK joint trajectories
against the limits, IK residuals, the IK's joint speeds against the velocity limits, the
planned endpoint paths against the demonstration's, and, when ``demoreel experiments`` ran,
the early-turn study (5.17 as a number).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from demoreel.pipeline.clean.accuracy import truth_at
from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.derived.contents import AXES, POINTS
from demoreel.pipeline.robot import baxter
from demoreel.replay.report.take import PlanTrack, TakeReport
from demoreel.replay.take_view import COSINE, KEPT, TRACKING, UNDEFINED, TakeView, arm_order, derived_config

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport

AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z as in the viewer: red, green, blue
QUAT_COLOURS = ("#d62728", "#2ca02c", "#1f77b4", "#7f7f7f")  # x, y, z, w
POINT_COLOURS = ("#e6a700", "#0097b8", "#c4008f")  # wrist, hand, thumb (the viewer's yellow, cyan, magenta)
PLAN_COLOURS = ("#ff7f0e", "#9467bd", "#17becf", "#bcbd22", "#e377c2", "#8c564b")
VERDICT_COLOURS = {COSINE: "#d62728", UNDEFINED: "#7f7f7f", TRACKING: "#ff7f0e"}
VERDICT_LABELS = {COSINE: "cosine rule", UNDEFINED: "undefined (non-finite point)", TRACKING: "tracking state"}
_POINT_JOINTS = ("WristRight", "HandRight", "ThumbRight")
ROW_PX = 170


@dataclass(frozen=True)
class Figure:
    """One figure of a report: ``key`` unique within its section, ``title`` its caption,
    ``spec`` the plotly figure, ``height_px`` the height it is drawn at."""

    key: str
    title: str
    spec: dict
    height_px: int


# ---------------------------------------------------------------------------------- helpers


class Rounded(list):
    """A JSON-ready list of numbers rounded to ``decimals`` places (None where missing) that
    keeps its rounded ``array`` (NaN where missing), so the page's packing
    (:func:`demoreel.replay.report.html.pack_numbers`) need not parse it back. It is a list to
    JSON and to plotly."""

    decimals: int
    array: np.ndarray


def values(a, decimals: int) -> Rounded:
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


def _axes(rows: int, titles: Sequence[str], *, gap: float = 0.04, heights: Sequence[float] | None = None) -> dict:
    """Layout axes for ``rows`` plots stacked on one shared time axis ``x`` (traces on ``y``,
    ``y2``, ...), top to bottom."""
    heights = np.asarray(heights if heights is not None else [1.0] * rows, np.float64)
    span = (1.0 - gap * (rows - 1)) * heights / heights.sum()
    layout: dict = {
        "xaxis": {"anchor": f"y{rows if rows > 1 else ''}", "title": {"text": "time (s)"}, "zeroline": False}
    }
    top = 1.0
    for r in range(rows):
        name = "yaxis" if r == 0 else f"yaxis{r + 1}"
        layout[name] = {"domain": [max(top - span[r], 0.0), top], "anchor": "x", "title": {"text": titles[r]}}
        top -= span[r] + gap
    return layout


def _yref(row: int) -> str:
    return "y" if row == 0 else f"y{row + 1}"


def _grid(cols: int, x_titles: Sequence[str], y_title: str, gap: float = 0.06) -> dict:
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


def _label(text: str, x: float, y: float, anchor: str = "right") -> dict:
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


def _legend_rows(data: Sequence[dict], width_px: float = 1150.0) -> int:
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


def _layout(axes: dict, height: int, notes: Sequence[str] = (), legend: Sequence[dict] = (), **extra) -> dict:
    """A figure's layout: its axes, a legend on top (the top margin grows with the rows the
    entries of ``legend``, the figure's traces, will take), and each note (e.g. downsampling)
    written on the figure, top left, above the legend."""
    notes = [n for n in notes if n]
    top = 30 + 20 * max(_legend_rows(legend) if legend else 1, 1) + (18 if notes else 0)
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
        note = _label("; ".join(notes), 0.0, 1.0 + (top - 4) / max(height - top - bottom, 1), "left")
        note["yanchor"] = "top"
        layout["annotations"] = [*layout.get("annotations", []), note]
    return layout


def _line(
    x, y, name: str, colour: str, row: int, *, decimals: int = 3, dash: str | None = None, width: float = 1.4, **kw
) -> dict:
    trace = {
        "type": "scatter",
        "mode": "lines",
        "x": x,
        "y": values(y, decimals),
        "name": name,
        "line": {"color": colour, "width": width, **({"dash": dash} if dash else {})},
        "xaxis": "x",
        "yaxis": _yref(row),
    }
    trace.update(kw)
    return trace


def _hline(y: float, row: int, colour: str = "#444", dash: str = "dash") -> dict:
    return {
        "type": "line",
        "xref": "x domain",
        "x0": 0,
        "x1": 1,
        "yref": _yref(row),
        "y0": y,
        "y1": y,
        "line": {"color": colour, "width": 1, "dash": dash},
    }


def _marks(x, y, name: str, row: int, *, show: bool, size: int = 7, **kw) -> dict:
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
        "yaxis": _yref(row),
        **kw,
    }


def _window_grid(view: TakeView) -> np.ndarray:
    """(K,) the windows' centres, seconds since the take's first frame."""
    return view.seconds(view.derived.windows.stamp_ns)


def _on_windows(view: TakeView, stamp_ns: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows of ``y`` stamped ``stamp_ns`` (a window's centre) spread onto every window, NaN
    where a window has none, so lines break where there is no pose."""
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
    if gt is None or len(gt) < 2:
        return None
    p, r = truth_at(gt, view.derived.windows.stamp_ns)
    return p + np.asarray(view.clean.offsets), r.as_quat()


_NOT_GIVEN = object()

# ----------------------------------------------------------------------------- take figures


def raw_coordinates(view: TakeView, max_points: int) -> Figure:
    """Figure 5.1: wrist, hand and thumb over time, robot frame relative to SpineBase, every
    record; below, the records the cleaning discarded, by rule."""
    take = view.take
    t = view.time_s
    idx = [take.joint_index(j) for j in _POINT_JOINTS]
    y = view.skeleton_robot_m[:, idx, :].reshape(len(t), 9)
    ts, ys, note = downsample(t, y, max_points)
    x = values(ts, 2)
    data = []
    for p, point in enumerate(POINTS):
        for a, axis in enumerate(AXES):
            data.append(
                _line(
                    x,
                    ys[:, 3 * p + a],
                    f"{axis}",
                    AXIS_COLOURS[a],
                    p,
                    legendgroup=axis,
                    showlegend=p == 0,
                    hovertemplate=f"{point} {axis} %{{y:.3f}} m<extra></extra>",
                )
            )
    width = (t[-1] - t[0]) / max(max_points, 1) if len(t) > 1 else 1.0
    marks_note = ""
    for row, code in enumerate((COSINE, UNDEFINED, TRACKING)):
        tm = t[view.verdict == code]
        if len(tm) > max_points:  # one mark per display bin
            tm = (np.unique(np.floor(tm / width)) + 0.5) * width
            marks_note = "discarded records: one mark per bin"
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": values(tm, 2),
                "y0": row,
                "dy": 0,
                "name": f"discarded: {VERDICT_LABELS[code]} ({int((view.verdict == code).sum())})",
                "marker": {"symbol": "line-ns-open", "size": 10, "color": VERDICT_COLOURS[code]},
                "xaxis": "x",
                "yaxis": "y4",
                "hovertemplate": f"{VERDICT_LABELS[code]} at %{{x:.3f}} s<extra></extra>",
            }
        )
    axes = _axes(4, ["wrist (m)", "hand (m)", "thumb (m)", "discarded"], heights=[1, 1, 1, 0.45])
    axes["yaxis4"].update({"range": [-0.5, 2.5], "showticklabels": False, "zeroline": False})
    kept = int((view.verdict == KEPT).sum())
    title = f"Raw coordinates of wrist, hand and thumb (robot frame, from SpineBase); {len(t) - kept} of {len(t)} records discarded (Figure 5.1)"
    return Figure(
        "raw", title, {"data": data, "layout": _layout(axes, 3 * ROW_PX + 140, [note, marks_note])}, 3 * ROW_PX + 140
    )


def clean_pose(view: TakeView, max_points: int, truth=_NOT_GIVEN) -> Figure:
    """Figure 5.5: the cleaned pose per window, position (with the offsets) and quaternion,
    against the ground truth (plus the offsets) where the take has it; gaps where a window
    has no pose."""
    d = view.derived
    t = _window_grid(view)
    pos = _on_windows(view, d.pose.stamp_ns, d.pose.position)
    quat = _on_windows(view, d.pose.stamp_ns, d.pose.quat_xyzw)
    cols = [pos, quat]
    truth = truth_on_windows(view) if truth is _NOT_GIVEN else truth
    if truth is not None:
        gp, gq = truth[0], truth[1].copy()
        # q and -q are one rotation: draw the truth in the cleaned pose's hemisphere
        flip = np.nansum(gq * quat, axis=1) < 0
        gq[flip] *= -1
        cols += [gp, gq]
    ts, ys, note = downsample(t, np.concatenate(cols, axis=1), max_points)
    x = values(ts, 2)
    data = [_line(x, ys[:, a], f"position {axis}", AXIS_COLOURS[a], 0) for a, axis in enumerate(AXES)]
    data += [_line(x, ys[:, 3 + i], f"quat {c}", QUAT_COLOURS[i], 1) for i, c in enumerate("xyzw")]
    if len(cols) > 2:
        data += [
            _line(x, ys[:, 7 + a], f"truth {axis}", AXIS_COLOURS[a], 0, dash="dot", opacity=0.8)
            for a, axis in enumerate(AXES)
        ]
        data += [
            _line(x, ys[:, 10 + i], f"truth quat {c}", QUAT_COLOURS[i], 1, dash="dot", opacity=0.8)
            for i, c in enumerate("xyzw")
        ]
    axes = _axes(2, ["position (m, base)", "orientation (quaternion)"])
    title = f"Cleaned pose per {view.clean.window_s:g} s window: wrist position and hand orientation, robot frame base (Figure 5.5)"
    if len(cols) > 2:
        title += "; dotted: ground truth"
    return Figure("pose", title, {"data": data, "layout": _layout(axes, 2 * ROW_PX + 150, [note])}, 2 * ROW_PX + 150)


def _bars(h, name: str, colour: str, col: int, scale: float = 1.0) -> dict:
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


def _histogram(view: TakeView, name: str, key: str, colour: str, x_title: str, title: str) -> Figure | None:
    """One ``/clean/histograms`` histogram as bars as wide as their bins (None without it)."""
    h = view.derived.histograms.get(name)
    if h is None:
        return None
    bars = _bars(h, "windows", colour, 0)
    bars["width"] = values(np.diff(h.bin_edges), 4)  # one series: bars as wide as their bins
    axes = {"xaxis": {"title": {"text": x_title}}, "yaxis": {"title": {"text": "windows"}}}
    layout = _layout(axes, 300, hovermode="closest", showlegend=False)
    return Figure(key, title, {"data": [bars], "layout": layout}, 300)


def discarded_histogram(view: TakeView) -> Figure | None:
    """Figure 5.2: windows by the fraction of their records discarded (``/clean/histograms``)."""
    return _histogram(
        view,
        "discarded_fraction",
        "hist-discarded",
        "#d62728",
        "fraction of the window's records discarded",
        f"Records discarded per {view.clean.window_s:g} s window, over the take's windows with records (Figure 5.2)",
    )


def spread_histograms(view: TakeView, kind: str) -> Figure | None:
    """Figures 5.3 (``range``) and 5.4 (``std``): windows by the max - min range or the std of
    their kept records, per axis, wrist, hand and thumb side by side (``/clean/histograms``)."""
    hs = view.derived.histograms
    if not all(f"{kind}/{p}/{a}" in hs for p in POINTS for a in AXES):
        return None
    data = [
        _bars(hs[f"{kind}/{p}/{a}"], p, POINT_COLOURS[i], c, scale=100.0)
        for c, a in enumerate(AXES)
        for i, p in enumerate(POINTS)
    ]
    what = "max − min range" if kind == "range" else "standard deviation"
    axes = _grid(3, [f"{what}, {a} (cm)" for a in AXES], "windows")
    layout = _layout(axes, 320, barmode="group", hovermode="closest")
    number = "5.3" if kind == "range" else "5.4"
    title = f"{what.capitalize()} of the kept records per {view.clean.window_s:g} s window, per axis (Figure {number})"
    return Figure(f"hist-{kind}", title, {"data": data, "layout": layout}, 320)


def _angle_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """(K,) angle of the rotation between unit quaternions q1 and q2 (K, 4), degrees."""
    dot = np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


def hand_orientation(
    view: TakeView, max_points: int, spread_limit_deg: float | None = None, truth=_NOT_GIVEN
) -> Figure | None:
    """The hand orientation over time, which the thesis could not show: its angle from the
    take's first pose with the outlier windows marked (the cleaning flagged them and filled
    them from their neighbours), the turn between consecutive windows (the thumb's jitter shows
    here), the error against the ground truth where the take has it, and the angular spread of
    each window's kept records (``/clean/windows``) against ``spread_limit_deg`` (dashed)."""
    d = view.derived
    if not len(d.pose):
        return None
    ws = d.windows
    t = _window_grid(view)
    quat = _on_windows(view, d.pose.stamp_ns, d.pose.quat_xyzw)
    from_first = _angle_deg(quat, d.pose.quat_xyzw[0])
    step = np.full(len(t), np.nan)
    step[1:] = _angle_deg(quat[1:], quat[:-1])
    cols = [from_first[:, None], step[:, None]]
    truth = truth_on_windows(view) if truth is _NOT_GIVEN else truth
    if truth is not None:
        gq = truth[1]
        cols += [_angle_deg(gq, gq[np.argmax(ws.has_pose)])[:, None], _angle_deg(quat, gq)[:, None]]
    cols.append(np.asarray(ws.orientation_spread_deg, np.float64)[:, None])
    ts, ys, note = downsample(t, np.concatenate(cols, axis=1), max_points)
    x = values(ts, 2)
    data = [
        _line(x, ys[:, 0], "from the first pose", "#1f77b4", 0, decimals=2),
        _line(
            x,
            ys[:, 1],
            "turn since the previous window",
            "#ff7f0e",
            1,
            decimals=2,
            mode="lines+markers",
            marker={"size": 4},
        ),
    ]
    titles = ["from first pose (deg)", "window to window (deg)"]
    if truth is not None:
        data.insert(1, _line(x, ys[:, 2], "truth, from its first pose", "#1f77b4", 0, decimals=2, dash="dot"))
        data.append(_line(x, ys[:, 3], "error against the truth", "#d62728", 2, decimals=2))
        titles.append("error (deg)")
    spread_row = len(titles)
    data.append(_line(x, ys[:, -1], "kept records' spread", "#8c564b", spread_row, decimals=1))
    titles.append("spread (deg)")
    outlier = np.asarray(ws.orientation_outlier, bool)
    if outlier.any():
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": values(t[outlier], 2),
                "y": values(from_first[outlier], 2),
                "name": f"outlier window, filled from its neighbours ({int(outlier.sum())})",
                "marker": {"symbol": "diamond-open", "size": 9, "color": "#d62728", "line": {"width": 2}},
                "xaxis": "x",
                "yaxis": "y",
                "hovertemplate": "outlier window at %{x:.2f} s<extra></extra>",
            }
        )
    shapes = [] if spread_limit_deg is None else [_hline(spread_limit_deg, spread_row, "#d62728")]
    axes = _axes(len(titles), titles)
    if spread_limit_deg is not None:  # the threshold in view: autorange ignores shapes
        top = max(spread_limit_deg, float(np.nanmax(ys[:, -1], initial=0.0)))
        axes[f"yaxis{spread_row + 1}"]["range"] = [0.0, 1.08 * top]
    title = "Hand orientation R = [n o a] over time: angle from the first pose (outlier windows marked), turn between windows"
    title += ", error against the ground truth" if truth is not None else ""
    title += ", the kept records' spread per window"
    if spread_limit_deg is not None:
        title += f" (dashed: [report] window_max_orientation_spread_deg {spread_limit_deg:g})"
    height = len(titles) * ROW_PX + 110
    layout = _layout(axes, height, [note], legend=data, shapes=shapes)
    return Figure("orientation", title, {"data": data, "layout": layout}, height)


def spread_histogram(view: TakeView) -> Figure | None:
    """Windows by the angular spread of their kept records' orientations (``/clean/histograms``
    ``orientation_spread``): a quality figure the thesis did not have."""
    return _histogram(
        view,
        "orientation_spread",
        "hist-spread",
        "#8c564b",
        "RMS angle of the kept records' R = [n o a] from the window's (deg)",
        f"Orientation spread of the kept records per {view.clean.window_s:g} s window, over the windows with a pose",
    )


def ik_joints(view: TakeView, max_points: int) -> Figure | None:
    """IK joint trajectories of Baxter's right arm against the URDF limits (dashed), failed
    poses marked."""
    d = view.derived
    js, st = d.ik_joint_states, d.ik_status
    if js is None or not len(js):
        return None
    q = arm_order(js.name, js.position, d.path, "/ik/joint_states")
    t = view.seconds(js.stamp_ns)
    ts, qs, note = downsample(t, q, max_points)
    x = values(ts, 2)
    data, shapes = [], []
    for i, joint in enumerate(baxter.RIGHT_ARM_JOINTS):
        data.append(
            _line(
                x,
                qs[:, i],
                joint,
                "#1f77b4",
                i,
                showlegend=False,
                hovertemplate=f"{joint} %{{y:.3f}} rad<extra></extra>",
            )
        )
        lo, hi = baxter.RIGHT_ARM_LIMITS_RAD[i]
        shapes += [_hline(lo, i, "#d62728"), _hline(hi, i, "#d62728")]
    if st is not None and len(st) == len(js) and (~st.success).any():
        bad = ~st.success
        for i in range(len(baxter.RIGHT_ARM_JOINTS)):
            data.append(_marks(t[bad], q[bad, i], f"failed pose ({int(bad.sum())})", i, show=i == 0))
    axes = _axes(7, [j.removeprefix("right_") + " (rad)" for j in baxter.RIGHT_ARM_JOINTS], gap=0.02)
    height = 7 * 110 + 110
    title = f"IK joint trajectories, Baxter right arm (tip {st.tip if st is not None else '?'}), against the joint limits (dashed red)"
    return Figure("ik-joints", title, {"data": data, "layout": _layout(axes, height, [note], shapes=shapes)}, height)


def ik_residuals(view: TakeView, max_points: int) -> Figure | None:
    """IK residuals per pose, position (mm) and orientation (deg), log scale, against the
    success tolerances of the config that made the file (dashed)."""
    d = view.derived
    st = d.ik_status
    if st is None or not len(st):
        return None
    t = view.seconds(st.stamp_ns)
    res = np.column_stack([1000 * st.position_residual_m, st.orientation_residual_deg])
    res = np.maximum(res, 1e-3)  # log axes: 1 µm and 0.001 deg are the floor shown
    ts, ys, note = downsample(t, res, max_points)
    x = values(ts, 2)
    ik = derived_config(d).ik
    data = [
        _line(x, ys[:, 0], "position residual", "#1f77b4", 0, decimals=3, mode="lines+markers", marker={"size": 4}),
        _line(x, ys[:, 1], "orientation residual", "#9467bd", 1, decimals=3, mode="lines+markers", marker={"size": 4}),
    ]
    bad = ~st.success
    if bad.any():
        for row in (0, 1):
            data.append(
                _marks(
                    t[bad],
                    res[bad, row],
                    f"failed ({int(bad.sum())})",
                    row,
                    show=row == 0,
                    size=8,
                    text=[r for r, b in zip(st.reason, bad, strict=True) if b],
                    hovertemplate="%{text} at %{x:.2f} s: %{y:.3g}<extra></extra>",
                )
            )
    axes = _axes(2, ["position (mm)", "orientation (deg)"])
    axes["yaxis"]["type"] = axes["yaxis2"]["type"] = "log"
    shapes = [_hline(1000 * ik.position_tolerance_m, 0), _hline(ik.orientation_tolerance_deg, 1)]
    title = f"IK residuals per pose (log scale); dashed: the success tolerances {1000 * ik.position_tolerance_m:g} mm and {ik.orientation_tolerance_deg:g} deg"
    return Figure(
        "ik-residuals",
        title,
        {"data": data, "layout": _layout(axes, 2 * ROW_PX + 110, [note], shapes=shapes)},
        2 * ROW_PX + 110,
    )


def ik_speed(view: TakeView, max_points: int) -> Figure | None:
    """The velocity check of ``/ik/status``: per step between consecutive poses, the fastest
    joint's speed over its URDF velocity limit, against 1 (dashed); steps over it marked."""
    st = view.derived.ik_status
    if st is None or len(st) < 2:
        return None
    t = view.seconds(st.stamp_ns)[1:]
    ratio = np.asarray(st.max_speed_ratio, np.float64)[1:]
    ts, ys, note = downsample(t, ratio[:, None], max_points)
    text = list(st.fastest_joint[1:]) if len(t) <= max_points else None
    line = _line(
        values(ts, 2),
        ys[:, 0],
        "fastest joint / its limit",
        "#1f77b4",
        0,
        mode="lines+markers",
        marker={"size": 4},
        hovertemplate=("%{text} " if text else "") + "%{y:.2f}× its limit at %{x:.2f} s<extra></extra>",
    )
    if text:
        line["text"] = text
    data = [line]
    over = ~np.asarray(st.within_velocity_limits, bool)[1:]
    if over.any():
        data.append(
            _marks(
                t[over],
                ratio[over],
                f"over a velocity limit ({int(over.sum())})",
                0,
                show=True,
                size=9,
                legendgroup="over",
                text=[j for j, o in zip(st.fastest_joint[1:], over, strict=True) if o],
                hovertemplate="%{text} %{y:.2f}× its limit at %{x:.2f} s<extra></extra>",
            )
        )
    axes = _axes(1, ["speed / limit"])
    axes["yaxis"]["range"] = [0.0, 1.08 * max(1.0, float(np.nanmax(ratio, initial=0.0)))]  # the limit in view
    layout = _layout(axes, ROW_PX + 140, [note], shapes=[_hline(1.0, 0, "#d62728")])
    title = (
        "IK joint speeds: per step between poses, the fastest joint's speed over its URDF velocity limit "
        "(dashed: the limit)"
    )
    return Figure("ik-speed", title, {"data": data, "layout": layout}, ROW_PX + 140)


def _plan_label(view: TakeView, name: str) -> str:
    """``plan NAME`` and, when the file records its status, its mode and status."""
    st = (view.derived.dmp_plan_status or {}).get(name)
    return f"plan {name}" if st is None else f"plan {name} ({st.mode}, {st.status})"


def plans_vs_source(view: TakeView, tracks: Mapping[str, PlanTrack], max_points: int) -> Figure | None:
    """Figures 5.6-5.8 and 5.14-5.17: per joint, the demonstration's IK trajectory (the DMP's
    source) against every plan, on the take's timeline, each labelled with its status; where a
    plan leaves a URDF limit (``limits-violated``), a mark on that joint at that time; plans
    without a trajectory (``ik-failed``) are named on the figure."""
    d = view.derived
    if not tracks:
        return None
    data: list[dict] = []
    notes = []
    statuses = d.dmp_plan_status or {}
    js = d.ik_joint_states
    if js is not None and len(js):
        q = arm_order(js.name, js.position, d.path, "/ik/joint_states")
        ts, qs, note = downsample(view.seconds(js.stamp_ns), q, max_points)
        notes.append(note and "source " + note)
        x = values(ts, 2)
        data += [
            _line(x, qs[:, i], "source (IK)", "#222", i, width=2.0, legendgroup="source", showlegend=i == 0)
            for i in range(7)
        ]
    cut = []
    for n, (name, track) in enumerate(tracks.items()):
        ts, qs, note = decimate(track.time_s, track.q_rad, max(max_points // 2, 2))
        cut += [note.removeprefix("shown: ")] if note else []
        x = values(ts, 2)
        colour = PLAN_COLOURS[n % len(PLAN_COLOURS)]
        label = _plan_label(view, name)
        data += [
            _line(x, qs[:, i], label, colour, i, dash="dash", legendgroup=name, showlegend=i == 0) for i in range(7)
        ]
        st = statuses.get(name)
        if st is not None and st.violated_joint in baxter.RIGHT_ARM_JOINTS and np.isfinite(st.violated_time_s):
            j = baxter.RIGHT_ARM_JOINTS.index(st.violated_joint)
            at = track.time_s[0] + st.violated_time_s
            data.append(
                _marks(
                    [at],
                    [np.interp(at, track.time_s, track.q_rad[:, j])],
                    f"{name}: {st.violated_kind} limit left",
                    j,
                    show=True,
                    size=10,
                    legendgroup=name,
                    marker={"symbol": "x", "size": 10, "color": colour, "line": {"width": 1, "color": "#d62728"}},
                    text=[st.detail or f"{st.violated_joint} {st.violated_kind}"],
                    hovertemplate="%{text}<extra></extra>",
                )
            )
    if cut:
        same = len(set(cut)) == 1
        notes.append("plans (smooth) shown: " + (cut[0] if same else f"at most {max_points // 2:,} samples each"))
    missing = [f"{n} {st.status}" for n, st in sorted(statuses.items()) if n not in tracks]
    if missing:
        notes.append("no trajectory: " + ", ".join(missing))
    axes = _axes(7, [j.removeprefix("right_") + " (rad)" for j in baxter.RIGHT_ARM_JOINTS], gap=0.02)
    height = 7 * 110 + 110 + 20 * (_legend_rows(data) - 1)
    shapes = [_hline(v, i, "#d62728") for i, lim in enumerate(baxter.RIGHT_ARM_LIMITS_RAD) for v in lim]
    title = (
        "Source against planned joint trajectories, per joint (Figures 5.6–5.8, 5.14–5.17); dashed red: the joint "
        "limits, a cross where a plan leaves one"
    )
    layout = _layout(axes, height, notes, legend=data, shapes=shapes)
    return Figure("plans", title, {"data": data, "layout": layout}, height)


def endpoint_paths(view: TakeView, tracks: Mapping[str, PlanTrack], max_points: int) -> Figure | None:
    """The generalisation: the demonstration's endpoint path (``/clean/pose``) and each plan's
    (its stored path, else forward kinematics), seen from the front (y left, z up) and from
    above (y left, x forward); circles mark the starts, squares the goals."""
    d = view.derived
    if not tracks:
        return None
    paths = []
    if len(d.pose):
        paths.append(("demonstration", "#222", d.pose.position, "solid"))
    paths += [
        (_plan_label(view, name), PLAN_COLOURS[n % len(PLAN_COLOURS)], t.endpoint_m, "dash")
        for n, (name, t) in enumerate(tracks.items())
        if len(t.endpoint_m)
    ]
    data = []
    notes = []
    cut = 0
    for name, colour, xyz, dash in paths:
        _, xyz_s, note = decimate(np.arange(len(xyz), dtype=np.float64), xyz, max(max_points // 2, 2))
        cut += bool(note)
        for c, (h, v) in enumerate(((1, 2), (1, 0))):
            sfx = "" if c == 0 else "2"
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "x": values(xyz_s[:, h], 4),
                    "y": values(xyz_s[:, v], 4),
                    "name": name,
                    "legendgroup": name,
                    "showlegend": c == 0,
                    "line": {"color": colour, "dash": dash, "width": 2},
                    "xaxis": f"x{sfx}",
                    "yaxis": f"y{sfx}",
                }
            )
            data.append(
                {
                    "type": "scatter",
                    "mode": "markers",
                    "x": values(xyz[[0, -1], h], 4),
                    "y": values(xyz[[0, -1], v], 4),
                    "name": f"{name} start, goal",
                    "legendgroup": name,
                    "showlegend": False,
                    "marker": {"color": colour, "symbol": ["circle", "square"], "size": 9},
                    "xaxis": f"x{sfx}",
                    "yaxis": f"y{sfx}",
                }
            )
    axes = _grid(2, ["front view: y, left (m, base)", "top view: y, left (m, base)"], "")
    axes["yaxis"]["title"] = {"text": "z (m)"}
    axes["yaxis2"]["title"] = {"text": "x (m)"}
    axes["yaxis"].update(scaleanchor="x", scaleratio=1)
    axes["yaxis2"].update(scaleanchor="x2", scaleratio=1)
    axes["xaxis"]["autorange"] = axes["xaxis2"]["autorange"] = "reversed"  # left on the left, facing the robot's back
    if cut:
        notes.append(f"paths shown: one point in k, at most {max(max_points // 2, 2):,} ({cut} of {len(paths)} cut)")
    height = 420 + 20 * (_legend_rows(data) - 1)
    layout = _layout(axes, height, notes, legend=data, hovermode="closest")
    title = "Generalisation: endpoint paths of the demonstration and the plans (circle: start, square: goal)"
    return Figure("endpoints", title, {"data": data, "layout": layout}, height)


def early_turn(experiments: ExperimentsReport | None) -> Figure | None:
    """The thesis's Figure 5.17 as a number: for the early-turn study's queries of
    ``demoreel experiments`` (the end turn set to 15°, 30°, ..., 135°, alone and with the
    thesis's position offsets), ρ of each plan in joint and in cartesian mode, against the goal
    (dashed: ρ_demo + 0.1, or 0.1 of ρ relative when ρ_demo ≥ 0.3 and ρ does not measure the
    early turn on the take). A plan that is not ``ok`` is drawn with an open marker."""
    if experiments is None or experiments.goals is None:
        return None
    study = [e for e in experiments.experiments if e.group == "end turn" and e.end_turn_deg is not None]
    if not study:
        return None
    valid = experiments.measure_valid
    measure = "rho" if valid else "rho_relative"
    goal = experiments.rho_demo + 0.10 if valid else 0.10
    data = []
    for mode, colour in (("joint", "#ff7f0e"), ("cartesian", "#1f77b4")):
        for moved, dash in ((False, "solid"), (True, "dash")):
            rows = [e for e in study if (e.start_offset_m != (0.0, 0.0, 0.0)) == moved]
            sts = [getattr(e, mode) for e in rows]
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines+markers",
                    "x": [e.end_turn_deg for e in rows],
                    "y": values([getattr(st, measure) for st in sts], 3),
                    "name": f"{mode}{', thesis offsets' if moved else ''}",
                    "line": {"color": colour, "dash": dash, "width": 1.6},
                    "marker": {
                        "size": 8,
                        "color": colour,
                        "symbol": ["circle" if st.status == "ok" else "circle-open" for st in sts],
                    },
                    "text": [st.status for st in sts],
                    "hovertemplate": f"{mode}: end turn %{{x}}°, {measure} %{{y:.3f}} (%{{text}})<extra></extra>",
                }
            )
    axes = {
        "xaxis": {"title": {"text": "end turn asked for (deg)"}, "dtick": 15},
        "yaxis": {"title": {"text": "ρ" if valid else "ρ relative"}, "rangemode": "tozero"},
    }
    shape = {
        "type": "line",
        "xref": "x domain",
        "x0": 0,
        "x1": 1,
        "yref": "y",
        "y0": goal,
        "y1": goal,
        "line": {"color": "#d62728", "width": 1, "dash": "dash"},
    }
    layout = _layout(axes, 340, hovermode="closest", shapes=[shape])
    what = (
        f"ρ (ρ_demo {experiments.rho_demo:.3f})" if valid else "ρ relative (ρ_demo ≥ 0.3: ρ does not measure it here)"
    )
    title = (
        f"Early turn (the thesis's Figure 5.17 as a number, `demoreel experiments`): {what} of each plan against the "
        f"end turn; dashed: the goal {goal:.2f}"
    )
    return Figure("early-turn", title, {"data": data, "layout": layout}, 340)


PAGE_WIDTH_PX = 1150.0  # a figure's width on the page (its max-width less the margins)
PX_FRACTION = 1.0


def _numbers(vals) -> np.ndarray:
    """A JSON-ready list of numbers (None for missing) as floats (NaN for None); empty for
    anything else (text)."""
    if isinstance(vals, Rounded):
        return vals.array
    try:
        return np.array(vals, np.float64)
    except (TypeError, ValueError):
        return np.zeros(0)


def overview(fig: Figure, width_px: float = PAGE_WIDTH_PX) -> Figure:
    """``fig`` for an archive's page, where a take's figures are overviews: every line's and
    marker's coordinates rounded to half a pixel of its axis at full extent (the span of what
    is drawn on the axis, shapes included: a position over 0.6 m in a 170 px row to 1 mm, a
    joint over its limits in a 110 px row to 0.01 rad), never more finely than before. Bars,
    log axes and integer series are left alone."""
    spec = fig.spec
    layout = spec["layout"]
    margin = layout.get("margin", {})
    extent = {
        "x": width_px - margin.get("l", 0) - margin.get("r", 0),
        "y": fig.height_px - margin.get("t", 0) - margin.get("b", 0),
    }
    lines = {id(t): t for t in spec["data"] if t.get("type") == "scatter"}
    spans: dict[str, list[float]] = {}
    arrays: dict[tuple[int, str], np.ndarray] = {}
    for t in lines.values():
        for c in "xy":
            a = arrays[id(t), c] = _numbers(t.get(c, []))
            if np.isfinite(a).any():
                spans.setdefault(t.get(f"{c}axis", c), []).extend((np.nanmin(a), np.nanmax(a)))
    for shape in layout.get("shapes", []):
        for c in "xy":
            ref = shape.get(f"{c}ref", "")
            if ref in spans:
                spans[ref].extend(float(shape[f"{c}{i}"]) for i in (0, 1))
    decimals = {}
    for ref, v in spans.items():
        axis = layout.get(f"{ref[0]}axis{ref[1:]}", {})
        lo, hi = axis.get("domain", [0.0, 1.0])
        px = (hi - lo) * extent[ref[0]]
        span = max(v) - min(v)
        if span > 0 and px > 0 and axis.get("type") != "log":
            decimals[ref] = int(np.clip(np.ceil(-np.log10(span / px / PX_FRACTION)), 0, 6))
    data = []
    for trace in spec["data"]:
        if id(trace) in lines:
            a = {c: arrays[id(trace), c] for c in "xy"}
            trace = dict(trace)
            for c in "xy":
                d, vals = decimals.get(trace.get(f"{c}axis", c)), trace.get(c)
                if d is None or not isinstance(vals, list) or not a[c].size:
                    continue
                if isinstance(vals, Rounded) and vals.decimals <= d:
                    continue  # as coarse already
                if not all(type(v) is int for v in vals):
                    trace[c] = values(a[c], d)
        data.append(trace)
    return Figure(fig.key, fig.title, {"data": data, "layout": layout}, fig.height_px)


def take_figures(
    view: TakeView,
    tracks: Mapping[str, PlanTrack],
    max_points: int,
    config: ReportConfig | None = None,
    experiments: ExperimentsReport | None = None,
) -> list[Figure]:
    """Every figure of a take's section, in page order; without a derived file only the raw
    coordinates. ``config`` gives the window thresholds drawn (defaults when None);
    ``experiments`` adds the early-turn study."""
    figs: list[Figure | None] = [raw_coordinates(view, max_points)]
    config = ReportConfig() if config is None else config
    if view.derived is not None:
        truth = truth_on_windows(view)
        figs += [
            clean_pose(view, max_points, truth),
            discarded_histogram(view),
            spread_histograms(view, "range"),
            spread_histograms(view, "std"),
            hand_orientation(view, max_points, config.window_max_orientation_spread_deg, truth),
            spread_histogram(view),
            ik_joints(view, max_points),
            ik_residuals(view, max_points),
            ik_speed(view, max_points),
            plans_vs_source(view, tracks, max_points),
            endpoint_paths(view, tracks, max_points),
            early_turn(experiments),
        ]
    return [f for f in figs if f is not None]


# -------------------------------------------------------------------------- archive figures


def archive_distributions(reports: Sequence[TakeReport]) -> Figure | None:
    """Distributions across the takes of an archive of every number a threshold rule checks
    (:data:`demoreel.replay.report.take.RULES`), the threshold dashed: how many takes are past it."""
    read = [r for r in reports if r.summary is not None and r.checks]
    if not read:
        return None
    first = read[0].checks
    cols, n_rows = 3, -(-len(first) // 3)
    gap_x, gap_y = 0.07, 0.5 / n_rows
    w, h = (1 - gap_x * (cols - 1)) / cols, (1 - gap_y * (n_rows - 1)) / n_rows
    layout: dict = {"annotations": [], "shapes": []}
    data = []
    for i, check in enumerate(first):
        r, c = divmod(i, cols)
        sfx = "" if i == 0 else str(i + 1)
        left, top = c * (w + gap_x), 1 - r * (h + gap_y)
        scale, unit = (100.0, "cm") if check.unit == "m" else (1.0, check.unit)
        layout[f"xaxis{sfx}"] = {"domain": [left, left + w], "anchor": f"y{sfx}"}
        layout[f"yaxis{sfx}"] = {
            "domain": [top - h, top],
            "anchor": f"x{sfx}",
            "title": {"text": "takes" if c == 0 else ""},
        }
        layout["annotations"].append(_label(check.label + (f" ({unit})" if unit else ""), left + w / 2, top, "center"))
        v = np.array([rep.checks[i].value for rep in read if rep.checks[i].value is not None], np.float64) * scale
        data.append(
            {
                "type": "histogram",
                "x": values(v, 5),
                "name": check.label,
                "marker": {"color": "#1f77b4"},
                "xaxis": f"x{sfx}",
                "yaxis": f"y{sfx}",
                "showlegend": False,
                "hovertemplate": "%{y} takes at %{x}<extra></extra>",
            }
        )
        x0 = check.threshold * scale
        layout["shapes"].append(
            {
                "type": "line",
                "xref": f"x{sfx}",
                "x0": x0,
                "x1": x0,
                "yref": f"y{sfx} domain",
                "y0": 0,
                "y1": 1,
                "line": {"color": "#d62728", "dash": "dash", "width": 1},
            }
        )
    height = n_rows * 210 + 60
    layout.update({"height": height, "margin": {"l": 60, "r": 20, "t": 40, "b": 30}, "bargap": 0.05})
    title = f"Across the {len(read)} takes read: every number a [report] threshold checks (dashed red: the threshold)"
    return Figure("distributions", title, {"data": data, "layout": layout}, height)
