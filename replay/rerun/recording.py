"""The Rerun recording of a take: skeleton, cleaned poses, the Baxter arm, DMP plans, series.

Every entity is on the ``time`` timeline (seconds since the take's first frame); the 30 Hz
skeleton (and the wrist's raw records) is also on ``frame``, and what is computed per 0.5 s
window (cleaned poses, window statistics, the IK arm) on ``window``, the window's index. Everything drawn in 3D hangs off the robot's ``base`` frame:
the skeleton lives in the named frame ``person`` (robot-frame axes, origin at the
demonstrator's SpineBase, eq. 3.6), placed beside the robot by one static transform.

Data goes out column-wise (``send_columns``) in blocks of ``block_s`` seconds, so an hour of
skeleton frames is a few dozen chunks rather than 108,000 log calls. Each per-frame and
per-window entity has a ``log_*_style`` function (static, once) and a ``send_*`` function (its
rows): :func:`build_recording` sends a whole take through them, the live view
(:mod:`demoreel.replay.live`) one frame or one window at a time, so both show the same.

Entity paths (docs/commands/view.md, "What the recording shows"):

- ``/robot/baxter/...`` the URDF model (GLB meshes), ``/robot/joints/<joint>`` its right arm's joint
  transforms from ``/ik/joint_states``
- ``/skeleton/joints`` (points by tracking state), ``/skeleton/bones``,
  ``/skeleton/right_hand`` (wrist, hand, thumb), ``/skeleton/discarded`` (a ring where the
  cosine filter dropped the record)
- ``/clean/pose`` (axes), ``/clean/pose/trail``, ``/ground_truth/pose`` (synthetic takes)
- ``/plan/<NAME>/path``, ``/plan/<NAME>/tip``; with ``plan=NAME`` a ghost arm ``/plan_arm``
- ``/series/wrist/<axis>/{raw,clean,truth}``, ``/series/quat/<c>/{clean,truth}``,
  ``/series/joints/<joint>/{ik,plan/<NAME>}``, ``/series/windows/...`` (discarded fraction, ranges, stds, the records'
  orientation spread), ``/series/ik/...``
- ``/summary`` the take's summary (markdown)
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from demoreel.pipeline.clean.windows import KEPT
from demoreel.pipeline.contents import AXES, POINTS, WindowStats
from demoreel.pipeline.robot import baxter, rotations
from demoreel.replay.rerun import robot
from demoreel.replay.rerun.blueprint import FRAME, TIME, WINDOW, blueprint
from demoreel.replay.rerun.panel import summary_markdown
from demoreel.replay.take_view import TakeView, arm_order
from demoreel.schemas.arrays import PoseSeries
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_BONES, RIGHT_ARM_JOINTS

PERSON_FRAME = "person"
APPLICATION_ID = "demoreel"

# Tracking states 0 NotTracked, 1 Inferred, 2 Tracked.
STATE_RGBA = np.array([[230, 40, 40, 255], [250, 190, 30, 255], [120, 200, 120, 255]], np.uint8)
HAND_RGBA = np.array([[255, 230, 0, 255], [0, 220, 255, 255], [255, 0, 200, 255]], np.uint8)  # wrist, hand, thumb
AXIS_RGBA = np.array([[230, 40, 40, 255], [40, 200, 40, 255], [50, 90, 255, 255]], np.uint8)
HAND_JOINTS = ("WristRight", "HandRight", "ThumbRight")
JOINT_RGB = [
    (230, 25, 75),
    (60, 180, 75),
    (255, 225, 25),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
]
PLAN_RGB = [(255, 140, 0), (255, 90, 200), (120, 220, 255), (200, 255, 120)]


@dataclass(frozen=True)
class ViewOptions:
    """How a take is shown.

    Attributes
    ----------
    person_offset_m : where the demonstrator's SpineBase sits in ``base`` (x forward, y left,
        z up): by default beside the robot, on its right
    plan : the DMP plan that drives the ghost arm, or None for no ghost
    trail_s : length of the cleaned pose's trail
    block_s : seconds of data per ``send_columns`` call
    plan_hz : about how many of a plan's waypoints a second its series, its tip and the ghost
        arm show (:func:`thinned`; the endpoint path keeps them all), or None for every one. A
        DMP plan is integrated at 100 Hz: at 30 Hz, the skeleton's rate, its smooth curves
        look the same, and its rows (each carries a 16-byte row id, a time and a value) are
        most of a recording
    """

    person_offset_m: tuple[float, float, float] = (0.0, -1.3, 0.0)
    plan: str | None = None
    trail_s: float = 2.0
    block_s: float = 180.0
    plan_hz: float | None = 30.0


def _send(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    columns: Callable[[slice], Iterable[rr.ComponentColumn]],
    *,
    frames: np.ndarray | None = None,
    windows: np.ndarray | None = None,
    block: int | None = None,
) -> None:
    """Send rows ``time_s`` of ``columns(slice)`` in blocks of ``block`` rows; ``frames`` and
    ``windows`` put the rows on the ``frame`` and ``window`` timelines too."""
    n = len(time_s)
    block = block or max(n, 1)
    for start in range(0, n, block):
        sl = slice(start, min(start + block, n))
        idx = [rr.TimeColumn(TIME, duration=time_s[sl])]
        if frames is not None:
            idx.append(rr.TimeColumn(FRAME, sequence=frames[sl]))
        if windows is not None:
            idx.append(rr.TimeColumn(WINDOW, sequence=windows[sl]))
        rec.send_columns(path, indexes=idx, columns=columns(sl))


def _series_style(rec: rr.RecordingStream, path: str, name: str, color: tuple[int, ...], width: float = 1.5) -> None:
    rec.log(path, rr.SeriesLines(names=name, colors=color, widths=width), static=True)


def _series_values(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    block: int | None = None,
    frames: np.ndarray | None = None,
    windows: np.ndarray | None = None,
) -> None:
    """Rows of one scalar series; NaN values become gaps."""
    v = np.asarray(values, np.float64)
    ok = np.isfinite(v)
    t, v = np.asarray(time_s)[ok], v[ok]
    f = None if frames is None else frames[ok]
    w = None if windows is None else windows[ok]
    _send(
        rec,
        path,
        t,
        lambda sl: rr.Scalars.columns(scalars=v[sl]),
        frames=f,
        windows=w,
        block=block or _rows(t, ViewOptions.block_s),
    )


def _series(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    values: np.ndarray,
    name: str,
    color: tuple[int, ...],
    *,
    block: int | None = None,
    frames: np.ndarray | None = None,
    width: float = 1.5,
) -> None:
    """One scalar series, its style and its rows; NaN values become gaps."""
    _series_style(rec, path, name, color, width)
    _series_values(rec, path, time_s, values, block=block, frames=frames)


def thinned(time_s: np.ndarray, hz: float | None) -> np.ndarray:
    """Indices of the rows of ``time_s`` (N,) s, ascending, that show it at about ``hz`` rows a
    second: the first row of each ``1/hz`` interval, and the last row; all N for None."""
    n = len(time_s)
    if hz is None or n < 3:
        return np.arange(n)
    bins = np.floor((np.asarray(time_s, np.float64) - time_s[0]) * hz)
    first = np.flatnonzero(np.diff(bins, prepend=bins[0] - 1) != 0)
    return np.union1d(first, [n - 1])


def _rows(time_s: np.ndarray, block_s: float) -> int:
    """Rows that span about ``block_s`` seconds of ``time_s`` (one ``send_columns`` block)."""
    if len(time_s) < 2:
        return 1
    period = float(np.median(np.diff(time_s)))
    return max(int(block_s / period), 1) if period > 0 else len(time_s)


# ----------------------------------------------------------------------------------- robot


def _log_robot(rec: rr.RecordingStream, assets: robot.RobotAssets) -> list:
    """Baxter's URDF, each gripper's two fingers drawn from one mesh (:func:`robot.shared_meshes`);
    the right arm's joints."""
    tree = rr.urdf.UrdfTree.from_file_path(assets.urdf, "robot", static_transform_entity_path="/robot/tf_static")
    joints = robot.arm_joints(tree)
    chunks = list(tree.stream())
    visuals, parents = _urdf_parts(chunks)
    shared = robot.shared_meshes(visuals, parents, {j.child_link for j in joints})
    dropped = {e for others in shared.values() for e, _ in others}

    def kept(c: rr.chunk.Chunk) -> bool:  # the twins go, and the keepers' single poses
        poses = "InstancePoses3D:translations" in c.to_record_batch().schema.names
        return c.entity_path not in dropped and not (c.entity_path in shared and poses)

    rec.send_chunks([c for c in chunks if kept(c)])
    for entity, others in shared.items():
        poses = np.stack([visuals[entity].origin] + [m for _, m in others])
        quat = rotations.quat_xyzw_from_rotation(poses[:, :3, :3])
        rec.log(entity, rr.InstancePoses3D(translations=poses[:, :3, 3], quaternions=quat), static=True)
    return joints


