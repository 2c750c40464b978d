"""The cleaning's figures: raw coordinates with the discarded records (the thesis's Figures
5.1, 5.9), the cleaned pose (5.5, 5.13), the histograms per window (5.2-5.4, 5.10-5.12), the
hand orientation and its records' spread."""

from __future__ import annotations

from typing import Any

import numpy as np

from demoreel.pipeline.clean.windows import COSINE, KEPT, OTHER_BODY, TRACKING_STATE, UNDEFINED
from demoreel.pipeline.contents import AXES, POINTS
from demoreel.replay.report.figures import parts
from demoreel.replay.report.figures.parts import (
    AXIS_COLOURS,
    POINT_COLOURS,
    QUAT_COLOURS,
    ROW_PX,
    VERDICT_COLOURS,
    VERDICT_LABELS,
    Figure,
    downsample,
    truth_on_windows,
    values,
)
from demoreel.replay.take_view import TakeView

_POINT_JOINTS = ("WristRight", "HandRight", "ThumbRight")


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
                parts.line(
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
    codes = (COSINE, UNDEFINED, TRACKING_STATE) + ((OTHER_BODY,) if (view.verdict == OTHER_BODY).any() else ())
    for row, code in enumerate(codes):
        tm = t[view.verdict == code]
        if len(tm) > max_points:  # one mark per display bin
            tm = (np.unique(np.floor(tm / width)) + 0.5) * width
            marks_note = "discarded records: one mark per bin"
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": values(tm, 2),
                # every mark on its rule's row: plotly.js reads dy 0 as unset (1), so y is given
                "y": [row] * len(tm),
                "name": f"discarded: {VERDICT_LABELS[code]} ({int((view.verdict == code).sum())})",
                "marker": {"symbol": "line-ns-open", "size": 10, "color": VERDICT_COLOURS[code]},
                "xaxis": "x",
                "yaxis": "y4",
                "hovertemplate": f"{VERDICT_LABELS[code]} at %{{x:.3f}} s<extra></extra>",
            }
        )
    axes = parts.axes(4, ["wrist (m)", "hand (m)", "thumb (m)", "discarded"], heights=[1, 1, 1, 0.45])
    axes["yaxis4"].update({"range": [-0.5, len(codes) - 0.5], "showticklabels": False, "zeroline": False})
    kept = int((view.verdict == KEPT).sum())
    title = f"Raw coordinates of wrist, hand and thumb (robot frame, from SpineBase); {len(t) - kept} of {len(t)} records discarded (Figure 5.1)"
    return Figure(
        "raw",
        title,
        {"data": data, "layout": parts.layout(axes, 3 * ROW_PX + 140, [note, marks_note])},
        3 * ROW_PX + 140,
    )


def clean_pose(view: TakeView, max_points: int, truth: Any = parts.NOT_GIVEN) -> Figure:
    """Figure 5.5: the cleaned pose per window, position (with the offsets) and quaternion,
    against the ground truth (plus the offsets) where the take has it; gaps where a window
    has no pose."""
    d = view.derived
    assert d is not None  # the report draws it only with a derived file
    t = parts.window_grid(view)
    pos = parts.on_windows(view, d.pose.stamp_ns, d.pose.position)
    quat = parts.on_windows(view, d.pose.stamp_ns, d.pose.quat_xyzw)
    cols = [pos, quat]
    truth = truth_on_windows(view) if truth is parts.NOT_GIVEN else truth
    if truth is not None:
        gp, gq = truth[0], truth[1].copy()
        # q and -q are one rotation: draw the truth in the cleaned pose's hemisphere
        flip = np.nansum(gq * quat, axis=1) < 0
        gq[flip] *= -1
        cols += [gp, gq]
    ts, ys, note = downsample(t, np.concatenate(cols, axis=1), max_points)
    x = values(ts, 2)
    data = [parts.line(x, ys[:, a], f"position {axis}", AXIS_COLOURS[a], 0) for a, axis in enumerate(AXES)]
    data += [parts.line(x, ys[:, 3 + i], f"quat {c}", QUAT_COLOURS[i], 1) for i, c in enumerate("xyzw")]
    if len(cols) > 2:
        data += [
            parts.line(x, ys[:, 7 + a], f"truth {axis}", AXIS_COLOURS[a], 0, dash="dot", opacity=0.8)
            for a, axis in enumerate(AXES)
        ]
        data += [
            parts.line(x, ys[:, 10 + i], f"truth quat {c}", QUAT_COLOURS[i], 1, dash="dot", opacity=0.8)
            for i, c in enumerate("xyzw")
        ]
    axes = parts.axes(2, ["position (m, base)", "orientation (quaternion)"])
    title = f"Cleaned pose per {view.clean.window_s:g} s window: wrist position and hand orientation, robot frame base (Figure 5.5)"
    if len(cols) > 2:
        title += "; dotted: ground truth"
    return Figure(
        "pose", title, {"data": data, "layout": parts.layout(axes, 2 * ROW_PX + 150, [note])}, 2 * ROW_PX + 150
    )


