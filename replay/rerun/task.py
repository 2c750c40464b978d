"""The Rerun recording of a task (``demoreel view TASK.task.mcap``): every take's joint
trajectory on the task's phase, the model's mean and ±2σ band, each plan's conditioned mean and
band, and Baxter's arm moving along the plans.

One timeline, ``time`` (as a take's recording): a take's sample at phase z is at z times the
task's mean duration, in seconds, so every take, the model and the plans share one phase axis. Entity paths:

- ``/series/<joint>/takes/<take>`` each take's joint (outliers red), ``/series/<joint>/mean`` and
  ``/series/<joint>/band/{lower,upper}`` the model's, ``/series/<joint>/plan/<NAME>`` each plan's
  mean and ``/series/<joint>/plan/<NAME>/band/{lower,upper}``
- ``/robot/...`` the URDF, its right arm on the first plan (the model's mean without a plan);
  ``/plan/<NAME>/path`` and ``/plan/<NAME>/tip`` every plan's endpoint in ``base``
- ``/summary`` the task's lines (markdown)

The robot and the arm are logged with the take recording's own functions
(:mod:`demoreel.replay.rerun.recording`).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import Task
from demoreel.replay.rerun import robot
from demoreel.replay.rerun.blueprint import TIME
from demoreel.replay.rerun.recording import (
    APPLICATION_ID,
    JOINT_RGB,
    PLAN_RGB,
    _log_arm,
    _log_plan_endpoint,
    _log_robot,
    _rows,
    _series,
)

_TAKE_RGB, _OUTLIER_RGB, _MEAN_RGB, _BAND_RGB = (150, 150, 150), (230, 40, 40), (20, 20, 20), (90, 140, 230)
_PHASES = 201


def task_recording_id(task: Task) -> str:
    """Stable per task file: reopening it replaces its recording."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "task:" + str(task.path.resolve() if task.path else task.model.label)))


def task_blueprint(task: Task) -> rrb.Blueprint:
    """The arm and the summary on the left, a tab per joint on the right, ``time`` selected."""
    tabs = [
        rrb.TimeSeriesView(name=f"{j.removeprefix('right_')} (rad)", origin=f"/series/{j}")
        for j in task.model.promp.names
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="Baxter on the plans", origin="/", contents=["/robot/**", "/plan/**"]),
                rrb.TextDocumentView(name="task", origin="/summary"),
                row_shares=[3, 1],
            ),
            rrb.Tabs(*tabs),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIME),
        collapse_panels=False,
    )


def _on_phase(
    rec: rr.RecordingStream,
    path: str,
    t: np.ndarray,
    values: np.ndarray,
    name: str,
    rgb: tuple[int, ...],
    width: float = 1.5,
) -> None:
    """One scalar series on the phase axis (``time``), NaN values left out."""
    rec.log(path, rr.SeriesLines(names=name, colors=rgb, widths=width), static=True)
    ok = np.isfinite(values)
    v, tt = values[ok], t[ok]
    rec.send_columns(path, indexes=[rr.TimeColumn(TIME, duration=tt)], columns=rr.Scalars.columns(scalars=v))


def _summary(task: Task) -> str:
    m = task.model
    lines = [f"# Task {m.label}", "", f"{len(task.takes)} takes, learned from {sum(t.used for t in task.takes)}; "
             f"{m.promp.basis_functions} basis functions per joint, {m.alignment} alignment, {m.promp.duration_s:.2f} s.", ""]  # fmt: skip
    for t in task.takes:
        if t.outlier:
            lines.append(f"- **outlier** {t.name}: score {t.score:.1f}: {t.reason}")
    for name, st in sorted(task.plan_status.items()):
        lines.append(f"- plan **{name}**: {st.status}{': ' + st.detail if st.detail else ''}")
    return "\n".join(lines)


def build_task_recording(
    task: Task,
    *,
    sink: Callable[[rr.RecordingStream, rrb.Blueprint], None] | None = None,
    assets: robot.RobotAssets | None = None,
) -> rr.RecordingStream:
    """Log a task into a new recording stream (``sink`` as for
    :func:`~demoreel.replay.rerun.recording.build_recording`)."""
    assets = assets or robot.robot_assets()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=task_recording_id(task), make_default=False)
    rr.set_log_time_enabled(False, recording=rec)
    if sink is not None:
        sink(rec, task_blueprint(task))
    rec.send_property("task", rr.AnyValues(label=task.model.label, path=str(task.path or "")))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    p = task.model.promp
    tau = p.duration_s
    z = np.linspace(0.0, 1.0, _PHASES)
    mean, sd = pm.mean_trajectory(p, z), pm.std_trajectory(p, z)
    for j, joint in enumerate(p.names):
        for take in task.takes:
            rgb = _OUTLIER_RGB if take.outlier else _TAKE_RGB
            _on_phase(
                rec,
                f"/series/{joint}/takes/{take.name}",
                take.phase * tau,
                take.positions[:, j],
                take.name,
                rgb,
                2.0 if take.outlier else 1.0,
            )
        _on_phase(rec, f"/series/{joint}/mean", z * tau, mean[:, j], "model mean", _MEAN_RGB, 2.5)
        _on_phase(rec, f"/series/{joint}/band/lower", z * tau, mean[:, j] - 2 * sd[:, j], "model -2σ", _BAND_RGB)
        _on_phase(rec, f"/series/{joint}/band/upper", z * tau, mean[:, j] + 2 * sd[:, j], "model +2σ", _BAND_RGB)
    joints = _log_robot(rec, assets)
    chain = kinematics.baxter_right_arm(task.model.tip)
    plans = sorted(task.plans.items())
    for k, (name, plan) in enumerate(plans):
        rgb = PLAN_RGB[k % len(PLAN_RGB)]
        t = plan.time_from_start_s
        band = task.plan_bands.get(name)
        for j, joint in enumerate(p.names):
            _series(rec, f"/series/{joint}/plan/{name}", t, plan.positions[:, j], f"{name}", JOINT_RGB[j], width=2.0)
            if band is not None:
                _series(
                    rec, f"/series/{joint}/plan/{name}/band/lower", t, band.lower[:, j], f"{name} -σ", rgb, width=1.0
                )
                _series(
                    rec, f"/series/{joint}/plan/{name}/band/upper", t, band.upper[:, j], f"{name} +σ", rgb, width=1.0
                )
        path = task.plan_paths.get(name)
        xyz = path.position if path is not None else kinematics.forward_kinematics(chain, plan.positions)[0]
        _log_plan_endpoint(rec, name, xyz, t, rgb)
    arm_t, arm_q = (plans[0][1].time_from_start_s, plans[0][1].positions) if plans else (z * tau, mean)
    _log_arm(rec, joints, "/robot/joints", arm_t, arm_q, _rows(arm_t, 180.0))
    rec.log("/summary", rr.TextDocument(_summary(task), media_type=rr.MediaType.MARKDOWN), static=True)
    return rec
