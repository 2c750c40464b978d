"""CDR payloads of a task file's own channels: one encoder and one decoder per message type.

A task file holds a handful of messages (the model, one per take, four per plan), so they go
through rosbags' serialiser as they are. Decoders check that a message's arrays fit together
(sizes, finite numbers) and raise ``InputError`` naming the channel otherwise: a task file
someone else wrote is untrusted. The plans' trajectories, paths and statuses are the derived
file's types and codecs (:mod:`demoreel.pipeline.derived.codec`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from demoreel.pipeline.contents import ROBOT_FRAME
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS, TIP_LINKS
from demoreel.pipeline.taskfile.contents import ALIGN_DTW, ALIGN_TIME, PlanBand, Pose, ProMP, TaskModel, TaskTake
from demoreel.pipeline.taskfile.topics import BAND_SUFFIX, MODEL_TOPIC, PLAN_PREFIX, TAKES_TOPIC
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import valid_poses
from demoreel.schemas.errors import InputError

# A task's basis count is at most [task] basis_functions' bound; its joints are the arm's.
MAX_BASIS = 60


def _f64(a: object) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64).ravel()


def _pose_msg(p: Pose) -> object:
    cls = {n: codec.msg_class(f"geometry_msgs/msg/{n}") for n in ("Pose", "Point", "Quaternion")}
    x, y, z = (float(v) for v in p.position_m)
    qx, qy, qz, qw = (float(v) for v in p.quat_xyzw)
    return cls["Pose"](position=cls["Point"](x=x, y=y, z=z), orientation=cls["Quaternion"](x=qx, y=qy, z=qz, w=qw))


def _pose_of(m: Any, path: str | Path, topic: str) -> Pose:
    p = np.array([m.position.x, m.position.y, m.position.z])
    q = np.array([m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w])
    if not valid_poses(p[None], q[None]).all():
        raise InputError(path, topic, "a pose that is not finite, out of bounds or not a unit quaternion")
    return Pose(p, q)


def encode_model(model: TaskModel) -> bytes:
    p = model.promp
    msg = codec.msg_class(registry.PROMP)(
        header=codec.header_msg(0, ROBOT_FRAME),
        label=model.label,
        tip=model.tip,
        names=list(p.names),
        basis_functions=int(p.basis_functions),
        basis_overlap=float(p.overlap),
        duration_s=float(p.duration_s),
        weight_mean=_f64(p.mean),
        weight_cov=_f64(p.cov),
        noise_var=_f64(p.noise_var),
        start=_pose_msg(model.start),
        goal=_pose_msg(model.goal),
        alignment=model.alignment,
        basis_reason=model.basis_reason,
        outlier_z=float(model.outlier_z),
    )
    return codec.encode(registry.PROMP, msg)


def decode_model(payload: bytes, path: str | Path = "") -> TaskModel:
    """A :class:`TaskModel` from its message; ``InputError`` when its arrays do not fit together."""
    m = codec.decode(registry.PROMP, payload)
    j, b = len(m.names), int(m.basis_functions)
    n = j * b
    if tuple(m.names) != RIGHT_ARM_JOINTS or not 2 <= b <= MAX_BASIS:
        raise InputError(
            path, MODEL_TOPIC, f"not a task of Baxter's right arm: joints {list(m.names)}, {b} basis functions"
        )
    if (len(m.weight_mean), len(m.weight_cov), len(m.noise_var)) != (n, n * n, j):
        raise InputError(
            path,
            MODEL_TOPIC,
            f"inconsistent ProMP: {j} joints and {b} basis functions, but {len(m.weight_mean)} means, "
            f"{len(m.weight_cov)} covariance entries and {len(m.noise_var)} noise variances",
        )
    cov = np.array(m.weight_cov, np.float64).reshape(n, n)
    noise = np.array(m.noise_var, np.float64)
    numbers = np.concatenate([[m.basis_overlap, m.duration_s, m.outlier_z], m.weight_mean, cov.ravel(), noise])
    if not np.isfinite(numbers).all() or not 0 < m.basis_overlap < 1 or not m.duration_s > 0:
        raise InputError(path, MODEL_TOPIC, "a ProMP value that is not a finite number in its range")
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12) or (noise <= 0).any() or (np.diag(cov) < 0).any():
        raise InputError(path, MODEL_TOPIC, "the weights' covariance is not symmetric, or a variance is not positive")
    if m.tip not in TIP_LINKS or m.alignment not in (ALIGN_TIME, ALIGN_DTW):
        raise InputError(path, MODEL_TOPIC, f"tip {m.tip!r} or alignment {m.alignment!r} is not one demoreel knows")
    promp = ProMP(
        tuple(m.names), b, float(m.basis_overlap), np.array(m.weight_mean, np.float64), cov, noise, float(m.duration_s)
    )
    return TaskModel(
        label=m.label,
        tip=m.tip,
        promp=promp,
        start=_pose_of(m.start, path, MODEL_TOPIC),
        goal=_pose_of(m.goal, path, MODEL_TOPIC),
        alignment=m.alignment,
        basis_reason=m.basis_reason,
        outlier_z=float(m.outlier_z),
    )


def encode_take(t: TaskTake) -> bytes:
    msg = codec.msg_class(registry.TASK_TAKE)(
        header=codec.header_msg(t.stamp_ns, ROBOT_FRAME),
        name=t.name,
        take_sha256=t.take_sha256,
        time_s=_f64(t.time_s),
        phase=_f64(t.phase),
        measured=np.ascontiguousarray(t.measured, np.bool_),
        positions=_f64(t.positions),
        start=_pose_msg(t.start),
        goal=_pose_msg(t.goal),
        used=bool(t.used),
        log_likelihood=float(t.log_likelihood),
        score=float(t.score),
        outlier=bool(t.outlier),
        reason=t.reason,
        worst_joints=list(t.worst_joints),
        worst_from=float(t.worst_from),
        worst_to=float(t.worst_to),
    )
    return codec.encode(registry.TASK_TAKE, msg)


def decode_take(payload: bytes, joints: int, path: str | Path = "") -> TaskTake:
    """A :class:`TaskTake` of a task of ``joints`` joints; ``InputError`` when it does not fit."""
    m = codec.decode(registry.TASK_TAKE, payload)
    n = len(m.time_s)
    t, z = np.array(m.time_s, np.float64), np.array(m.phase, np.float64)
    q = np.array(m.positions, np.float64)
    ok = n >= 2 and len(z) == n and len(m.measured) == n and len(q) == n * joints
    ok = ok and bool(np.isfinite(t).all() and np.isfinite(z).all() and np.isfinite(q).all())
    ok = ok and bool(np.all(np.diff(t) > 0) and np.all(np.diff(z) >= 0) and z[0] >= 0 and z[-1] <= 1)
    if not ok:
        raise InputError(path, TAKES_TOPIC, f"take {m.name!r}: samples that are not finite, in order and one per time")
    return TaskTake(
        name=m.name,
        take_sha256=m.take_sha256,
        stamp_ns=codec.stamp_ns_of(m.header.stamp),
        time_s=t,
        positions=q.reshape(n, joints),
        phase=z,
        measured=np.array(m.measured, bool),
        start=_pose_of(m.start, path, TAKES_TOPIC),
        goal=_pose_of(m.goal, path, TAKES_TOPIC),
        used=bool(m.used),
        log_likelihood=float(m.log_likelihood),
        score=float(m.score),
        outlier=bool(m.outlier),
        reason=m.reason,
        worst_joints=tuple(m.worst_joints),
        worst_from=float(m.worst_from),
        worst_to=float(m.worst_to),
    )


def encode_band(b: PlanBand) -> bytes:
    vec = codec.msg_class("geometry_msgs/msg/Vector3")
    msg = codec.msg_class(registry.TASK_PLAN_BAND)(
        header=codec.header_msg(b.stamp_ns, ROBOT_FRAME),
        joint_names=list(b.joint_names),
        sigmas=float(b.sigmas),
        time_from_start_s=_f64(b.time_from_start_s),
        lower=_f64(b.lower),
        upper=_f64(b.upper),
        via_time_s=_f64(b.via_time_s),
        via_offset_m=[vec(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in np.reshape(b.via_offset_m, (-1, 3))],
        observed_phase=_f64(b.observed_phase),
        observed_joints=_f64(b.observed_joints),
    )
    return codec.encode(registry.TASK_PLAN_BAND, msg)


def decode_band(payload: bytes, name: str, path: str | Path = "") -> PlanBand:
    m = codec.decode(registry.TASK_PLAN_BAND, payload)
    j, t = len(m.joint_names), np.array(m.time_from_start_s, np.float64)
    mm, o, v = len(t), len(m.observed_phase), len(m.via_time_s)
    sizes_ok = j > 0 and len(m.lower) == len(m.upper) == mm * j and len(m.observed_joints) == o * j
    sizes_ok = sizes_ok and len(m.via_offset_m) == v
    numbers = np.concatenate([[m.sigmas], t, m.lower, m.upper, m.via_time_s, m.observed_phase, m.observed_joints])
    if not sizes_ok or not np.isfinite(numbers).all():
        raise InputError(
            path, PLAN_PREFIX + name + BAND_SUFFIX, "a band whose arrays do not fit together or are not finite"
        )
    return PlanBand(
        stamp_ns=codec.stamp_ns_of(m.header.stamp),
        joint_names=tuple(m.joint_names),
        time_from_start_s=t,
        lower=np.array(m.lower, np.float64).reshape(mm, j),
        upper=np.array(m.upper, np.float64).reshape(mm, j),
        sigmas=float(m.sigmas),
        via_time_s=np.array(m.via_time_s, np.float64),
        via_offset_m=np.array([[x.x, x.y, x.z] for x in m.via_offset_m], np.float64).reshape(v, 3),
        observed_phase=np.array(m.observed_phase, np.float64),
        observed_joints=np.array(m.observed_joints, np.float64).reshape(o, j),
    )
