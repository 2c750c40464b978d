"""CDR payloads of a derived file's channels: one encoder and one decoder per message type.

Decoders of the long channels (``/clean/windows``, ``/ik/joint_states``, ``/ik/status``, the
plans and their paths) decode in bulk with numpy over the CDR bytes
(:func:`demoreel.schemas.codec.decode_flat`) when every message shares one layout, and message
by message through rosbags otherwise: the same numbers either way. Messages are a function of
the arrays only, so the same arrays give the same bytes.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoreel.pipeline.contents import (
    ROBOT_FRAME,
    DmpModel,
    Histogram,
    IkStatus,
    JointPlan,
    JointStates,
    PlanStatus,
    WindowStats,
)
from demoreel.pipeline.derived.topics import MODEL_TOPIC
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import NS, PoseSeries
from demoreel.schemas.errors import InputError

_Spec = tuple[tuple[str, str, int], ...]  # a fixed layout: (field, kind, length), as codec.decode_flat reads


def _vec3(v: Sequence[float] | np.ndarray) -> Any:
    return codec.msg_class("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def encode_windows(ws: WindowStats) -> list[bytes]:
    """``WindowStats`` payloads, one per window. K is small (7,200 an hour), so rosbags'
    serialiser is fast enough here."""
    cls = codec.msg_class(registry.WINDOW_STATS)
    out = []
    for k in range(len(ws)):
        r, s = ws.range_m[k], ws.std_m[k]
        msg = cls(
            header=codec.header_msg(ws.stamp_ns[k], ROBOT_FRAME),
            index=int(ws.index[k]),
            start=codec.stamp_msg(ws.start_ns[k]),
            end=codec.stamp_msg(ws.end_ns[k]),
            records_in=int(ws.records_in[k]),
            records_discarded=int(ws.records_discarded[k]),
            discarded_fraction=float(ws.discarded_fraction[k]),
            has_pose=bool(ws.has_pose[k]),
            wrist_range=_vec3(r[0]),
            hand_range=_vec3(r[1]),
            thumb_range=_vec3(r[2]),
            wrist_std=_vec3(s[0]),
            hand_std=_vec3(s[1]),
            thumb_std=_vec3(s[2]),
            orientation_outlier=bool(ws.orientation_outlier[k]),
            orientation_spread_deg=float(ws.orientation_spread_deg[k]),
        )
        out.append(codec.encode(registry.WINDOW_STATS, msg))
    return out


def _xyz(v: Any) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


def _windows_spec(payload: bytes) -> _Spec:
    return (
        *codec.header_spec(payload),
        ("index", "u4", 1), ("start_sec", "i4", 1), ("start_nanosec", "u4", 1), ("end_sec", "i4", 1),
        ("end_nanosec", "u4", 1), ("records_in", "u4", 1), ("records_discarded", "u4", 1),
        ("discarded_fraction", "f4", 1), ("has_pose", "u1", 1),
        ("stats", "f8", 18),  # wrist, hand, thumb range, then wrist, hand, thumb std: 6 Vector3
        ("orientation_outlier", "u1", 1), ("orientation_spread_deg", "f8", 1),
    )  # fmt: skip


def decode_windows(payloads: list[bytes]) -> WindowStats:
    rec = codec.decode_flat(payloads, _windows_spec(payloads[0])) if payloads else None
    if rec is not None:  # one frame id, so one layout: in bulk
        stats = rec["stats"].reshape(len(rec), 2, 3, 3)
        return WindowStats(
            index=rec["index"].astype(np.int64),
            stamp_ns=codec.stamps_ns(rec),
            start_ns=codec.stamps_ns(rec, "start_sec", "start_nanosec"),
            end_ns=codec.stamps_ns(rec, "end_sec", "end_nanosec"),
            records_in=rec["records_in"].astype(np.int64),
            records_discarded=rec["records_discarded"].astype(np.int64),
            discarded_fraction=rec["discarded_fraction"].astype(np.float32),
            has_pose=rec["has_pose"] != 0,
            range_m=stats[:, 0].copy(),
            std_m=stats[:, 1].copy(),
            orientation_outlier=rec["orientation_outlier"] != 0,
            orientation_spread_deg=rec["orientation_spread_deg"][:, 0].copy(),
        )
    msgs = [codec.decode(registry.WINDOW_STATS, p) for p in payloads]
    k = len(msgs)
    ns = lambda get: np.fromiter((codec.stamp_ns_of(get(m)) for m in msgs), np.int64, k)
    ints = lambda attr: np.fromiter((getattr(m, attr) for m in msgs), np.int64, k)
    vec = lambda *attrs: np.array([[_xyz(getattr(m, a)) for a in attrs] for m in msgs], np.float64).reshape(k, 3, 3)
    return WindowStats(
        index=ints("index"),
        stamp_ns=ns(lambda m: m.header.stamp),
        start_ns=ns(lambda m: m.start),
        end_ns=ns(lambda m: m.end),
        records_in=ints("records_in"),
        records_discarded=ints("records_discarded"),
        discarded_fraction=np.fromiter((m.discarded_fraction for m in msgs), np.float32, k),
        has_pose=np.fromiter((m.has_pose for m in msgs), bool, k),
        range_m=vec("wrist_range", "hand_range", "thumb_range"),
        std_m=vec("wrist_std", "hand_std", "thumb_std"),
        orientation_outlier=np.fromiter((m.orientation_outlier for m in msgs), bool, k),
        orientation_spread_deg=np.fromiter((m.orientation_spread_deg for m in msgs), np.float64, k),
    )


def encode_histograms(histograms: dict[str, Histogram], stamp_ns: int, windows: int) -> bytes:
    """One ``HistogramSet`` payload, histograms in the dict's order."""
    h_cls = codec.msg_class("demoreel_msgs/msg/Histogram")
    items = [
        h_cls(
            name=h.name,
            unit=h.unit,
            bin_edges=np.asarray(h.bin_edges, np.float64),
            counts=np.asarray(h.counts, np.uint32),
        )
        for h in histograms.values()
    ]
    msg = codec.msg_class(registry.HISTOGRAM_SET)(
        header=codec.header_msg(stamp_ns, ROBOT_FRAME), windows=int(windows), histograms=items
    )
    return codec.encode(registry.HISTOGRAM_SET, msg)


