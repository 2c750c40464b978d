"""The Rerun recording of a take: skeleton, cleaned poses, the Baxter arm, DMP plans, series.

Every entity is on the ``time`` timeline (seconds since the take's first frame); the 30 Hz
skeleton is also on ``frame``. Everything drawn in 3D hangs off the robot's ``base`` frame:
the skeleton lives in the named frame ``person`` (robot-frame axes, origin at the
demonstrator's SpineBase, eq. 3.6), placed beside the robot by one static transform.

Data goes out column-wise (``send_columns``) in blocks of ``block_s`` seconds, so an hour of
skeleton frames is a few dozen chunks rather than 108,000 log calls.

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
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from demoreel.pipeline.clean.windows import KEPT
from demoreel.pipeline.contents import AXES, POINTS
from demoreel.pipeline.robot import baxter
from demoreel.replay.rerun import robot
from demoreel.replay.rerun.blueprint import FRAME, TIME, blueprint
from demoreel.replay.rerun.summary import summary_markdown
from demoreel.replay.take_view import TakeView, arm_order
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
    """

    person_offset_m: tuple[float, float, float] = (0.0, -1.3, 0.0)
    plan: str | None = None
    trail_s: float = 2.0
    block_s: float = 180.0


def _send(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    columns: Callable[[slice], list],
    *,
    frames: np.ndarray | None = None,
    block: int | None = None,
) -> None:
    """Send rows ``time_s`` of ``columns(slice)`` in blocks of ``block`` rows."""
    n = len(time_s)
    block = block or max(n, 1)
    for start in range(0, n, block):
        sl = slice(start, min(start + block, n))
        idx = [rr.TimeColumn(TIME, duration=time_s[sl])]
        if frames is not None:
            idx.append(rr.TimeColumn(FRAME, sequence=frames[sl]))
        rec.send_columns(path, indexes=idx, columns=columns(sl))


def _series(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    values: np.ndarray,
    name: str,
    color,
    *,
    block: int | None = None,
    frames: np.ndarray | None = None,
    width: float = 1.5,
) -> None:
    """One scalar series; NaN values become gaps."""
    ok = np.isfinite(values)
    rec.log(path, rr.SeriesLines(names=name, colors=color, widths=width), static=True)
    t, v = time_s[ok], np.asarray(values, np.float64)[ok]
    f = None if frames is None else frames[ok]
    _send(
        rec,
        path,
        t,
        lambda sl: rr.Scalars.columns(scalars=v[sl]),
        frames=f,
        block=block or _rows(t, ViewOptions.block_s),
    )


def _rows(time_s: np.ndarray, block_s: float) -> int:
    """Rows that span about ``block_s`` seconds of ``time_s`` (one ``send_columns`` block)."""
    if len(time_s) < 2:
        return 1
    period = float(np.median(np.diff(time_s)))
    return max(int(block_s / period), 1) if period > 0 else len(time_s)


# ----------------------------------------------------------------------------------- robot


def _log_robot(rec: rr.RecordingStream, assets: robot.RobotAssets) -> list:
    tree = rr.urdf.UrdfTree.from_file_path(assets.urdf, "robot", static_transform_entity_path="/robot/tf_static")
    tree.log_urdf_to_recording(rec)
    return robot.arm_joints(tree)


def _log_arm(
    rec: rr.RecordingStream, joints: list, prefix: str, time_s: np.ndarray, q_rad: np.ndarray, block: int
) -> None:
    def cols_of(i: int):
        return lambda sl: robot.joint_columns([joints[i]], q_rad[sl, i : i + 1])[0]

    for i, joint in enumerate(joints):
        _send(rec, f"{prefix}/{joint.name}", time_s, cols_of(i), block=block)


# -------------------------------------------------------------------------------- skeleton


