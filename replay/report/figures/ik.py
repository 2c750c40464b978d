"""The IK stage's figures: joint trajectories against the URDF limits, residuals against the
success tolerances, joint speeds against the velocity limits."""

from __future__ import annotations

import numpy as np

from demoreel.pipeline.robot import baxter
from demoreel.replay.report.figures import parts
from demoreel.replay.report.figures.parts import ROW_PX, Figure, downsample, values
from demoreel.replay.take_view import TakeView, arm_order, derived_config


def ik_joints(view: TakeView, max_points: int) -> Figure | None:
    """IK joint trajectories of Baxter's right arm against the URDF limits (dotted), failed
    poses marked."""
    d = view.derived
    if d is None:
        return None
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
            parts.line(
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
        shapes += [parts.limit_line(lo, i), parts.limit_line(hi, i)]
    if st is not None and len(st) == len(js) and (~st.success).any():
        bad = ~st.success
        for i in range(len(baxter.RIGHT_ARM_JOINTS)):
            data.append(parts.marks(t[bad], q[bad, i], f"failed pose ({int(bad.sum())})", i, show=i == 0))
    axes = parts.axes(7, [j.removeprefix("right_") + " (rad)" for j in baxter.RIGHT_ARM_JOINTS], gap=0.02)
    height = 7 * 110 + 110
    title = f"IK joint trajectories, Baxter right arm (tip {st.tip if st is not None else '?'}), against the joint limits (dotted grey)"
    return Figure(
        "ik-joints", title, {"data": data, "layout": parts.layout(axes, height, [note], shapes=shapes)}, height
    )


def ik_residuals(view: TakeView, max_points: int) -> Figure | None:
    """IK residuals per pose, position (mm) and orientation (deg), log scale, against the
    success tolerances of the config that made the file (dashed)."""
    d = view.derived
    st = None if d is None else d.ik_status
    if st is None or not len(st):
        return None
    t = view.seconds(st.stamp_ns)
    res = np.column_stack([1000 * st.position_residual_m, st.orientation_residual_deg])
    res = np.maximum(res, 1e-3)  # log axes: 1 µm and 0.001 deg are the floor shown
    ts, ys, note = downsample(t, res, max_points)
    x = values(ts, 2)
    ik = derived_config(d).ik
    data = [
        parts.line(
            x, ys[:, 0], "position residual", "#1f77b4", 0, decimals=3, mode="lines+markers", marker={"size": 4}
        ),
        parts.line(
            x, ys[:, 1], "orientation residual", "#9467bd", 1, decimals=3, mode="lines+markers", marker={"size": 4}
        ),
    ]
    bad = ~st.success
    if bad.any():
        for row in (0, 1):
            data.append(
                parts.marks(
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
    axes = parts.axes(2, ["position (mm)", "orientation (deg)"])
    axes["yaxis"]["type"] = axes["yaxis2"]["type"] = "log"
    shapes = [parts.hline(1000 * ik.position_tolerance_m, 0), parts.hline(ik.orientation_tolerance_deg, 1)]
    title = f"IK residuals per pose (log scale); dashed: the success tolerances {1000 * ik.position_tolerance_m:g} mm and {ik.orientation_tolerance_deg:g} deg"
    return Figure(
        "ik-residuals",
        title,
        {"data": data, "layout": parts.layout(axes, 2 * ROW_PX + 110, [note], shapes=shapes)},
        2 * ROW_PX + 110,
    )


def ik_speed(view: TakeView, max_points: int) -> Figure | None:
    """The velocity check of ``/ik/status``: per step between consecutive poses, the fastest
    joint's speed over its URDF velocity limit, against 1 (dotted); steps over it marked."""
    st = None if view.derived is None else view.derived.ik_status
    if st is None or len(st) < 2:
        return None
    t = view.seconds(st.stamp_ns)[1:]
    ratio = np.asarray(st.max_speed_ratio, np.float64)[1:]
    ts, ys, note = downsample(t, ratio[:, None], max_points)
    text = list(st.fastest_joint[1:]) if len(t) <= max_points else None
    line = parts.line(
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
            parts.marks(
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
    axes = parts.axes(1, ["speed / limit"])
    axes["yaxis"]["range"] = [0.0, 1.08 * max(1.0, float(np.nanmax(ratio, initial=0.0)))]  # the limit in view
    layout = parts.layout(axes, ROW_PX + 140, [note], shapes=[parts.limit_line(1.0, 0)])
    title = (
        "IK joint speeds: per step between poses, the fastest joint's speed over its URDF velocity limit "
        "(dotted: the limit)"
    )
    return Figure("ik-speed", title, {"data": data, "layout": layout}, ROW_PX + 140)