def decode_histograms(payload: bytes) -> dict[str, Histogram]:
    msg = codec.decode(registry.HISTOGRAM_SET, payload)
    return {
        h.name: Histogram(
            h.name, h.unit, np.asarray(h.bin_edges, np.float64).copy(), np.asarray(h.counts, np.int64).copy()
        )
        for h in msg.histograms
    }


def encode_joint_states(js: JointStates) -> list[bytes]:
    cls = codec.msg_class(registry.JOINT_STATE)
    empty = np.zeros(0, np.float64)
    return [
        codec.encode(
            registry.JOINT_STATE,
            cls(
                header=codec.header_msg(js.stamp_ns[i], ROBOT_FRAME),
                name=list(js.name),
                position=np.ascontiguousarray(js.position[i], np.float64),
                velocity=empty,
                effort=empty,
            ),
        )
        for i in range(len(js))
    ]


def _joint_states_spec(payload: bytes) -> tuple[_Spec, int]:
    """The layout of a JointState with ``payload``'s frame id and joint names, positions only,
    and its number of joints."""
    head = codec.header_spec(payload)
    body = np.frombuffer(payload, "<u4", offset=4, count=(len(payload) - 4) // 4)
    pos = codec.struct_end(head)
    j = int(body[codec.align(pos, 4) // 4])
    spec: list[tuple[str, str, int]] = [*head, ("name#", "u4", 1)]
    pos = codec.align(pos, 4) + 4
    for i in range(j):
        n = int(body[codec.align(pos, 4) // 4])
        spec.append((f"name{i}", "str", n))
        pos = codec.align(pos, 4) + 4 + n
    return (*spec, ("position", "f8seq", j), ("velocity", "f8seq", 0), ("effort", "f8seq", 0)), j


def decode_joint_states(payloads: list[bytes]) -> JointStates:
    try:
        spec, j = _joint_states_spec(payloads[0]) if payloads else ((), 0)
        rec = codec.decode_flat(payloads, spec) if payloads else None
    except IndexError:  # a length past the end: rosbags says what is wrong
        rec = None
    names = tuple(f"name{i}" for i in range(j))
    if rec is not None and (rec["name#"] == j).all() and all((rec[n] == rec[n][0]).all() for n in names):
        return JointStates(  # one frame id and the same joints in every message: in bulk
            stamp_ns=codec.stamps_ns(rec),
            name=tuple(rec[n][0].decode() for n in names),
            position=rec["position"].copy(),
        )
    msgs = [codec.decode(registry.JOINT_STATE, p) for p in payloads]
    names = tuple(msgs[0].name) if msgs else ()
    return JointStates(
        stamp_ns=np.fromiter((codec.stamp_ns_of(m.header.stamp) for m in msgs), np.int64, len(msgs)),
        name=names,
        position=np.array([m.position for m in msgs], np.float64).reshape(len(msgs), len(names)),
    )


def encode_ik_status(st: IkStatus) -> list[bytes]:
    cls = codec.msg_class(registry.IK_STATUS)
    return [
        codec.encode(
            registry.IK_STATUS,
            cls(
                header=codec.header_msg(st.stamp_ns[i], st.tip),
                index=int(st.index[i]),
                success=bool(st.success[i]),
                position_residual_m=float(st.position_residual_m[i]),
                orientation_residual_deg=float(st.orientation_residual_deg[i]),
                reason=st.reason[i],
                within_velocity_limits=bool(st.within_velocity_limits[i]),
                max_speed_ratio=float(st.max_speed_ratio[i]),
                fastest_joint=st.fastest_joint[i],
            ),
        )
        for i in range(len(st))
    ]


# An IkStatus has three strings (the tip, the reason, the fastest joint), so its messages come in
# a few layouts, one per triple of string lengths ("ok" and "unreachable", "" for the first
# pose's fastest joint and "right_w1" after it): each layout is decoded in bulk.
_IK_NUMBERS = (
    ("index", "u4", 1), ("success", "u1", 1), ("position_residual_m", "f8", 1), ("orientation_residual_deg", "f8", 1),
)  # fmt: skip
_IK_SPEED = (("within_velocity_limits", "u1", 1), ("max_speed_ratio", "f8", 1))
_U32 = struct.Struct("<I")
_MAX_IK_LAYOUTS = 32  # the stage writes at most 8 (4 reasons, 2 joint-name lengths); more: rosbags, one by one


@functools.lru_cache(maxsize=64)
def _ik_status_spec(tip_len: int, reason_len: int = -1, fastest_len: int = -1) -> _Spec:
    """The layout of an IkStatus with strings of these lengths (NUL included), up to the
    first length not given (-1)."""
    spec: _Spec = (("sec", "i4", 1), ("nanosec", "u4", 1), ("frame_id", "str", tip_len), *_IK_NUMBERS)
    if reason_len >= 0:
        spec += (("reason", "str", reason_len), *_IK_SPEED)
    if fastest_len >= 0:
        spec += (("fastest_joint", "str", fastest_len),)
    return spec


def _ik_status_layout(payload: bytes) -> tuple[int, int, int]:
    """The three string lengths of one IkStatus payload (``struct.error`` when one lies past its end)."""
    tip = _U32.unpack_from(payload, 4 + 8)[0]
    reason = _U32.unpack_from(payload, _length_at(tip))[0]
    fastest = _U32.unpack_from(payload, _length_at(tip, reason))[0]
    return tip, reason, fastest


@functools.lru_cache(maxsize=256)
def _length_at(*lengths: int) -> int:
    """Where in the payload the next string's length stands after strings of ``lengths``."""
    return 4 + codec.align(codec.struct_end(_ik_status_spec(*lengths)), 4)


def _ik_status_in_bulk(payloads: list[bytes]) -> IkStatus | None:
    """The statuses decoded layout by layout; None when they do not fit (rosbags then)."""
    groups: dict[tuple[int, int, int], list[int]] = {}
    try:
        for i, p in enumerate(payloads):
            groups.setdefault(_ik_status_layout(p), []).append(i)
    except struct.error:
        return None
    if not payloads or len(groups) > _MAX_IK_LAYOUTS:
        return None
    n = len(payloads)
    cols = {
        "stamp_ns": np.empty(n, np.int64), "index": np.empty(n, np.int64), "success": np.empty(n, bool),
        "position_residual_m": np.empty(n, np.float64), "orientation_residual_deg": np.empty(n, np.float64),
        "within_velocity_limits": np.empty(n, bool), "max_speed_ratio": np.empty(n, np.float64),
    }  # fmt: skip
    reason, fastest = [""] * n, [""] * n
    tip = ""
    for layout, idx in groups.items():
        rec = codec.decode_flat([payloads[i] for i in idx], _ik_status_spec(*layout))
        if rec is None:
            return None
        cols["stamp_ns"][idx] = codec.stamps_ns(rec)
        for name in ("index", "position_residual_m", "orientation_residual_deg", "max_speed_ratio"):
            cols[name][idx] = rec[name].reshape(len(idx))
        for name in ("success", "within_velocity_limits"):
            cols[name][idx] = rec[name] != 0
        for out, name in ((reason, "reason"), (fastest, "fastest_joint")):
            for i, text in zip(idx, rec[name].tolist(), strict=True):
                out[i] = text.decode()
        if idx[0] == 0:
            tip = rec["frame_id"][0].decode()
    return IkStatus(**cols, reason=tuple(reason), tip=tip, fastest_joint=tuple(fastest))


def decode_ik_status(payloads: list[bytes]) -> IkStatus:
    bulk = _ik_status_in_bulk(payloads)
    if bulk is not None:
        return bulk
    msgs = [codec.decode(registry.IK_STATUS, p) for p in payloads]
    n = len(msgs)
    col = lambda attr, dt: np.fromiter((getattr(m, attr) for m in msgs), dt, n)
    return IkStatus(
        stamp_ns=np.fromiter((codec.stamp_ns_of(m.header.stamp) for m in msgs), np.int64, n),
        index=col("index", np.int64),
        success=col("success", bool),
        position_residual_m=col("position_residual_m", np.float64),
        orientation_residual_deg=col("orientation_residual_deg", np.float64),
        reason=tuple(m.reason for m in msgs),
        tip=msgs[0].header.frame_id if msgs else "",
        within_velocity_limits=col("within_velocity_limits", bool),
        max_speed_ratio=col("max_speed_ratio", np.float64),
        fastest_joint=tuple(m.fastest_joint for m in msgs),
    )


def _duration(seconds: float) -> Any:
    sec, nanosec = divmod(int(round(seconds * 1e9)), NS)
    return codec.msg_class("builtin_interfaces/msg/Duration")(sec=sec, nanosec=nanosec)


def encode_plan(plan: JointPlan) -> bytes:
    point = codec.msg_class("trajectory_msgs/msg/JointTrajectoryPoint")
    empty = np.zeros(0, np.float64)
    vel = plan.velocities
    points = [
        point(
            positions=np.ascontiguousarray(plan.positions[i], np.float64),
            velocities=empty if vel is None else np.ascontiguousarray(vel[i], np.float64),
            accelerations=empty,
            effort=empty,
            time_from_start=_duration(plan.time_from_start_s[i]),
        )
        for i in range(len(plan.time_from_start_s))
    ]
    msg = codec.msg_class(registry.JOINT_TRAJECTORY)(
        header=codec.header_msg(plan.stamp_ns, ROBOT_FRAME), joint_names=list(plan.joint_names), points=points
    )
    return codec.encode(registry.JOINT_TRAJECTORY, msg)


def decode_plan(payload: bytes) -> JointPlan:
    fast = codec.decode_joint_trajectory_arrays(payload)  # every point alike: in bulk
    if fast is not None:
        stamp_ns, _, names, t, q, v = fast
        return JointPlan(stamp_ns=stamp_ns, joint_names=names, time_from_start_s=t, positions=q, velocities=v)
    msg = codec.decode(registry.JOINT_TRAJECTORY, payload)
    m, j = len(msg.points), len(msg.joint_names)
    vel = [p.velocities for p in msg.points]
    has_vel = m > 0 and all(len(v) == j for v in vel)
    return JointPlan(
        stamp_ns=codec.stamp_ns_of(msg.header.stamp),
        joint_names=tuple(msg.joint_names),
        time_from_start_s=np.array([p.time_from_start.sec + p.time_from_start.nanosec / 1e9 for p in msg.points]),
        positions=np.array([p.positions for p in msg.points], np.float64).reshape(m, j),
        velocities=np.array(vel, np.float64).reshape(m, j) if has_vel else None,
    )


def encode_model(model: DmpModel) -> bytes:
    msg = codec.msg_class(registry.DMP_MODEL)(
        header=codec.header_msg(model.stamp_ns, ROBOT_FRAME),
        label=model.label,
        names=list(model.names),
        tau=float(model.tau_s),
        dt=float(model.dt_s),
        k_gain=float(model.k_gain),
        d_gain=float(model.d_gain),
        alpha=float(model.alpha),
        basis_reason=model.basis_reason,
        centres=np.ascontiguousarray(model.centres, np.float64),
        widths=np.ascontiguousarray(model.widths, np.float64),
        weights=np.ascontiguousarray(model.weights, np.float64).ravel(),
        start=np.ascontiguousarray(model.start, np.float64),
        goal=np.ascontiguousarray(model.goal, np.float64),
    )
    return codec.encode(registry.DMP_MODEL, msg)


def decode_model(payload: bytes, path: str | Path = "", topic: str = MODEL_TOPIC) -> DmpModel:
    """A :class:`DmpModel` from its message; ``InputError`` when its arrays do not fit together."""
    m = codec.decode(registry.DMP_MODEL, payload)
    j, b = len(m.names), len(m.centres)
    sizes = {"widths": len(m.widths), "weights": len(m.weights), "start": len(m.start), "goal": len(m.goal)}
    if sizes != {"widths": b, "weights": j * b, "start": j, "goal": j} or not (m.tau > 0 and m.dt > 0 and j and b):
        raise InputError(path, topic, f"inconsistent DMP model: {j} names, {b} centres, sizes {sizes}, tau {m.tau}")
    values = [m.tau, m.dt, m.k_gain, m.d_gain, m.alpha, *m.centres, *m.widths, *m.weights, *m.start, *m.goal]
    if not np.isfinite(values).all():
        raise InputError(path, topic, "a DMP model value is not a finite number")
    return DmpModel(
        names=tuple(m.names),
        stamp_ns=codec.stamp_ns_of(m.header.stamp),
        tau_s=float(m.tau),
        dt_s=float(m.dt),
        k_gain=float(m.k_gain),
        d_gain=float(m.d_gain),
        alpha=float(m.alpha),
        centres=np.array(m.centres, np.float64),
        widths=np.array(m.widths, np.float64),
        weights=np.array(m.weights, np.float64).reshape(j, b),
        start=np.array(m.start, np.float64),
        goal=np.array(m.goal, np.float64),
        label=m.label,
        basis_reason=m.basis_reason,
    )


def encode_path(path: PoseSeries, stamp_ns: int) -> bytes:
    """A ``nav_msgs/Path`` of the poses (header stamp ``stamp_ns``, the poses' own stamps)."""
    cls = {n: codec.msg_class(f"geometry_msgs/msg/{n}") for n in ("Pose", "PoseStamped", "Point", "Quaternion")}
    poses = [
        cls["PoseStamped"](
            header=codec.header_msg(int(t), path.frame_id),
            pose=cls["Pose"](
                position=cls["Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=cls["Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            ),
        )
        for t, p, q in zip(path.stamp_ns, path.position, path.quat_xyzw, strict=True)
    ]
    msg = codec.msg_class(registry.PATH)(header=codec.header_msg(stamp_ns, path.frame_id), poses=poses)
    return codec.encode(registry.PATH, msg)


def decode_path(payload: bytes) -> PoseSeries:
    fast = codec.decode_path_arrays(payload)  # every pose alike: in bulk
    if fast is not None:
        _, frame_id, stamp_ns, pose = fast
        return PoseSeries(stamp_ns, pose[:, :3].copy(), pose[:, 3:].copy(), frame_id)
    msg = codec.decode(registry.PATH, payload)
    n = len(msg.poses)
    pos = [(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses]
    quat = [(p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w) for p in msg.poses]
    return PoseSeries(
        stamp_ns=np.fromiter((codec.stamp_ns_of(p.header.stamp) for p in msg.poses), np.int64, n),
        position=np.array(pos, np.float64).reshape(n, 3),
        quat_xyzw=np.array(quat, np.float64).reshape(n, 4),
        frame_id=msg.header.frame_id,
    )


# PlanStatus fields written as they are (strings and numbers); the rest are converted.
_STATUS_PLAIN = (
    "name", "source", "mode", "goal_rotate_axis", "goal_rotate_deg", "status", "detail", "ik_failed_end", "ik_reason",
    "violated_joint", "violated_time_s", "violated_kind", "violated_value", "violated_limit", "joint_mse_rad2",
    "final_position_error_m", "final_orientation_error_deg", "max_joint_speed_rad_s", "translation_done_s", "rho",
    "rho_relative", "max_velocity_jump_fraction",
)  # fmt: skip


def encode_plan_status(st: PlanStatus) -> bytes:
    msg = codec.msg_class(registry.DMP_PLAN_STATUS)(
        header=codec.header_msg(st.stamp_ns, ROBOT_FRAME),
        start_offset_m=_vec3(st.start_offset_m),
        goal_offset_m=_vec3(st.goal_offset_m),
        **{k: getattr(st, k) if isinstance(getattr(st, k), str) else float(getattr(st, k)) for k in _STATUS_PLAIN},
    )
    return codec.encode(registry.DMP_PLAN_STATUS, msg)


def decode_plan_status(payload: bytes) -> PlanStatus:
    m = codec.decode(registry.DMP_PLAN_STATUS, payload)
    return PlanStatus(
        stamp_ns=codec.stamp_ns_of(m.header.stamp),
        start_offset_m=_xyz(m.start_offset_m),
        goal_offset_m=_xyz(m.goal_offset_m),
        **{k: getattr(m, k) for k in _STATUS_PLAIN},
    )