def _log_skeleton(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    take = view.take
    n, j = view.skeleton_robot_m.shape[:2]
    t, frames = view.time_s, np.arange(n)
    block = _rows(t, opt.block_s)
    rec.log(
        "/tf/person",
        rr.Transform3D(translation=opt.person_offset_m, parent_frame="base", child_frame=PERSON_FRAME),
        static=True,
    )
    pts = view.skeleton_robot_m.astype(np.float32)
    state = np.clip(take.skeleton.tracking_state, 0, 2)
    colors = STATE_RGBA[state].reshape(n * j, 4)
    flat = pts.reshape(n * j, 3)
    rec.log("/skeleton/joints", rr.CoordinateFrame(PERSON_FRAME), rr.Points3D.from_fields(radii=0.02), static=True)
    _send(
        rec,
        "/skeleton/joints",
        t,
        lambda sl: rr.Points3D.columns(
            positions=flat[sl.start * j : sl.stop * j], colors=colors[sl.start * j : sl.stop * j]
        ).partition(np.full(sl.stop - sl.start, j)),
        frames=frames,
        block=block,
    )

    names = take.joint_names
    bones = [(names.index(a), names.index(b)) for a, b in KINECT_V2_BONES if a in names and b in names]
    ends = np.array(bones)
    strips = pts[:, ends]  # (N, B, 2, 3)
    b = len(bones)
    arm = set(RIGHT_ARM_JOINTS)
    bone_rgba = [(255, 160, 40, 255) if names[a] in arm and names[c] in arm else (200, 200, 200, 255) for a, c in bones]
    rec.log(
        "/skeleton/bones",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.LineStrips3D.from_fields(colors=bone_rgba, radii=0.008),
        static=True,
    )
    _send(
        rec,
        "/skeleton/bones",
        t,
        lambda sl: rr.LineStrips3D.columns(strips=strips[sl].reshape(-1, 2, 3)).partition(
            np.full(sl.stop - sl.start, b)
        ),
        frames=frames,
        block=block,
    )

    hand = pts[:, [names.index(h) for h in HAND_JOINTS]]
    rec.log(
        "/skeleton/right_hand",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.Points3D.from_fields(
            colors=HAND_RGBA, radii=[0.035, 0.035, 0.03], labels=["wrist", "hand", "thumb"], show_labels=False
        ),
        static=True,
    )
    hand_flat = hand.reshape(-1, 3)
    _send(
        rec,
        "/skeleton/right_hand",
        t,
        lambda sl: rr.Points3D.columns(positions=hand_flat[sl.start * 3 : sl.stop * 3]).partition(
            np.full(sl.stop - sl.start, 3)
        ),
        frames=frames,
        block=block,
    )

    # A ring at the hand wherever the record was discarded; an empty batch clears it.
    dropped = view.verdict != KEPT
    ring = hand[:, 1]
    rec.log(
        "/skeleton/discarded",
        rr.CoordinateFrame(PERSON_FRAME),
        rr.Points3D.from_fields(colors=[(255, 30, 30, 90)], radii=0.07),
        static=True,
    )
    lengths = dropped.astype(np.int64)
    _send(
        rec,
        "/skeleton/discarded",
        t,
        lambda sl: rr.Points3D.columns(positions=ring[sl][dropped[sl]]).partition(lengths[sl]),
        frames=frames,
        block=block,
    )


# ---------------------------------------------------------------------------------- series


def _log_wrist_series(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    take, d, gt = view.take, view.derived, view.take.ground_truth
    wi = take.joint_index("WristRight")
    offsets = np.asarray(view.clean.offsets)
    # raw records and truth with the same per-demonstration offset the cleaned poses carry
    raw = view.skeleton_robot_m[:, wi] + offsets
    block = _rows(view.time_s, opt.block_s)
    frames = np.arange(len(raw))
    kept = view.verdict == KEPT
    has_gt = gt is not None and len(gt) > 0
    # synthetic truth is stamped like the frames: then it goes on `frame` too
    gt_frames = frames if has_gt and np.array_equal(gt.stamp_ns, take.skeleton.stamp_ns) else None
    has_pose = d is not None and len(d.pose) > 0
    for a, axis in enumerate(AXES):
        _series(
            rec,
            f"/series/wrist/{axis}/raw",
            view.time_s,
            raw[:, a],
            f"raw {axis}",
            (150, 150, 150),
            frames=frames,
            block=block,
            width=1.0,
        )
        _series(
            rec,
            f"/series/wrist/{axis}/kept",
            view.time_s,
            np.where(kept, raw[:, a], np.nan),
            f"kept {axis}",
            (90, 160, 255),
            frames=frames,
            block=block,
            width=1.0,
        )
        if has_pose:
            _series(
                rec,
                f"/series/wrist/{axis}/clean",
                view.seconds(d.pose.stamp_ns),
                d.pose.position[:, a],
                f"clean {axis}",
                (255, 140, 0),
                width=2.5,
            )
        if has_gt:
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
    quat_rgb = [tuple(int(v) for v in c[:3]) for c in AXIS_RGBA] + [(200, 200, 200)]
    for c, comp in enumerate("xyzw"):
        if has_pose:
            _series(
                rec,
                f"/series/quat/{comp}/clean",
                view.seconds(d.pose.stamp_ns),
                d.pose.quat_xyzw[:, c],
                f"clean {comp}",
                quat_rgb[c],
                width=2.5,
            )
        if has_gt:
            _series(
                rec,
                f"/series/quat/{comp}/truth",
                view.seconds(gt.stamp_ns),
                gt.quat_xyzw[:, c],
                f"truth {comp}",
                quat_rgb[c],
                frames=gt_frames,
                width=1.0,
            )


def _log_window_series(rec: rr.RecordingStream, view: TakeView) -> None:
    ws = view.derived.windows
    t = view.seconds(ws.stamp_ns)
    _series(
        rec,
        "/series/windows/discarded_fraction",
        t,
        ws.discarded_fraction.astype(np.float64),
        "discarded fraction",
        (230, 60, 60),
    )
    colors = {"wrist": (255, 210, 0), "hand": (0, 200, 255), "thumb": (255, 0, 200)}
    for stat, arr in (("range_cm", ws.range_m), ("std_cm", ws.std_m)):
        for p, point in enumerate(POINTS):
            for a, axis in enumerate(AXES):
                _series(
                    rec,
                    f"/series/windows/{stat}/{point}/{axis}",
                    t,
                    100 * arr[:, p, a],
                    f"{stat.split('_')[0]} {point} {axis}",
                    colors[point],
                    width=1.0,
                )
    _series(
        rec,
        "/series/windows/orientation_spread_deg",
        t,
        ws.orientation_spread_deg,
        "records' orientation spread (deg)",
        (120, 120, 255),
    )


def _log_ik(rec: rr.RecordingStream, view: TakeView, joints: list, opt: ViewOptions) -> None:
    d = view.derived
    if d.ik_joint_states is not None and len(d.ik_joint_states):
        js = d.ik_joint_states
        q = arm_order(js.name, js.position, d.path, "/ik/joint_states")
        t = view.seconds(js.stamp_ns)
        _log_arm(rec, joints, "/robot/joints", t, q, _rows(t, opt.block_s))
        for i, name in enumerate(baxter.RIGHT_ARM_JOINTS):
            _series(rec, f"/series/joints/{name}/ik", t, q[:, i], f"{name} ik", JOINT_RGB[i], width=2.0)
    if d.ik_status is not None and len(d.ik_status):
        st = d.ik_status
        t = view.seconds(st.stamp_ns)
        _series(
            rec,
            "/series/ik/position_residual_mm",
            t,
            1000 * st.position_residual_m,
            "position residual (mm)",
            (255, 140, 0),
        )
        _series(
            rec,
            "/series/ik/orientation_residual_deg",
            t,
            st.orientation_residual_deg,
            "orientation residual (deg)",
            (0, 160, 255),
        )
        _series(rec, "/series/ik/failed", t, (~st.success).astype(np.float64), "failed (1)", (230, 40, 40))
        _series(
            rec,
            "/series/ik/max_speed_ratio",
            t,
            st.max_speed_ratio,
            "joint speed / velocity limit, fastest joint (1)",
            (250, 150, 0),
        )


def _plan_tip(view: TakeView) -> str:
    d = view.derived
    if d.ik_status is not None and d.ik_status.tip in baxter.TIP_LINKS:
        return d.ik_status.tip
    from demoreel.pipeline.config import IkConfig

    return IkConfig().tip


def _log_plan_endpoint(rec: rr.RecordingStream, name: str, xyz: np.ndarray, time_s: np.ndarray, rgb) -> None:
    """A plan's endpoint path ``xyz`` (N, 3) in ``base``, ``/plan/NAME/path``, and its tip moving
    along it at ``time_s`` (N,), ``/plan/NAME/tip`` (a take's plans and a task's)."""
    rec.log(
        f"/plan/{name}/path",
        rr.CoordinateFrame("base"),
        rr.LineStrips3D([xyz], colors=[rgb], radii=0.006, labels=[name]),
        static=True,
    )
    rec.log(
        f"/plan/{name}/tip", rr.CoordinateFrame("base"), rr.Points3D.from_fields(colors=[rgb], radii=0.025), static=True
    )
    _send(rec, f"/plan/{name}/tip", time_s, lambda sl: rr.Points3D.columns(positions=xyz[sl]))


def _log_plans(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions, assets: robot.RobotAssets) -> None:
    from demoreel.pipeline.robot import kinematics

    d = view.derived
    plans = d.dmp_plans or {}
    chain = None
    for n_plan, (name, plan) in enumerate(sorted(plans.items())):
        q = arm_order(plan.joint_names, plan.positions, d.path, f"/dmp/plan/{name}")
        # A plan's header stamp says where it starts in the take's time base; one stamped
        # before the take (e.g. 0) starts with the take.
        start = max(float(view.seconds(plan.stamp_ns)), 0.0)
        t = start + plan.time_from_start_s
        for i, jn in enumerate(baxter.RIGHT_ARM_JOINTS):
            _series(rec, f"/series/joints/{jn}/plan/{name}", t, q[:, i], f"{jn} plan {name}", JOINT_RGB[i], width=1.0)
        path = view.plan_paths.get(name)
        if path is not None and len(path):
            xyz = path.position
            # one pose per waypoint: the waypoints' times; otherwise the poses' own stamps
            pt = t if len(xyz) == len(t) else np.maximum(view.seconds(path.stamp_ns), 0.0)
        else:  # no stored path: the plan's tip by forward kinematics
            chain = chain or kinematics.baxter_right_arm(_plan_tip(view))
            xyz, _ = kinematics.forward_kinematics(chain, q)
            pt = t
        _log_plan_endpoint(rec, name, xyz, pt, PLAN_RGB[n_plan % len(PLAN_RGB)])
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


def _log_poses(rec: rr.RecordingStream, view: TakeView, opt: ViewOptions) -> None:
    from scipy.spatial.transform import Rotation

    d = view.derived
    pose = d.pose
    if not len(pose):
        return
    t = view.seconds(pose.stamp_ns)
    k = len(pose)
    rot = Rotation.from_quat(pose.quat_xyzw).as_matrix()  # (K, 3, 3), columns n o a
    origins = np.repeat(pose.position, 3, axis=0)
    vectors = 0.12 * np.swapaxes(rot, 1, 2).reshape(k * 3, 3)
    rec.log(
        "/clean/pose", rr.CoordinateFrame("base"), rr.Arrows3D.from_fields(colors=AXIS_RGBA, radii=0.006), static=True
    )
    _send(
        rec,
        "/clean/pose",
        t,
        lambda sl: rr.Arrows3D.columns(
            origins=origins[sl.start * 3 : sl.stop * 3], vectors=vectors[sl.start * 3 : sl.stop * 3]
        ).partition(np.full(sl.stop - sl.start, 3)),
        block=_rows(t, opt.block_s),
    )
    # the last `trail_s` of poses, padded at the start by repeating the first
    period = float(np.median(np.diff(t))) if k > 1 else 1.0
    m = max(int(round(opt.trail_s / period)) + 1, 2)
    idx = np.clip(np.arange(k)[:, None] - np.arange(m - 1, -1, -1)[None, :], 0, None)
    trail = pose.position[idx]
    rec.log(
        "/clean/pose/trail",
        rr.CoordinateFrame("base"),
        rr.LineStrips3D.from_fields(colors=[(255, 140, 0)], radii=0.004),
        static=True,
    )
    _send(
        rec, "/clean/pose/trail", t, lambda sl: rr.LineStrips3D.columns(strips=trail[sl]), block=_rows(t, opt.block_s)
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
