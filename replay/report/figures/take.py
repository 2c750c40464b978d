"""A take's figures in the order its report shows them (:func:`take_figures`), and the
archive's overview of each take (:func:`overview`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from demoreel.pipeline.config import ReportConfig
from demoreel.replay.report.plans import PlanTrack
from demoreel.replay.take_view import TakeView

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport
from demoreel.replay.report.figures.clean import (
    clean_pose,
    discarded_histogram,
    hand_orientation,
    raw_coordinates,
    spread_histogram,
    spread_histograms,
)
from demoreel.replay.report.figures.dmp import early_turn, endpoint_paths, plans_vs_source
from demoreel.replay.report.figures.ik import ik_joints, ik_residuals, ik_speed
from demoreel.replay.report.figures.parts import Figure, Rounded, truth_on_windows, values

PAGE_WIDTH_PX = 1150.0  # a figure's width on the page (its max-width less the margins)


PX_FRACTION = 1.0


def _numbers(vals: object) -> np.ndarray:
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
            xy = {c: arrays[id(trace), c] for c in "xy"}
            trace = dict(trace)
            for c in "xy":
                d, vals = decimals.get(trace.get(f"{c}axis", c)), trace.get(c)
                if d is None or not isinstance(vals, list) or not xy[c].size:
                    continue
                if isinstance(vals, Rounded) and vals.decimals <= d:
                    continue  # as coarse already
                if not all(type(v) is int for v in vals):
                    trace[c] = values(xy[c], d)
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
