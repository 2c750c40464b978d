"""A task's figures (``demoreel report TASK.task.mcap``): every take's joint trajectory on the
task's phase with the model's mean and band, the takes' leave-one-out scores against the
outlier threshold, and each plan's conditioned mean and band."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import Task
from demoreel.replay.report.figures import parts
from demoreel.replay.report.figures.parts import PLAN_COLOURS, Figure, decimate, values

_PHASES = 101
_TAKE, _OUTLIER, _MEAN, _BAND = "#9aa5b1", "#d62728", "#111111", "rgba(31, 119, 180, 0.22)"
_JOINT_PX = 120


def _band(
    x: Sequence[float], lo: np.ndarray, hi: np.ndarray, row: int, name: str, colour: str, show: bool
) -> list[dict]:
    """A filled band between ``lo`` and ``hi`` on ``row``: the lower edge, then the upper filled to it."""
    common = {"type": "scatter", "mode": "lines", "xaxis": "x", "yaxis": parts.yref(row), "hoverinfo": "skip"}
    edge = {"width": 0, "color": colour}
    return [
        {**common, "x": x, "y": values(lo, 3), "line": edge, "showlegend": False, "legendgroup": name, "name": name},
        {**common, "x": x, "y": values(hi, 3), "line": edge, "fill": "tonexty", "fillcolor": colour,
         "showlegend": show, "legendgroup": name, "name": name},
    ]  # fmt: skip


def task_takes(task: Task) -> Figure:
    """Each take's joints (outliers red) on the task's phase, the model's mean and its ±2σ band."""
    p = task.model.promp
    z = np.linspace(0.0, 1.0, _PHASES)
    mean, sd = pm.mean_trajectory(p, z), pm.std_trajectory(p, z)
    x = values(100 * z, 1)
    data: list[dict] = []
    shown = {"take": False}
    for j in range(len(p.names)):
        for t in task.takes:
            data.append(
                parts.line(
                    values(100 * t.phase, 1), t.positions[:, j], f"outlier ({t.name})" if t.outlier else "takes",
                    _OUTLIER if t.outlier else _TAKE, j, width=1.6 if t.outlier else 0.8, legendgroup=t.name if t.outlier else "takes",
                    showlegend=(j == 0) if t.outlier else not shown["take"], hovertemplate=f"{t.name} %{{y:.3f}} rad<extra></extra>",
                )
            )  # fmt: skip
            shown["take"] = shown["take"] or not t.outlier
        data += _band(x, mean[:, j] - 2 * sd[:, j], mean[:, j] + 2 * sd[:, j], j, "model ±2σ", _BAND, j == 0)
        data.append(parts.line(x, mean[:, j], "model mean", _MEAN, j, width=2.0, legendgroup="mean", showlegend=j == 0))
    axes = parts.axes(len(p.names), [n.removeprefix("right_") + " (rad)" for n in p.names], gap=0.02)
    axes["xaxis"]["title"] = {"text": f"phase (% of the movement; {p.duration_s:.2f} s on average)"}
    height = len(p.names) * _JOINT_PX + 130
    title = (
        f"The {len(task.takes)} takes' IK joints on the task's phase ({task.model.alignment} alignment), "
        f"the model's mean and ±2σ band (learned from {sum(t.used for t in task.takes)}), outliers in red"
    )
    return Figure("task-takes", title, {"data": data, "layout": parts.layout(axes, height, legend=data)}, height)


def task_scores(task: Task) -> Figure:
    """The takes' leave-one-out scores, worst first, against minus the outlier threshold."""
    order = sorted(task.takes, key=lambda t: t.score)
    colours = [_OUTLIER if t.outlier else "#1f77b4" for t in order]
    trace = {
        "type": "bar",
        "x": [t.name for t in order],
        "y": values([max(t.score, -1e4) for t in order], 2),
        "marker": {"color": colours},
        "name": "score",
        "hovertemplate": "%{x}: %{y:.1f} sd<extra></extra>",
    }
    threshold = -task.model.outlier_z
    axes = {"xaxis": {"title": {"text": "take"}, "automargin": True}, "yaxis": {"title": {"text": "score (robust sd)"}}}
    shape = {"type": "line", "xref": "x domain", "x0": 0, "x1": 1, "yref": "y", "y0": threshold, "y1": threshold,
             "line": {"color": _OUTLIER, "width": 1, "dash": "dash"}}  # fmt: skip
    lay = parts.layout(axes, 340, hovermode="closest", showlegend=False, shapes=[shape])
    title = f"Leave-one-out scores (log-likelihood given its own start and goal, robust sd from the median); outlier below {threshold:g}"
    return Figure("task-scores", title, {"data": [trace], "layout": lay}, 340)


def task_plans(task: Task, max_points: int) -> Figure | None:
    """Every plan's conditioned mean and band over time, the conditioning joints marked."""
    if not task.plans:
        return None
    names = task.model.promp.names
    data: list[dict] = []
    notes = set()
    for k, (name, plan) in enumerate(sorted(task.plans.items())):
        colour = PLAN_COLOURS[k % len(PLAN_COLOURS)]
        band = task.plan_bands.get(name)
        stacked = plan.positions if band is None else np.hstack([plan.positions, band.lower, band.upper])
        t, y, note = decimate(plan.time_from_start_s, stacked, max_points)
        notes.add(note)
        x = values(t, 2)
        j_n = len(names)
        for j in range(j_n):
            if band is not None:
                fill = colour.lstrip("#")
                rgba = f"rgba({int(fill[0:2], 16)}, {int(fill[2:4], 16)}, {int(fill[4:6], 16)}, 0.2)"
                data += _band(x, y[:, j_n + j], y[:, 2 * j_n + j], j, f"{name} ±{band.sigmas:g}σ", rgba, j == 0)
            data.append(parts.line(x, y[:, j], name, colour, j, width=1.8, legendgroup=name, showlegend=j == 0))
            if band is not None and len(band.observed_phase):
                obs_t = band.observed_phase * task.model.promp.duration_s
                data.append(parts.marks(obs_t, band.observed_joints[:, j], "conditioned on", j, show=j == 0 and k == 0,
                                        legendgroup="observed", marker={"symbol": "circle-open", "size": 8, "color": colour}))  # fmt: skip
    axes = parts.axes(len(names), [n.removeprefix("right_") + " (rad)" for n in names], gap=0.02)
    height = len(names) * _JOINT_PX + 130
    title = "Plans: the conditioned mean, its band, and the joints it was conditioned on (start, goal, via-points)"
    return Figure(
        "task-plans", title, {"data": data, "layout": parts.layout(axes, height, sorted(notes), legend=data)}, height
    )


def task_figures(task: Task, max_points: int) -> list[Figure]:
    """A task's figures in page order."""
    return [f for f in (task_takes(task), task_scores(task), task_plans(task, max_points)) if f is not None]