def _urdf_parts(chunks: list) -> tuple[dict[str, robot.Visual], dict[str, tuple[str, np.ndarray]]]:
    """From a URDF tree's chunks: each visual entity's frame, mesh and origin, and each child
    frame's parent and (4, 4) pose in it."""
    rows: dict[str, dict[str, Any]] = {}  # a row of pyarrow values: lists of lists
    parents: dict[str, tuple[str, np.ndarray]] = {}
    for c in chunks:
        for row in c.to_record_batch().to_pylist():
            if "Transform3D:child_frame" in row:
                t, q = row["Transform3D:translation"], row["Transform3D:quaternion"]
                parents[row["Transform3D:child_frame"][0]] = (
                    row["Transform3D:parent_frame"][0],
                    robot.matrix(t[0], q[0]),
                )
            else:
                rows.setdefault(c.entity_path, {}).update(row)
    visuals = {
        e: robot.Visual(
            r["CoordinateFrame:frame"][0],
            bytes(r["Asset3D:blob"][0]),
            robot.matrix(r["InstancePoses3D:translations"][0], r["InstancePoses3D:quaternions"][0]),
        )
        for e, r in rows.items()
        if {"Asset3D:blob", "CoordinateFrame:frame", "InstancePoses3D:translations"} <= r.keys()
    }
    return visuals, parents


