"""The recording's text panel (``/summary``): what the take is, how clean it was, how IK and
the plans went, formatted from the take's :class:`~demoreel.pipeline.summary.TakeSummary`."""

from __future__ import annotations

from collections.abc import Mapping

from demoreel.pipeline.clean.windows import COSINE, KEPT, OTHER_BODY
from demoreel.pipeline.contents import AXES
from demoreel.pipeline.summary import Distribution, TakeSummary, summarize
from demoreel.replay.take_view import TakeView, derived_config


def summary_markdown(view: TakeView) -> str:
    """The take's summary as markdown: its metadata and the cosine filter's verdicts, and with a
    derived file the cleaning, accuracy, IK, plans and provenance of its summary."""
    take, d, m = view.take, view.derived, view.take.meta
    n = len(take.skeleton)
    dur = float(view.time_s[-1]) if n else 0.0
    lines = [
        f"# {view.name}",
        "",
        f"- **subject** {m.subject} · **demonstration** {m.label or '—'} · **take** {m.take}",
        f"- **source** {m.source or '—'} · **device** {m.device} · {m.frame_rate:g} Hz · recorded {m.recorded_at or '—'}",
        f"- {n} frames, {dur:.1f} s, layout {take.skeleton.layout}",
    ]
    if m.notes:
        lines.append(f"- notes: {m.notes}")
    kept = view.verdict == KEPT
    lines += [
        "",
        "## Cleaning",
        f"- cosine filter (cos > {view.clean.cosine_max}): {int((view.verdict == COSINE).sum())} "
        f"records discarded, {int((~kept).sum())} in all ({100 * (1 - kept.mean()):.1f} %)",
    ]
    others = int((view.verdict == OTHER_BODY).sum())
    if others:
        lines.append(f"- {others} frames of other bodies than the take's (the first frame's) dropped")
    if d is None:
        lines.append("- no derived file: run `demoreel process` on the take")
        return "\n".join(lines) + "\n"
    s = summarize(take, d, derived_config(d))
    lines += _cleaning(s, view.clean.window_s) + _accuracy(s) + _ik(s) + _plans(view)
    prov = d.provenance
    if prov:
        lines += [
            "",
            "## Provenance",
            f"- {d.path.name if d.path else ''}: code {prov.get('code_version', '?')}, "
            f"config sha256 {prov.get('config_sha256', '?')[:12]}, made {prov.get('made_at', '?')}",
        ]
    return "\n".join(lines) + "\n"


def _largest(dists: Mapping[str, Distribution]) -> float:
    """The largest maximum of per-axis distributions (0 when none has a value)."""
    return max((m for m in (dists[a].max for a in AXES) if m is not None), default=0.0)


def _cleaning(s: TakeSummary, window_s: float) -> list[str]:
    out = [
        f"- {s.windows} windows of {window_s:g} s, {s.windows_without_pose} without a pose; "
        f"max range wrist {100 * _largest(s.range_m['wrist']):.1f} cm, "
        f"max std {100 * _largest(s.std_m['wrist']):.1f} cm"
    ]
    spread = s.orientation_spread_deg
    if spread.median is not None:
        out.append(
            f"- orientation: {s.orientation_outlier_windows} outlier windows filled from their neighbours; "
            f"records' angular spread median {spread.median:.1f} deg, max {spread.max:.1f} deg"
        )
    return out


def _accuracy(s: TakeSummary) -> list[str]:
    acc = s.accuracy
    if acc is None or not acc.poses:
        return []
    out = [
        "",
        "## Accuracy against ground truth",
        f"- cleaned wrist pose vs truth over {acc.poses} poses (offsets removed): position RMSE "
        f"{acc.position_rmse_cm:.2f} cm, orientation RMSE {acc.orientation_rmse_deg:.1f} deg",
    ]
    if acc.max_orientation_step_deg is not None:
        out.append(
            f"- largest orientation change between consecutive poses {acc.max_orientation_step_deg:.1f} deg "
            f"(the truth's over the same steps {acc.truth_max_orientation_step_deg:.1f} deg)"
        )
    return out


def _ik(s: TakeSummary) -> list[str]:
    ik = s.ik
    if ik is None or not ik.poses:
        return []
    failed = ", ".join(f"{r} {c}" for r, c in sorted(ik.failures.items())) or "none failed"
    out = [
        "",
        "## IK",
        f"- tip {ik.tip}: {ik.solved}/{ik.poses} poses solved; {failed}",
        f"- residual: median {ik.median_position_residual_mm:.2f} mm, "
        f"max {ik.max_position_residual_mm:.2f} mm, "
        f"max {ik.max_orientation_residual_deg:.2f} deg; largest joint step {ik.max_joint_step_rad:.2f} rad",
    ]
    if ik.steps_over_velocity_limit is not None and ik.worst_joint is not None and ik.max_speed_ratio is not None:
        out.append(
            f"- joint speeds: {ik.steps_over_velocity_limit} of {ik.poses - 1} steps over the URDF "
            f"velocity limits; fastest {ik.worst_joint} {ik.worst_joint_speed_rad_s:.2f} rad/s "
            f"({100 * ik.max_speed_ratio:.0f}% of its {ik.worst_joint_limit_rad_s:g} rad/s)"
        )
    return out


def _plans(view: TakeView) -> list[str]:
    d = view.derived
    assert d is not None  # summary_markdown has returned without one
    status, plans = d.dmp_plan_status or {}, d.dmp_plans or {}
    if not plans and not status:
        return []
    out = ["", "## DMP plans"]
    for name in sorted(set(plans) | set(status)):
        p, st = plans.get(name), status.get(name)
        text = f"- `{name}`: "
        if p is None:
            text += "no trajectory"
        elif len(p.time_from_start_s):
            text += f"{len(p.time_from_start_s)} points over {p.time_from_start_s[-1]:.2f} s"
        else:
            text += "empty"
        if st is not None:
            text += f", {st.mode}, **{st.status}**" + (f" ({st.detail})" if st.detail else "")
        out.append(text)
    return out
