"""The default layout of a take's recording: the 3D view and the summary on the left, the wrist
and a tab strip of time series on the right, the ``time`` timeline selected."""

from __future__ import annotations

import rerun.blueprint as rrb

from demoreel.pipeline.contents import AXES
from demoreel.replay.take_view import TakeView

# the timelines: seconds since the take's first frame, frame index, window index
TIME, FRAME, WINDOW = "time", "frame", "window"


def blueprint(view: TakeView) -> rrb.Blueprint:
    """3D view and summary on the left, time series on the right, ``time`` selected."""
    d = view.derived
    return layout(
        cleaned=d is not None,
        joints=d is not None and (d.ik_joint_states is not None or bool(d.dmp_plans)),
        ik=d is not None and d.ik_status is not None,
    )


def layout(*, cleaned: bool, joints: bool, ik: bool, live: bool = False) -> rrb.Blueprint:
    """The blueprint of a recording that has windows and poses (``cleaned``), joint series
    (``joints``: IK or plans) and IK residuals (``ik``): :func:`blueprint` for a take, and the
    live view's (which has all three, and whose time cursor follows the newest data)."""
    tabs = [rrb.TimeSeriesView(name="quaternion", origin="/series/quat")]
    if joints:
        tabs.insert(0, rrb.TimeSeriesView(name="joints: IK vs plans (rad)", origin="/series/joints"))
    if cleaned:
        tabs += [
            rrb.TimeSeriesView(name="windows: discarded fraction", origin="/series/windows/discarded_fraction"),
            rrb.TimeSeriesView(name="windows: range (cm)", origin="/series/windows/range_cm"),
            rrb.TimeSeriesView(name="windows: std (cm)", origin="/series/windows/std_cm"),
            rrb.TimeSeriesView(
                name="windows: orientation spread (deg)", origin="/series/windows/orientation_spread_deg"
            ),
        ]
        if ik:
            tabs.append(rrb.TimeSeriesView(name="IK residuals", origin="/series/ik"))
    eye = rrb.EyeControls3D(position=(2.3, -2.9, 1.1), look_target=(0.3, -0.7, 0.0), eye_up=(0, 0, 1))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name="robot and demonstrator",
                    origin="/",
                    eye_controls=eye,
                    contents=["/robot/**", "/skeleton/**", "/clean/**", "/plan/**", "/plan_arm/**", "/ground_truth/**"],
                ),
                rrb.TextDocumentView(name="summary", origin="/summary"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                *[
                    rrb.TimeSeriesView(name=f"wrist {a} (m): raw, kept, clean", origin=f"/series/wrist/{a}")
                    for a in AXES
                ],
                rrb.Tabs(*tabs),
                row_shares=[1, 1, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIME, play_state="following") if live else rrb.TimePanel(timeline=TIME),
        collapse_panels=False,
    )