def _log_arm(
    rec: rr.RecordingStream,
    joints: list,
    prefix: str,
    time_s: np.ndarray,
    q_rad: np.ndarray,
    block: int,
    *,
    windows: np.ndarray | None = None,
) -> None:
    def cols_of(i: int) -> Callable[[slice], Iterable[rr.ComponentColumn]]:
        return lambda sl: robot.joint_columns([joints[i]], q_rad[sl, i : i + 1])[0]

    for i, joint in enumerate(joints):
        _send(rec, f"{prefix}/{joint.name}", time_s, cols_of(i), windows=windows, block=block)


# -------------------------------------------------------------------------------- skeleton
# Every per-frame and per-window entity has a style (static, logged once) and rows (sent in
# blocks here, one frame or one window at a time by the live view, demoreel.replay.live).


def log_skeleton_style(rec: rr.RecordingStream, joint_names: tuple[str, ...], opt: ViewOptions) -> None:
    """The ``person`` frame beside the robot and the skeleton entities' static styles."""
    rec.log(
        "/tf/person",
        rr.Transform3D(translation=opt.person_offset_m, parent_frame="base", child_frame=PERSON_FRAME),
        static=True,
    )
    rec.log("/skeleton/joints", rr.CoordinateFrame(PERSON_FRAME), rr.Points3D.from_fields(radii=0.02), static=True)
    bones = skeleton_bones(joint_names)
    arm = set(RIGHT_ARM_JOINTS)
    bone_rgba = [
        (255, 160, 40, 255) if joint_names[a] in arm and joint_names[c] in arm else (200, 200, 200, 255)
        for a, c in bones
    ]
    rec.log(
        "/skeleton/bones",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.LineStrips3D.from_fields(colors=bone_rgba, radii=0.008),
        static=True,
    )
    rec.log(
        "/skeleton/right_hand",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.Points3D.from_fields(
            colors=HAND_RGBA, radii=[0.035, 0.035, 0.03], labels=["wrist", "hand", "thumb"], show_labels=False
        ),
        static=True,
    )
    rec.log(
        "/skeleton/discarded",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.Points3D.from_fields(colors=[(255, 30, 30, 90)], radii=0.07),
        static=True,
    )


def skeleton_bones(joint_names: tuple[str, ...]) -> list[tuple[int, int]]:
    """The layout's bones as pairs of joint indices."""
    return [
        (joint_names.index(a), joint_names.index(b))
        for a, b in KINECT_V2_BONES
        if a in joint_names and b in joint_names
    ]


