"""The checks of a derived file's arrays: a file someone else wrote is untrusted.

:func:`check_derived` checks that its channels fit together (every reader of a derived file
runs it); :func:`check_derived_of` that it is the derived file of a given take.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from demoreel.pipeline.config import DmpConfig, range_of
from demoreel.pipeline.contents import MAX_PLAN_STEPS, Derived, DmpModel, WindowStats
from demoreel.pipeline.derived.topics import (
    CARTESIAN_MODEL_TOPIC,
    HISTOGRAMS_TOPIC,
    IK_STATUS_TOPIC,
    JOINT_STATES_TOPIC,
    MODEL_TOPIC,
    PATH_SUFFIX,
    PLAN_PREFIX,
    POSE_TOPIC,
    PROVENANCE,
    WINDOWS_TOPIC,
)
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS, TIP_LINKS
from demoreel.schemas.arrays import NS, first_body, valid_poses
from demoreel.schemas.errors import InputError, untrusted_json
from demoreel.schemas.take import Take, sha256_file

# The endpoint model's dimensions: position in base and rotation vector (pipeline.dmp.cartesian).
_CARTESIAN_NAMES = ("x", "y", "z", "rx", "ry", "rz")


def check_derived(d: Derived, path: str | Path) -> None:
    """``InputError`` naming the channel unless the arrays fit together as the stages write
    them (a file someone else wrote is untrusted, and the summary, the report, the viewer,
    ``plan`` and the export index one channel by another): windows 0, 1, 2, ... in time;
    one pose per window with a pose, at its stamp, a position within bound and a unit
    quaternion; windows of one length, one after the other (the length the provenance's
    config names); histograms with increasing edges whose counts are the windows'; IK joint
    states and statuses in pairs, at windows' stamps, for a known tip, of Baxter's right-arm
    joints; plans of those joints whose waypoints are finite and follow each other in time;
    DMP models whose numbers are within the config's ranges (what planning allocates is then
    bounded like the stage's own)."""
    ws, pose = d.windows, d.pose
    k = len(ws)
    if not np.array_equal(ws.index, np.arange(k)) or np.any(np.diff(ws.stamp_ns) <= 0):
        raise InputError(path, WINDOWS_TOPIC, "windows are not numbered 0, 1, 2, ... in time order")
    _check_spacing(ws, d.provenance, path)
    _check_histograms(d, path)
    if len(pose) != int(ws.has_pose.sum()) or not np.array_equal(pose.stamp_ns, ws.stamp_ns[ws.has_pose]):
        raise InputError(
            path, POSE_TOPIC, f"{len(pose)} poses do not match the {int(ws.has_pose.sum())} windows with a pose"
        )
    bad = ~valid_poses(pose.position, pose.quat_xyzw)
    if bad.any():
        raise InputError(
            path,
            f"{POSE_TOPIC} message {int(np.flatnonzero(bad)[0])}",
            "not a pose (a position beyond bound or a quaternion not of unit length)",
        )
    js, st = d.ik_joint_states, d.ik_status
    if (js is None) != (st is None):
        raise InputError(
            path,
            IK_STATUS_TOPIC if st is None else JOINT_STATES_TOPIC,
            f"missing: {JOINT_STATES_TOPIC} and {IK_STATUS_TOPIC} come together",
        )
    if st is not None and js is not None:  # both or neither, checked above
        in_range = not len(st) or (st.index.min() >= 0 and st.index.max() < k)
        at_windows = in_range and np.array_equal(ws.stamp_ns[st.index] if len(st) else st.stamp_ns, st.stamp_ns)
        if len(js) != len(st) or not np.array_equal(js.stamp_ns, st.stamp_ns) or not at_windows:
            raise InputError(
                path,
                IK_STATUS_TOPIC,
                f"{len(st)} statuses and {len(js)} joint states are not one pair per window with a pose",
            )
        if len(st) and st.tip not in TIP_LINKS:
            raise InputError(path, IK_STATUS_TOPIC, f"tip {st.tip!r} is not one of {', '.join(TIP_LINKS)}")
        if len(set(js.name)) != len(js.name) or not np.isfinite(js.position).all():
            raise InputError(path, JOINT_STATES_TOPIC, "joint names repeat or a position is not a finite number")
        _check_joints(js.name, path, JOINT_STATES_TOPIC)
    for topic, model, names in (
        (MODEL_TOPIC, d.dmp_model, RIGHT_ARM_JOINTS),
        (CARTESIAN_MODEL_TOPIC, d.dmp_cartesian, _CARTESIAN_NAMES),
    ):
        if model is not None and (st is None or not len(st)):
            raise InputError(path, topic, f"a DMP model without IK joints ({JOINT_STATES_TOPIC})")
        if model is not None:
            check_model(model, ws, names, path, topic)
    for name, plan in (d.dmp_plans or {}).items():
        t = plan.time_from_start_s
        finite = np.isfinite(plan.positions).all() and (plan.velocities is None or np.isfinite(plan.velocities).all())
        if not (len(t) and finite and np.all(np.diff(t) > 0)) or len(set(plan.joint_names)) != len(plan.joint_names):
            raise InputError(
                path,
                PLAN_PREFIX + name,
                "waypoints that are not finite, repeat a joint name, or do not follow each other in time",
            )
        _check_joints(plan.joint_names, path, PLAN_PREFIX + name)
        if len(t) > MAX_PLAN_STEPS + 1:
            raise InputError(
                path, PLAN_PREFIX + name, f"{len(t)} waypoints, more than a plan has ({MAX_PLAN_STEPS + 1})"
            )
    for name, poses in (d.dmp_plan_paths or {}).items():
        # the viewer and the report draw these: a position past the bound or a non-unit quaternion is not a pose
        fine = valid_poses(poses.position, poses.quat_xyzw).all()
        if not fine:
            raise InputError(
                path,
                PLAN_PREFIX + name + PATH_SUFFIX,
                "a pose that is not finite, out of bounds or not a unit quaternion",
            )