def discarded_histogram(view: TakeView) -> Figure | None:
    """Figure 5.2: windows by the fraction of their records discarded (``/clean/histograms``)."""
    return parts.histogram(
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
    hs = view.derived.histograms if view.derived is not None else {}
    if not all(f"{kind}/{p}/{a}" in hs for p in POINTS for a in AXES):
        return None
    data = [
        parts.bars(hs[f"{kind}/{p}/{a}"], p, POINT_COLOURS[i], c, scale=100.0)
        for c, a in enumerate(AXES)
        for i, p in enumerate(POINTS)
    ]
    what = "max − min range" if kind == "range" else "standard deviation"
    axes = parts.grid(3, [f"{what}, {a} (cm)" for a in AXES], "windows")
    layout = parts.layout(axes, 320, barmode="group", hovermode="closest")
    number = "5.3" if kind == "range" else "5.4"
    title = f"{what.capitalize()} of the kept records per {view.clean.window_s:g} s window, per axis (Figure {number})"
    return Figure(f"hist-{kind}", title, {"data": data, "layout": layout}, 320)


def _angle_deg(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """(K,) angle of the rotation between unit quaternions q1 and q2 (K, 4), degrees."""
    dot = np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


def hand_orientation(
    view: TakeView, max_points: int, spread_limit_deg: float | None = None, truth: Any = parts.NOT_GIVEN
) -> Figure | None:
    """The hand orientation over time, which the thesis could not show: its angle from the
    take's first pose with the outlier windows marked (the cleaning flagged them and filled
    them from their neighbours), the turn between consecutive windows (the thumb's jitter shows
    here), the error against the ground truth where the take has it, and the angular spread of
    each window's kept records (``/clean/windows``) against ``spread_limit_deg`` (dashed)."""
    d = view.derived
    if d is None or not len(d.pose):
        return None
    ws = d.windows
    t = parts.window_grid(view)
    quat = parts.on_windows(view, d.pose.stamp_ns, d.pose.quat_xyzw)
    from_first = _angle_deg(quat, d.pose.quat_xyzw[0])
    step = np.full(len(t), np.nan)
    step[1:] = _angle_deg(quat[1:], quat[:-1])
    cols = [from_first[:, None], step[:, None]]
    truth = truth_on_windows(view) if truth is parts.NOT_GIVEN else truth
    if truth is not None:
        gq = truth[1]
        cols += [_angle_deg(gq, gq[np.argmax(ws.has_pose)])[:, None], _angle_deg(quat, gq)[:, None]]
    cols.append(np.asarray(ws.orientation_spread_deg, np.float64)[:, None])
    ts, ys, note = downsample(t, np.concatenate(cols, axis=1), max_points)
    x = values(ts, 2)
    data = [
        parts.line(x, ys[:, 0], "from the first pose", "#1f77b4", 0, decimals=2),
        parts.line(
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
        data.insert(1, parts.line(x, ys[:, 2], "truth, from its first pose", "#1f77b4", 0, decimals=2, dash="dot"))
        data.append(parts.line(x, ys[:, 3], "error against the truth", "#d62728", 2, decimals=2))
        titles.append("error (deg)")
    spread_row = len(titles)
    data.append(parts.line(x, ys[:, -1], "kept records' spread", "#8c564b", spread_row, decimals=1))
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
    shapes = [] if spread_limit_deg is None else [parts.hline(spread_limit_deg, spread_row, "#d62728")]
    axes = parts.axes(len(titles), titles)
    if spread_limit_deg is not None:  # the threshold in view: autorange ignores shapes
        top = max(spread_limit_deg, float(np.nanmax(ys[:, -1], initial=0.0)))
        axes[f"yaxis{spread_row + 1}"]["range"] = [0.0, 1.08 * top]
    title = "Hand orientation R = [n o a] over time: angle from the first pose (outlier windows marked), turn between windows"
    title += ", error against the ground truth" if truth is not None else ""
    title += ", the kept records' spread per window"
    if spread_limit_deg is not None:
        title += f" (dashed: [report] window_max_orientation_spread_deg {spread_limit_deg:g})"
    height = len(titles) * ROW_PX + 110
    layout = parts.layout(axes, height, [note], legend=data, shapes=shapes)
    return Figure("orientation", title, {"data": data, "layout": layout}, height)


def spread_histogram(view: TakeView) -> Figure | None:
    """Windows by the angular spread of their kept records' orientations (``/clean/histograms``
    ``orientation_spread``): a quality figure the thesis did not have."""
    return parts.histogram(
        view,
        "orientation_spread",
        "hist-spread",
        "#8c564b",
        "RMS angle of the kept records' R = [n o a] from the window's (deg)",
        f"Orientation spread of the kept records per {view.clean.window_s:g} s window, over the windows with a pose",
    )