def send_skeleton(
    rec: rr.RecordingStream,
    time_s: np.ndarray,
    frames: np.ndarray,
    points_robot_m: np.ndarray,
    tracking_state: np.ndarray,
    verdict: np.ndarray,
    joint_names: tuple[str, ...],
    *,
    block: int | None = None,
) -> None:
    """Skeleton rows of N frames: joints coloured by tracking state, bones, the right hand,
    and a ring at the hand where the cleaning discarded the record.

    Parameters
    ----------
    time_s, frames : (N,) seconds since the take's first frame, and frame indices
    points_robot_m : (N, J, 3) every joint in the ``person`` frame (robot axes, origin SpineBase)
    tracking_state : (N, J) 0 NotTracked, 1 Inferred, 2 Tracked
    verdict : (N,) the cleaning's verdict per record (``KEPT`` or why not)
    """
    n, j = points_robot_m.shape[:2]
    pts = np.asarray(points_robot_m, np.float32)
    colors = STATE_RGBA[np.clip(tracking_state, 0, 2)].reshape(n * j, 4)
    flat = pts.reshape(n * j, 3)
    _send(
        rec,
        "/skeleton/joints",
        time_s,
        lambda sl: rr.Points3D.columns(
            positions=flat[sl.start * j : sl.stop * j], colors=colors[sl.start * j : sl.stop * j]
        ).partition(np.full(sl.stop - sl.start, j)),
        frames=frames,
        block=block,
    )
    bones = skeleton_bones(joint_names)
    strips = pts[:, np.array(bones)]  # (N, B, 2, 3)
    b = len(bones)
    _send(
        rec,
        "/skeleton/bones",
        time_s,
        lambda sl: rr.LineStrips3D.columns(strips=strips[sl].reshape(-1, 2, 3)).partition(
            np.full(sl.stop - sl.start, b)
        ),
        frames=frames,
        block=block,
    )
    hand = pts[:, [joint_names.index(h) for h in HAND_JOINTS]]
    hand_flat = hand.reshape(-1, 3)
    _send(
        rec,
        "/skeleton/right_hand",
        time_s,
        lambda sl: rr.Points3D.columns(positions=hand_flat[sl.start * 3 : sl.stop * 3]).partition(
            np.full(sl.stop - sl.start, 3)
        ),
        frames=frames,
        block=block,
    )
    # A ring at the hand wherever the record was discarded; an empty batch clears it.
    dropped = np.asarray(verdict) != KEPT
    ring = hand[:, 1]
    lengths = dropped.astype(np.int64)
    _send(
        rec,
        "/skeleton/discarded",
        time_s,
        lambda sl: rr.Points3D.columns(positions=ring[sl][dropped[sl]]).partition(lengths[sl]),
        frames=frames,
        block=block,
    )