def _check_joints(names: Sequence[str], path: str | Path, topic: str) -> None:
    """Joint values name exactly Baxter's right-arm joints (any order): the summary, the
    report, the viewer and the export index them by these names."""
    if sorted(names) != sorted(RIGHT_ARM_JOINTS):
        missing = sorted(set(RIGHT_ARM_JOINTS) - set(names))
        other = sorted(set(names) - set(RIGHT_ARM_JOINTS))
        what = "lacks " + ", ".join(missing) if missing else "names " + ", ".join(other[:3])
        raise InputError(path, topic, f"not Baxter's right-arm joints: {what}")


def _window_length_ns(provenance: dict[str, str]) -> int | None:
    """The window length, ns, of the config a provenance records (None without one)."""
    try:
        config = untrusted_json(provenance.get("config", "{}"))
    except ValueError:
        return None  # the config's own readers say what is wrong with it
    clean = config.get("clean") if isinstance(config, dict) else None
    w = clean.get("window_s") if isinstance(clean, dict) else None
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
        return None
    return round(w * NS)


def _check_spacing(ws: WindowStats, provenance: dict[str, str], path: str | Path) -> None:
    """Windows of one length, each starting where the one before ends, stamped at its centre;
    the length the provenance's config says, when it says one."""
    if not len(ws):
        return
    w = int(ws.end_ns[0] - ws.start_ns[0])
    start = int(ws.start_ns[0]) + ws.index * w
    if w <= 0 or not (
        np.array_equal(ws.start_ns, start)
        and np.array_equal(ws.end_ns, start + w)
        and np.array_equal(ws.stamp_ns, start + w // 2)
    ):
        raise InputError(
            path, WINDOWS_TOPIC, "windows are not of one length, one after the other, stamped at their centres"
        )
    made_with = _window_length_ns(provenance)
    if made_with is not None and made_with != w:
        raise InputError(
            path,
            WINDOWS_TOPIC,
            f"windows of {w / NS:g} s, but the {PROVENANCE} config's window_s is {made_with / NS:g} s",
        )


def _check_histograms(d: Derived, path: str | Path) -> None:
    """Each histogram's edges increase, and its counts are the windows it is of:
    ``discarded_fraction`` those with records, ``range/...`` and ``std/...`` those with a
    pose, ``orientation_spread`` those with a pose and a spread."""
    ws = d.windows
    with_pose = int(ws.has_pose.sum())
    of = {
        "discarded_fraction": int((ws.records_in > 0).sum()),
        "orientation_spread": int((ws.has_pose & np.isfinite(ws.orientation_spread_deg)).sum()),
    }
    for name, h in d.histograms.items():
        edges, counts = h.bin_edges, h.counts
        where = f"{HISTOGRAMS_TOPIC} {name}"
        if len(edges) != len(counts) + 1 or not np.isfinite(edges).all() or np.any(np.diff(edges) <= 0):
            raise InputError(path, where, "bin edges that are not finite and increasing, one more than the counts")
        expected = of.get(name, with_pose if name.startswith(("range/", "std/")) else None)
        if expected is not None and int(counts.sum()) != expected:
            raise InputError(path, where, f"counts {int(counts.sum())} windows, the file has {expected} it is of")


def check_model(model: DmpModel, ws: WindowStats, names: tuple[str, ...], path: str | Path, topic: str) -> None:
    """``InputError`` unless a DMP model's numbers are what the stage can have learned: its
    dimensions ``names``, the gains, phase constant, sample time and basis count within the
    ``[dmp]`` config's ranges, and tau within the file's windows, in at most
    ``MAX_PLAN_STEPS`` steps. Checked before ``plan`` or ``experiments`` allocate anything."""

    def bounded(key: str, value: float, lo: float | None = None, hi: float | None = None) -> None:
        r = range_of(DmpConfig, key)
        lo, hi = r.lo if lo is None else lo, r.hi if hi is None else hi
        if not lo <= value <= hi:
            raise InputError(path, topic, f"the DMP model's {key} {value:g} is not in [{lo:g}, {hi:g}]")

    if sorted(model.names) != sorted(names) or len(model.names) != len(names):
        raise InputError(
            path, topic, f"the DMP model's dimensions {', '.join(model.names)[:80]} are not {', '.join(names)}"
        )
    bounded("k_gain", model.k_gain)
    bounded("d_gain", model.d_gain)
    bounded("dt_s", model.dt_s)
    phase = range_of(DmpConfig, "phase_at_tau")
    if not -math.log(phase.hi) <= model.alpha <= -math.log(phase.lo):
        raise InputError(
            path,
            topic,
            f"the DMP model's alpha {model.alpha:g} is not -ln(phase_at_tau) for any phase_at_tau in {phase}",
        )
    bounded("basis_functions", len(model.centres), lo=1)
    if not ((model.centres > 0) & (model.centres <= 1)).all() or not (model.widths > 0).all():
        raise InputError(
            path, topic, "the DMP model's basis centres are not phases in (0, 1] or a width is not positive"
        )
    first, last = (int(ws.start_ns[0]), int(ws.end_ns[-1])) if len(ws) else (0, 0)
    end = model.stamp_ns + model.tau_s * NS
    if not (model.tau_s > 0 and first <= model.stamp_ns and end <= last):
        raise InputError(
            path, topic, f"the DMP model's {model.tau_s:g} s from {model.stamp_ns / NS:g} s lie outside the windows"
        )
    if model.tau_s / model.dt_s > MAX_PLAN_STEPS:
        raise InputError(
            path, topic, f"the DMP model asks for {model.tau_s / model.dt_s:.0f} steps, more than {MAX_PLAN_STEPS}"
        )


def check_derived_of(d: Derived, take: Take, take_sha256: str | None = None) -> None:
    """``InputError`` unless the derived file ``d`` is ``take``'s: its provenance names the
    take's sha256 (``take_sha256``, computed when not given), and its windows start at the
    take's first frame and cover its body's last one (a time base shifted against the take
    puts every derived number beside the wrong frames)."""
    claimed = d.provenance.get("input_sha256")
    if not claimed:
        raise InputError(d.path or "", PROVENANCE, "names no input_sha256: which take it was made from cannot be told")
    if claimed != (take_sha256 or sha256_file(take.path)):
        made_from = d.provenance.get("input", "another take")
        raise InputError(
            d.path or "", PROVENANCE, f"made from {made_from} (sha256 {claimed[:12]}...), not from {take.path.name}"
        )
    ws, st = d.windows, take.skeleton.stamp_ns
    last = int(st[first_body(take.skeleton.body_id)][-1])
    if len(ws) and (int(ws.start_ns[0]) != int(st[0]) or not ws.start_ns[-1] <= last < ws.end_ns[-1]):
        raise InputError(
            d.path or "",
            WINDOWS_TOPIC,
            f"windows from {(int(ws.start_ns[0]) - int(st[0])) / NS:+.3f} s to {(int(ws.end_ns[-1]) - int(st[0])) / NS:+.3f} s "
            f"of the take's first frame: not its time base (its frames span 0 to {(last - int(st[0])) / NS:.3f} s)",
        )
