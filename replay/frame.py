"""One frame of a take in full, ``demoreel inspect``: its joints and states, the cosine
filter's verdict, its window, cleaned pose, IK solution and the ground truth, as JSON-ready
values (:func:`frame_report`) and as text (:func:`format_report`). Imports neither torch nor
rerun: ``inspect`` stays a fast terminal command."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, SupportsFloat

import numpy as np

from demoreel.pipeline.clean.windows import COSINE, KEPT, OTHER_BODY, TRACKING_STATE, UNDEFINED, VERDICTS
from demoreel.pipeline.contents import POINTS
from demoreel.replay.take_view import TakeView, frame_index
from demoreel.schemas.errors import InputError

STATE_NAMES = ("NotTracked", "Inferred", "Tracked")


def _num(x: SupportsFloat) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _vec(v: Iterable[SupportsFloat]) -> list[float | None]:
    return [_num(c) for c in v]


def _at_or_before(stamps_s: np.ndarray, t: float) -> int | None:
    i = int(np.searchsorted(stamps_s, t + 1e-9, side="right")) - 1
    return i if i >= 0 else None


def frame_report(view: TakeView, at_s: float) -> dict:
    """Everything known about the frame at ``at_s``, as JSON-ready values.

    Keys: ``take``, ``at_s``, ``frame`` (index, time, stamp, body, joints with state, camera
    and robot positions), ``filter`` (cosine, threshold, kept, reason), ``window`` (its
    statistics, when there is a derived file), ``pose`` (the window's cleaned pose), ``ik``
    (joint solution and residuals of that pose), ``ground_truth`` (synthetic takes).
    """
    take = view.take
    end = float(view.time_s[-1])
    if not (-0.5 / (take.meta.frame_rate or 30.0) <= at_s <= end + 0.5 / (take.meta.frame_rate or 30.0)):
        raise InputError(take.path, "--at", f"{at_s:g} s is outside the take (0 to {end:.3f} s)")
    i = frame_index(view, at_s)
    sk = take.skeleton
    t = float(view.time_s[i])
    joints = [
        {
            "name": name,
            "state": STATE_NAMES[int(sk.tracking_state[i, j])]
            if sk.tracking_state[i, j] < 3
            else str(int(sk.tracking_state[i, j])),
            "camera_m": _vec(sk.positions[i, j]),
            "robot_m": _vec(view.skeleton_robot_m[i, j]),
        }
        for j, name in enumerate(take.joint_names)
    ]
    v, cos = int(view.verdict[i]), view.cosine[i]
    why = {
        KEPT: f"cos(WT, WH) = {cos:.3f} <= {view.clean.cosine_max}",
        COSINE: f"cos(WT, WH) = {cos:.3f} > {view.clean.cosine_max}: thumb along the hand",
        UNDEFINED: "cos(WT, WH) undefined: a non-finite wrist, hand or thumb, or a zero-length WH or WT",
        TRACKING_STATE: f"cos(WT, WH) = {cos:.3f} passes, but SpineBase, wrist, hand or thumb is "
        + (
            "Inferred or NotTracked (reject_inferred)"
            if view.clean.reject_inferred
            else "NotTracked (reject_not_tracked)"
        ),
        OTHER_BODY: f"a frame of body {int(sk.body_id[i])}, not the take's body {int(sk.body_id[0])} (the first "
        "frame's): the cleaning drops it",
    }[v]
    report: dict = {
        "take": str(take.path),
        "at_s": at_s,
        "frame": {
            "index": i,
            "time_s": t,
            "stamp_ns": int(sk.stamp_ns[i]),
            "body_id": int(sk.body_id[i]),
            "joints": joints,
        },
        "filter": {
            "cosine": _num(cos),
            "cosine_max": view.clean.cosine_max,
            "kept": v == KEPT,
            "verdict": VERDICTS[v],
            "why": why,
        },
        "window": {"index": int(view.window[i]), "window_s": view.clean.window_s},
    }
    d = view.derived
    if d is not None:
        report["derived"] = str(d.path)
        found = np.flatnonzero(d.windows.index == view.window[i])
        if len(found):
            k = int(found[0])
            ws = d.windows
            report["window"].update(
                {
                    "start_s": float(view.seconds(ws.start_ns[k])),
                    "end_s": float(view.seconds(ws.end_ns[k])),
                    "records_in": int(ws.records_in[k]),
                    "records_discarded": int(ws.records_discarded[k]),
                    "discarded_fraction": _num(ws.discarded_fraction[k]),
                    "has_pose": bool(ws.has_pose[k]),
                    "range_m": {p: _vec(ws.range_m[k, n]) for n, p in enumerate(POINTS)},
                    "std_m": {p: _vec(ws.std_m[k, n]) for n, p in enumerate(POINTS)},
                    "orientation_outlier": bool(ws.orientation_outlier[k]),
                    "orientation_spread_deg": _num(ws.orientation_spread_deg[k]),
                }
            )
            centre = int(ws.stamp_ns[k])
            found = np.flatnonzero(d.pose.stamp_ns == centre)
            if len(found):
                p = int(found[0])
                report["pose"] = {
                    "index": p,
                    "time_s": float(view.seconds(centre)),
                    "frame_id": d.pose.frame_id,
                    "position_m": _vec(d.pose.position[p]),
                    "quat_xyzw": _vec(d.pose.quat_xyzw[p]),
                }
            if d.ik_joint_states is not None:
                found = np.flatnonzero(d.ik_joint_states.stamp_ns == centre)
                if len(found):
                    q = int(found[0])
                    js = d.ik_joint_states
                    report["ik"] = {"joints_rad": dict(zip(js.name, _vec(js.position[q]), strict=True))}
            if d.ik_status is not None:
                found = np.flatnonzero(d.ik_status.stamp_ns == centre)
                if len(found):
                    s, st = int(found[0]), d.ik_status
                    report.setdefault("ik", {}).update(
                        {
                            "success": bool(st.success[s]),
                            "reason": st.reason[s],
                            "tip": st.tip,
                            "position_residual_m": _num(st.position_residual_m[s]),
                            "orientation_residual_deg": _num(st.orientation_residual_deg[s]),
                            "within_velocity_limits": bool(st.within_velocity_limits[s]),
                            "max_speed_ratio": _num(st.max_speed_ratio[s]),
                            "fastest_joint": st.fastest_joint[s],
                        }
                    )
    gt = take.ground_truth
    if gt is not None and len(gt):
        g = _at_or_before(view.seconds(gt.stamp_ns), t)
        if g is not None:
            # the truth has no offsets; with the config's added it compares with the pose above
            report["ground_truth"] = {
                "time_s": float(view.seconds(gt.stamp_ns[g])),
                "frame_id": gt.frame_id,
                "position_m": _vec(gt.position[g]),
                "position_plus_offsets_m": _vec(gt.position[g] + np.asarray(view.clean.offsets)),
                "quat_xyzw": _vec(gt.quat_xyzw[g]),
            }
    return report


def _fmt(v: Any, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, list):
        return "(" + ", ".join(_fmt(c, "", scale, digits) for c in v) + ")" + (f" {unit}" if unit else "")
    return f"{v * scale:.{digits}f}" + (f" {unit}" if unit else "")


def format_report(r: dict) -> str:
    """The report as text for a terminal."""
    f = r["frame"]
    lines = [f"{r['take']}  frame {f['index']} at {f['time_s']:.3f} s (asked {r['at_s']:g} s), body {f['body_id']}"]
    lines.append(f"  {'joint':<14} {'state':<11} {'camera (m)':<28} robot frame (m)")
    for j in f["joints"]:
        lines.append(f"  {j['name']:<14} {j['state']:<11} {_fmt(j['camera_m']):<28} {_fmt(j['robot_m'])}")
    flt = r["filter"]
    lines.append(f"cosine filter: {'KEPT' if flt['kept'] else 'DISCARDED'} — {flt['why']}")
    w = r["window"]
    head = f"window {w['index']}"
    if "start_s" in w:
        head += (
            f" [{w['start_s']:.3f}, {w['end_s']:.3f}) s: {w['records_in']} records, "
            f"{w['records_discarded']} discarded ({_fmt(w['discarded_fraction'], digits=2)}), "
            f"{'pose' if w['has_pose'] else 'NO POSE'}"
        )
        lines.append(head)
        for key, label in (("range_m", "range"), ("std_m", "std")):
            parts = ", ".join(f"{p} {_fmt(v, scale=100, digits=1)}" for p, v in w[key].items())
            lines.append(f"  {label} (cm, x y z): {parts}")
        lines.append(
            f"  orientation: records' spread {_fmt(w['orientation_spread_deg'], 'deg', digits=1)}"
            + (", OUTLIER (orientation from its neighbours)" if w["orientation_outlier"] else "")
        )
    else:
        lines.append(head + " (no derived file: run `demoreel process`)")
    if "pose" in r:
        p = r["pose"]
        lines.append(
            f"pose {p['index']} at {p['time_s']:.3f} s in {p['frame_id']}: "
            f"position {_fmt(p['position_m'], 'm')}, quat_xyzw {_fmt(p['quat_xyzw'])}"
        )
    if "ik" in r:
        ik = r["ik"]
        if "joints_rad" in ik:
            lines.append("IK: " + ", ".join(f"{n} {_fmt(q)}" for n, q in ik["joints_rad"].items()) + " rad")
        if "success" in ik:
            lines.append(
                f"  {'ok' if ik['success'] else 'FAILED'} ({ik['reason']}), tip {ik['tip']}: residual "
                f"{_fmt(ik['position_residual_m'], 'mm', 1000, 2)}, {_fmt(ik['orientation_residual_deg'], 'deg', digits=2)}"
            )
            speed = "within" if ik["within_velocity_limits"] else "OVER"
            lines.append(
                f"  step from the previous pose: {speed} the velocity limits, "
                f"fastest {ik['fastest_joint'] or '—'} at {_fmt(ik['max_speed_ratio'], digits=2)} of its limit"
            )
    if "ground_truth" in r:
        g = r["ground_truth"]
        lines.append(
            f"ground truth at {g['time_s']:.3f} s: position {_fmt(g['position_plus_offsets_m'], 'm')} "
            f"with the offsets ({_fmt(g['position_m'], 'm')} relative to SpineBase), "
            f"quat_xyzw {_fmt(g['quat_xyzw'])}"
        )
    return "\n".join(lines)