def _log_skeleton(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    log_skeleton_style(rec, view.take.joint_names, opt)
    n = len(view.time_s)
    send_skeleton(
        rec,
        view.time_s,
        np.arange(n),
        view.skeleton_robot_m,
        view.take.skeleton.tracking_state,
        view.verdict,
        view.take.joint_names,
        block=_rows(view.time_s, opt.block_s),
    )


# ---------------------------------------------------------------------------------- series

_QUAT_RGB = [tuple(int(v) for v in c[:3]) for c in AXIS_RGBA] + [(200, 200, 200)]
_POINT_RGB = {"wrist": (255, 210, 0), "hand": (0, 200, 255), "thumb": (255, 0, 200)}


def log_wrist_style(rec: rr.RecordingStream, *, clean: bool = True) -> None:
    """Styles of the wrist's raw and kept records and (``clean``) the cleaned poses' series."""
    for axis in AXES:
        _series_style(rec, f"/series/wrist/{axis}/raw", f"raw {axis}", (150, 150, 150), 1.0)
        _series_style(rec, f"/series/wrist/{axis}/kept", f"kept {axis}", (90, 160, 255), 1.0)
        if clean:
            _series_style(rec, f"/series/wrist/{axis}/clean", f"clean {axis}", (255, 140, 0), 2.5)
    if clean:
        for c, comp in enumerate("xyzw"):
            _series_style(rec, f"/series/quat/{comp}/clean", f"clean {comp}", _QUAT_RGB[c], 2.5)


def send_wrist_records(
    rec: rr.RecordingStream,
    time_s: np.ndarray,
    frames: np.ndarray,
    wrist_m: np.ndarray,
    kept: np.ndarray,
    *,
    block: int | None = None,
) -> None:
    """Rows of the wrist's raw and kept series: ``wrist_m`` (N, 3) robot frame with the
    per-demonstration offsets, ``kept`` (N,) bool the cleaning kept the record."""
    for a, axis in enumerate(AXES):
        _series_values(rec, f"/series/wrist/{axis}/raw", time_s, wrist_m[:, a], frames=frames, block=block)
        _series_values(
            rec, f"/series/wrist/{axis}/kept", time_s, np.where(kept, wrist_m[:, a], np.nan), frames=frames, block=block
        )


def send_clean_series(rec: rr.RecordingStream, time_s: np.ndarray, windows: np.ndarray, pose: PoseSeries) -> None:
    """Rows of the cleaned poses' wrist and quaternion series (poses stamped ``time_s``, of
    windows ``windows``)."""
    for a, axis in enumerate(AXES):
        _series_values(rec, f"/series/wrist/{axis}/clean", time_s, pose.position[:, a], windows=windows)
    for c, comp in enumerate("xyzw"):
        _series_values(rec, f"/series/quat/{comp}/clean", time_s, pose.quat_xyzw[:, c], windows=windows)


def _log_wrist_series(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    take, d, gt = view.take, view.derived, view.take.ground_truth
    wi = take.joint_index("WristRight")
    offsets = np.asarray(view.clean.offsets)
    # raw records and truth with the same per-demonstration offset the cleaned poses carry
    raw = view.skeleton_robot_m[:, wi] + offsets
    frames = np.arange(len(raw))
    has_gt = gt is not None and len(gt) > 0
    # synthetic truth is stamped like the frames: then it goes on `frame` too
    gt_frames = frames if gt is not None and has_gt and np.array_equal(gt.stamp_ns, take.skeleton.stamp_ns) else None
    has_pose = d is not None and len(d.pose) > 0
    log_wrist_style(rec, clean=has_pose)
    send_wrist_records(rec, view.time_s, frames, raw, view.verdict == KEPT, block=_rows(view.time_s, opt.block_s))
    if has_pose:
        assert d is not None
        send_clean_series(rec, view.seconds(d.pose.stamp_ns), pose_windows(d.windows), d.pose)
    if has_gt:
        assert gt is not None
        for a, axis in enumerate(AXES):
            _series(
                rec,
                f"/series/wrist/{axis}/truth",
                view.seconds(gt.stamp_ns),
                gt.position[:, a] + offsets[a],
                f"truth {axis}",
                (60, 200, 60),
                frames=gt_frames,
                width=1.5,
            )
        for c, comp in enumerate("xyzw"):
            _series(
                rec,
                f"/series/quat/{comp}/truth",
                view.seconds(gt.stamp_ns),
                gt.quat_xyzw[:, c],
                f"truth {comp}",
                _QUAT_RGB[c],
                frames=gt_frames,
                width=1.0,
            )


def pose_windows(ws: WindowStats) -> np.ndarray:
    """(M,) the window index of each pose: the windows that have one, in order."""
    return ws.index[ws.has_pose]


def log_window_style(rec: rr.RecordingStream) -> None:
    """Styles of the per-window statistics' series."""
    _series_style(rec, "/series/windows/discarded_fraction", "discarded fraction", (230, 60, 60))
    for stat in ("range_cm", "std_cm"):
        for point in POINTS:
            for axis in AXES:
                _series_style(
                    rec,
                    f"/series/windows/{stat}/{point}/{axis}",
                    f"{stat.split('_')[0]} {point} {axis}",
                    _POINT_RGB[point],
                    1.0,
                )
    _series_style(rec, "/series/windows/orientation_spread_deg", "records' orientation spread (deg)", (120, 120, 255))


def send_window_series(rec: rr.RecordingStream, time_s: np.ndarray, ws: WindowStats) -> None:
    """Rows of the per-window statistics of K windows stamped ``time_s`` (their centres)."""
    w = ws.index
    _series_values(
        rec, "/series/windows/discarded_fraction", time_s, ws.discarded_fraction.astype(np.float64), windows=w
    )
    for stat, arr in (("range_cm", ws.range_m), ("std_cm", ws.std_m)):
        for p, point in enumerate(POINTS):
            for a, axis in enumerate(AXES):
                _series_values(rec, f"/series/windows/{stat}/{point}/{axis}", time_s, 100 * arr[:, p, a], windows=w)
    _series_values(rec, "/series/windows/orientation_spread_deg", time_s, ws.orientation_spread_deg, windows=w)


def _log_window_series(rec: rr.RecordingStream, view: TakeView) -> None:
    assert view.derived is not None
    ws = view.derived.windows
    log_window_style(rec)
    send_window_series(rec, view.seconds(ws.stamp_ns), ws)


def log_ik_style(rec: rr.RecordingStream) -> None:
    """Styles of the IK's joint and status series."""
    for i, name in enumerate(baxter.RIGHT_ARM_JOINTS):
        _series_style(rec, f"/series/joints/{name}/ik", f"{name} ik", JOINT_RGB[i], 2.0)
    _series_style(rec, "/series/ik/position_residual_mm", "position residual (mm)", (255, 140, 0))
    _series_style(rec, "/series/ik/orientation_residual_deg", "orientation residual (deg)", (0, 160, 255))
    _series_style(rec, "/series/ik/failed", "failed (1)", (230, 40, 40))
    _series_style(rec, "/series/ik/max_speed_ratio", "joint speed / velocity limit, fastest joint (1)", (250, 150, 0))


def send_ik(
    rec: rr.RecordingStream,
    joints: list,
    time_s: np.ndarray,
    windows: np.ndarray,
    q_rad: np.ndarray,
    *,
    block: int | None = None,
) -> None:
    """The arm on M IK solutions ``q_rad`` (M, 7), ``baxter.RIGHT_ARM_JOINTS`` order, and
    their joint series."""
    _log_arm(rec, joints, "/robot/joints", time_s, q_rad, block or _rows(time_s, ViewOptions.block_s), windows=windows)
    for i, name in enumerate(baxter.RIGHT_ARM_JOINTS):
        _series_values(rec, f"/series/joints/{name}/ik", time_s, q_rad[:, i], windows=windows)


def send_ik_status(
    rec: rr.RecordingStream,
    time_s: np.ndarray,
    windows: np.ndarray,
    position_residual_m: np.ndarray,
    orientation_residual_deg: np.ndarray,
    success: np.ndarray,
    max_speed_ratio: np.ndarray,
) -> None:
    """Rows of the IK status series of M poses."""
    _series_values(rec, "/series/ik/position_residual_mm", time_s, 1000 * position_residual_m, windows=windows)
    _series_values(rec, "/series/ik/orientation_residual_deg", time_s, orientation_residual_deg, windows=windows)
    _series_values(rec, "/series/ik/failed", time_s, (~np.asarray(success, bool)).astype(np.float64), windows=windows)
    _series_values(rec, "/series/ik/max_speed_ratio", time_s, max_speed_ratio, windows=windows)


def _log_ik(rec: rr.RecordingStream, view: TakeView, joints: list, opt: ViewOptions) -> None:
    d = view.derived
    assert d is not None
    js, st = d.ik_joint_states, d.ik_status
    if (js is not None and len(js)) or (st is not None and len(st)):
        log_ik_style(rec)
    if js is not None and len(js):
        q = arm_order(js.name, js.position, d.path, "/ik/joint_states")
        t = view.seconds(js.stamp_ns)
        windows = pose_windows(d.windows) if len(d.windows) and len(js) == int(d.windows.has_pose.sum()) else None
        send_ik(rec, joints, t, windows if windows is not None else np.arange(len(t)), q, block=_rows(t, opt.block_s))
    if st is not None and len(st):
        send_ik_status(
            rec,
            view.seconds(st.stamp_ns),
            st.index,
            st.position_residual_m,
            st.orientation_residual_deg,
            st.success,
            st.max_speed_ratio,
        )


def _plan_tip(view: TakeView) -> str:
    d = view.derived
    if d is not None and d.ik_status is not None and d.ik_status.tip in baxter.TIP_LINKS:
        return d.ik_status.tip
    from demoreel.pipeline.config import IkConfig

    return IkConfig().tip


def _log_plan_endpoint(
    rec: rr.RecordingStream,
    name: str,
    xyz: np.ndarray,
    time_s: np.ndarray,
    rgb: tuple[int, ...],
    shown: np.ndarray | None = None,
) -> None:
    """A plan's endpoint path ``xyz`` (N, 3) in ``base``, ``/plan/NAME/path``, and its tip moving
    along it at ``time_s`` (N,), ``/plan/NAME/tip`` (a take's plans and a task's), at the rows
    ``shown`` of it only (indices; default all)."""
    rec.log(
        f"/plan/{name}/path",
        rr.CoordinateFrame("base"),
        rr.LineStrips3D([xyz], colors=[rgb], radii=0.006, labels=[name]),
        static=True,
    )
    rec.log(
        f"/plan/{name}/tip", rr.CoordinateFrame("base"), rr.Points3D.from_fields(colors=[rgb], radii=0.025), static=True
    )
    k = np.arange(len(time_s)) if shown is None else shown
    tip, tip_t = xyz[k], time_s[k]
    _send(rec, f"/plan/{name}/tip", tip_t, lambda sl: rr.Points3D.columns(positions=tip[sl]))


def _log_plans(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions, assets: robot.RobotAssets) -> None:
    from demoreel.pipeline.robot import kinematics

    d = view.derived
    assert d is not None  # logged only with a derived file (build_recording)
    plans = d.dmp_plans or {}
    chain = None
    for n_plan, (name, plan) in enumerate(sorted(plans.items())):
        q = arm_order(plan.joint_names, plan.positions, d.path, f"/dmp/plan/{name}")
        # A plan's header stamp says where it starts in the take's time base; one stamped
        # before the take (e.g. 0) starts with the take.
        start = max(float(view.seconds(plan.stamp_ns)), 0.0)
        t_all = start + plan.time_from_start_s
        k = thinned(t_all, opt.plan_hz)
        t, q = t_all[k], q[k]
        for i, jn in enumerate(baxter.RIGHT_ARM_JOINTS):
            _series(rec, f"/series/joints/{jn}/plan/{name}", t, q[:, i], f"{jn} plan {name}", JOINT_RGB[i], width=1.0)
        path = view.plan_paths.get(name)
        if path is not None and len(path):
            xyz = path.position
            # one pose per waypoint: the waypoints' times; otherwise the poses' own stamps
            pt = t_all if len(xyz) == len(t_all) else np.maximum(view.seconds(path.stamp_ns), 0.0)
        else:  # no stored path: the plan's tip by forward kinematics
            chain = chain or kinematics.baxter_right_arm(_plan_tip(view))
            xyz, _ = kinematics.forward_kinematics(chain, q)
            pt = t
        _log_plan_endpoint(rec, name, xyz, pt, PLAN_RGB[n_plan % len(PLAN_RGB)], thinned(pt, opt.plan_hz))
        if opt.plan == name:
            ghost = rr.urdf.UrdfTree.from_file_path(
                assets.ghost_urdf,
                "plan_arm",
                frame_prefix=robot.GHOST_PREFIX,
                static_transform_entity_path="/plan_arm/tf_static",
            )
            ghost.log_urdf_to_recording(rec)
            rec.log(
                "/plan_arm/joints/base",
                rr.Transform3D(parent_frame="base", child_frame=robot.GHOST_PREFIX + "base"),
                static=True,
            )
            _log_arm(rec, robot.arm_joints(ghost), "/plan_arm/joints", t, q, len(t))


def log_pose_style(rec: rr.RecordingStream) -> None:
    """Styles of the cleaned pose (axes) and its trail."""
    rec.log(
        "/clean/pose", rr.CoordinateFrame("base"), rr.Arrows3D.from_fields(colors=AXIS_RGBA, radii=0.006), static=True
    )
    rec.log(
        "/clean/pose/trail",
        rr.CoordinateFrame("base"),
        rr.LineStrips3D.from_fields(colors=[(255, 140, 0)], radii=0.004),
        static=True,
    )


def pose_trails(position_m: np.ndarray, time_s: np.ndarray, trail_s: float) -> np.ndarray:
    """(K, m, 3) for each of K poses the positions of the last ``trail_s`` seconds of poses
    up to it (m of them at the poses' median period), padded at the start with the first."""
    k = len(position_m)
    period = float(np.median(np.diff(time_s))) if k > 1 else 1.0
    m = max(int(round(trail_s / period)) + 1, 2) if period > 0 else 2
    idx = np.clip(np.arange(k)[:, None] - np.arange(m - 1, -1, -1)[None, :], 0, None)
    return np.asarray(position_m)[idx]


def send_poses(
    rec: rr.RecordingStream,
    time_s: np.ndarray,
    windows: np.ndarray,
    pose: PoseSeries,
    trail_m: np.ndarray,
    *,
    block: int | None = None,
) -> None:
    """Rows of K cleaned poses (axes n, o, a at the wrist, frame ``base``) and their trails
    ``trail_m`` (K, m, 3) (:func:`pose_trails`)."""
    from scipy.spatial.transform import Rotation

    k = len(pose)
    if not k:
        return
    rot = Rotation.from_quat(pose.quat_xyzw).as_matrix()  # (K, 3, 3), columns n o a
    origins = np.repeat(pose.position, 3, axis=0)
    vectors = 0.12 * np.swapaxes(rot, 1, 2).reshape(k * 3, 3)
    _send(
        rec,
        "/clean/pose",
        time_s,
        lambda sl: rr.Arrows3D.columns(
            origins=origins[sl.start * 3 : sl.stop * 3], vectors=vectors[sl.start * 3 : sl.stop * 3]
        ).partition(np.full(sl.stop - sl.start, 3)),
        windows=windows,
        block=block,
    )
    _send(
        rec,
        "/clean/pose/trail",
        time_s,
        lambda sl: rr.LineStrips3D.columns(strips=trail_m[sl]),
        windows=windows,
        block=block,
    )


def _log_poses(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    d = view.derived
    assert d is not None
    pose = d.pose
    if not len(pose):
        return
    t = view.seconds(pose.stamp_ns)
    log_pose_style(rec)
    windows = pose_windows(d.windows) if len(d.windows) and len(pose) == int(d.windows.has_pose.sum()) else None
    send_poses(
        rec,
        t,
        windows if windows is not None else np.arange(len(t)),
        pose,
        pose_trails(pose.position, t, opt.trail_s),
        block=_rows(t, opt.block_s),
    )


def _log_ground_truth(rec: rr.RecordingStream, view: TakeView) -> None:
    gt = view.take.ground_truth
    if gt is None or not len(gt):
        return
    rec.log(
        "/ground_truth/path",
        rr.CoordinateFrame("base"),
        rr.LineStrips3D([gt.position + np.asarray(view.clean.offsets)], colors=[(60, 200, 60)], radii=0.002),
        static=True,
    )


# --------------------------------------------------------------------------------- builder


def recording_id_of(view: TakeView) -> str:
    """Stable per take file: reopening a take replaces its recording instead of adding one."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, str(view.take.path.resolve())))


def build_recording(
    view: TakeView,
    options: ViewOptions = ViewOptions(),
    *,
    sink: Callable[[rr.RecordingStream, rrb.Blueprint], None] | None = None,
    assets: robot.RobotAssets | None = None,
    recording_id: str | None = None,
    application_id: str = APPLICATION_ID,
) -> rr.RecordingStream:
    """Log one take into a new recording stream.

    Parameters
    ----------
    view : the take and its derived data
    options : how to show it
    sink : called with the stream and its blueprint before anything is logged, to attach a
        sink (``rec.save(path, default_blueprint=bp)``, ``rec.spawn(...)``,
        ``rec.connect_grpc(...)``); without one the stream buffers in memory
    assets : the converted robot model (default: :func:`robot.robot_assets`)
    recording_id : default :func:`recording_id_of`
    """
    d = view.derived
    if options.plan is not None and (d is None or options.plan not in (d.dmp_plans or {})):
        known = ", ".join(sorted((d.dmp_plans or {}) if d else {})) or "none"
        raise InputError(
            d.path if d is not None and d.path else view.take.path,
            f"/dmp/plan/{options.plan}",
            f"no such plan (plans: {known})",
        )
    assets = assets or robot.robot_assets()
    rec = rr.RecordingStream(application_id, recording_id=recording_id or recording_id_of(view), make_default=False)
    rr.set_log_time_enabled(False, recording=rec)
    if sink is not None:
        sink(rec, blueprint(view))
    rec.send_property("take", rr.AnyValues(name=view.name, path=str(view.take.path), label=view.take.meta.label))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    joints = _log_robot(rec, assets)
    _log_skeleton(rec, view, options)
    _log_wrist_series(rec, view, options)
    _log_ground_truth(rec, view)
    if d is not None:
        _log_poses(rec, view, options)
        _log_window_series(rec, view)
        _log_ik(rec, view, joints, options)
        _log_plans(rec, view, options, assets)
    rec.log("/summary", rr.TextDocument(summary_markdown(view), media_type=rr.MediaType.MARKDOWN), static=True)
    return rec
