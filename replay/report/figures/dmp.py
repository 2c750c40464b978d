"""The DMP stage's figures: source against planned joint trajectories (the thesis's Figures
5.6-5.8, 5.14-5.17), endpoint paths, and the early-turn study (5.17 as a number)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from demoreel.pipeline.robot import baxter
from demoreel.replay.report.plans import PlanTrack
from demoreel.replay.take_view import TakeView, arm_order

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport
from demoreel.replay.report.figures import parts
from demoreel.replay.report.figures.parts import Figure, decimate, downsample, values


def _plan_label(view: TakeView, name: str) -> str:
    """``plan NAME`` and, when the file records its status, its mode and status."""
    st = (view.derived.dmp_plan_status or {}).get(name) if view.derived is not None else None
    return f"plan {name}" if st is None else f"plan {name} ({st.mode}, {st.status})"


def plans_vs_source(view: TakeView, tracks: Mapping[str, PlanTrack], max_points: int) -> Figure | None:
    """Figures 5.6-5.8 and 5.14-5.17: per joint, the demonstration's IK trajectory (the DMP's
    source) against every plan, on the take's timeline, each labelled with its status; where a
    plan leaves a URDF limit (``limits-violated``), a mark on that joint at that time; plans
    without a trajectory (``ik-failed``) are named on the figure."""
    d = view.derived
    if d is None or not tracks:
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
            parts.line(x, qs[:, i], "source (IK)", "#222", i, width=2.0, legendgroup="source", showlegend=i == 0)
            for i in range(7)
        ]
    cut = []
    for n, (name, track) in enumerate(tracks.items()):
        ts, qs, note = decimate(track.time_s, track.q_rad, max(max_points // 2, 2))
        cut += [note.removeprefix("shown: ")] if note else []
        x = values(ts, 2)
        colour, dash = parts.plan_style(n)
        label = _plan_label(view, name)
        data += [
            parts.line(x, qs[:, i], label, colour, i, dash=dash, legendgroup=name, showlegend=i == 0) for i in range(7)
        ]
        st = statuses.get(name)
        if st is not None and st.violated_joint in baxter.RIGHT_ARM_JOINTS and np.isfinite(st.violated_time_s):
            j = baxter.RIGHT_ARM_JOINTS.index(st.violated_joint)
            at = track.time_s[0] + st.violated_time_s
            data.append(
                parts.marks(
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
    axes = parts.axes(7, [j.removeprefix("right_") + " (rad)" for j in baxter.RIGHT_ARM_JOINTS], gap=0.02)
    height = 7 * 110 + 110 + 20 * (parts.legend_rows(data) - 1)
    shapes = [parts.limit_line(v, i) for i, lim in enumerate(baxter.RIGHT_ARM_LIMITS_RAD) for v in lim]
    title = (
        "Source against planned joint trajectories, per joint (Figures 5.6–5.8, 5.14–5.17); dotted grey: the joint "
        "limits, a cross where a plan leaves one"
    )
    layout = parts.layout(axes, height, notes, legend=data, shapes=shapes)
    return Figure("plans", title, {"data": data, "layout": layout}, height)


def endpoint_paths(view: TakeView, tracks: Mapping[str, PlanTrack], max_points: int) -> Figure | None:
    """The generalisation: the demonstration's endpoint path (``/clean/pose``) and each plan's
    (its stored path, else forward kinematics), seen from the front (y left, z up) and from
    above (y left, x forward); circles mark the starts, squares the goals."""
    d = view.derived
    if d is None or not tracks:
        return None
    paths = []
    if len(d.pose):
        paths.append(("demonstration", "#222", "solid", d.pose.position))
    paths += [
        (_plan_label(view, name), *parts.plan_style(n), t.endpoint_m)
        for n, (name, t) in enumerate(tracks.items())
        if len(t.endpoint_m)
    ]
    data = []
    notes = []
    cut = 0
    for name, colour, dash, xyz in paths:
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
    axes = parts.grid(2, ["front view: y, left (m, base)", "top view: y, left (m, base)"], "")
    axes["yaxis"]["title"] = {"text": "z (m)"}
    axes["yaxis2"]["title"] = {"text": "x (m)"}
    axes["yaxis"].update(scaleanchor="x", scaleratio=1)
    axes["yaxis2"].update(scaleanchor="x2", scaleratio=1)
    axes["xaxis"]["autorange"] = axes["xaxis2"]["autorange"] = "reversed"  # left on the left, facing the robot's back
    if cut:
        notes.append(f"paths shown: one point in k, at most {max(max_points // 2, 2):,} ({cut} of {len(paths)} cut)")
    height = 420 + 20 * (parts.legend_rows(data) - 1)
    layout = parts.layout(axes, height, notes, legend=data, hovermode="closest")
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
    layout = parts.layout(axes, 340, hovermode="closest", shapes=[shape])
    what = (
        f"ρ (ρ_demo {experiments.rho_demo:.3f})" if valid else "ρ relative (ρ_demo ≥ 0.3: ρ does not measure it here)"
    )
    title = (
        f"Early turn (the thesis's Figure 5.17 as a number, `demoreel experiments`): {what} of each plan against the "
        f"end turn; dashed: the goal {goal:.2f}"
    )
    return Figure("early-turn", title, {"data": data, "layout": layout}, 340)
