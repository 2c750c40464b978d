"""A take's bad windows (beyond the ``window_*`` thresholds) and their runs, worst first, each
with the ``demoreel inspect`` and ``view`` commands that go there."""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.contents import AXES, Derived
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.replay.report.checks import fmt
from demoreel.replay.take_view import TakeView


@dataclass(frozen=True)
class WindowProblem:
    """One kind of problem over K windows: ``mask`` (K,) where it happens, ``value`` (K,) the
    number that went past its threshold (NaN where none applies), in ``unit``."""

    label: str
    mask: np.ndarray
    value: np.ndarray
    unit: str = ""


def window_problems(derived: Derived, config: ReportConfig) -> list[WindowProblem]:
    """What went wrong in each window of ``derived``: no records, no pose, too many records
    discarded, wrist range or std past its threshold per axis, an orientation outlier (the
    cleaning flagged it and filled it from its neighbours), the kept records' orientation
    spread past its threshold, a failed IK pose (per reason), a joint step into the window
    past ``max_joint_step_rad``, an IK step into it over a URDF velocity limit (the value is
    ``/ik/status``'s speed / limit ratio)."""
    ws = derived.windows
    k = len(ws)
    nan = np.full(k, np.nan)
    empty = ws.records_in == 0
    out = [
        WindowProblem("no records (a gap)", empty, nan),
        WindowProblem("no pose", ~ws.has_pose & ~empty, nan),
        WindowProblem(
            "records discarded",
            np.nan_to_num(ws.discarded_fraction, nan=0.0) > config.window_max_discarded_fraction,
            ws.discarded_fraction.astype(np.float64),
        ),
    ]
    for kind, arr, limit in (
        ("range", ws.range_m, config.window_max_range_m),
        ("std", ws.std_m, config.window_max_std_m),
    ):
        for j, a in enumerate(AXES):
            v = arr[:, 0, j]
            out.append(WindowProblem(f"wrist {kind} {a}", np.nan_to_num(v, nan=0.0) > limit, v, "m"))
    spread = ws.orientation_spread_deg
    out += [
        WindowProblem("orientation outlier (filled from its neighbours)", ws.orientation_outlier.astype(bool), nan),
        WindowProblem(
            "orientation spread",
            np.nan_to_num(spread, nan=0.0) > config.window_max_orientation_spread_deg,
            spread.astype(np.float64),
            "deg",
        ),
    ]
    st, js = derived.ik_status, derived.ik_joint_states
    if st is not None and len(st):
        at = np.clip(np.searchsorted(ws.index, st.index), 0, max(k - 1, 0))
        reasons = np.asarray(st.reason, dtype=str)
        for reason in sorted(set(reasons[~st.success])):
            mask = np.zeros(k, bool)
            mask[at[(~st.success) & (reasons == reason)]] = True
            out.append(WindowProblem(f"IK failed: {reason}", mask, nan))
        if js is not None and len(js) > 1:
            step = np.zeros(k)
            step[at[1:]] = np.abs(np.diff(js.position, axis=0)).max(axis=1)
            out.append(
                WindowProblem(
                    "IK joint step", step > config.max_joint_step_rad, np.where(step > 0, step, np.nan), "rad"
                )
            )
        fast = ~np.asarray(st.within_velocity_limits, bool)
        ratio = np.full(k, np.nan)
        ratio[at[fast]] = st.max_speed_ratio[fast]
        out.append(WindowProblem("IK step over a velocity limit", np.isfinite(ratio), ratio, "×"))
    return out


@dataclass(frozen=True)
class BadRun:
    """Consecutive windows with at least one problem each.

    Attributes
    ----------
    first_window, last_window : window indices (inclusive)
    start_s, end_s : the span, seconds since the take's first frame
    at_s : the centre of the run's window with the most problems (the first of a tie)
    problems : per problem kind in it: (label, windows, worst value or None, unit)
    score : (window, problem) pairs in the run; runs are ranked by it
    """

    first_window: int
    last_window: int
    start_s: float
    end_s: float
    at_s: float
    problems: tuple[tuple[str, int, float | None, str], ...]
    score: int

    def what(self) -> str:
        """E.g. ``no pose ×16; wrist range x ×1 (worst 9.00 cm)``."""
        parts = []
        for label, n, worst, unit in self.problems:
            part = f"{label} ×{n}"
            if worst is not None:
                part += f" (worst {fmt(worst, unit)})"
            parts.append(part)
        return "; ".join(parts)


def bad_runs(view: TakeView, problems: list[WindowProblem], limit: int) -> tuple[BadRun, ...]:
    """The ``limit`` worst runs of consecutive problem windows, the most (window, problem)
    pairs first (then the earliest)."""
    d = view.derived
    if d is None or not problems or not len(d.windows):
        return ()
    ws = d.windows
    masks = np.stack([p.mask for p in problems])  # (P, K)
    per_window = masks.sum(axis=0)
    bad = per_window > 0
    if not bad.any():
        return ()
    # runs of consecutive bad windows: a new run where the window index jumps or a good one lies between
    idx = np.flatnonzero(bad)
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    scores = np.array([per_window[g].sum() for g in groups])
    order = sorted(range(len(groups)), key=lambda i: (-scores[i], groups[i][0]))[:limit]
    runs = []
    for i in order:
        g = groups[i]
        worst = g[int(np.argmax(per_window[g]))]
        kinds = []
        for p, m in zip(problems, masks, strict=True):
            n = int(m[g].sum())
            if n:
                vals = p.value[g][m[g]]
                vals = vals[np.isfinite(vals)]
                kinds.append((p.label, n, float(vals.max()) if vals.size else None, p.unit))
        runs.append(
            BadRun(
                first_window=int(ws.index[g[0]]),
                last_window=int(ws.index[g[-1]]),
                start_s=max(float(view.seconds(ws.start_ns[g[0]])), 0.0),
                end_s=float(view.seconds(ws.end_ns[g[-1]])),
                at_s=max(float(view.seconds(ws.stamp_ns[worst])), 0.0),
                problems=tuple(kinds),
                score=int(scores[i]),
            )
        )
    return tuple(runs)


def inspect_command(take: Path, at_s: float, derived: Path | None = None) -> str:
    """The ``demoreel inspect`` command that shows the frame at ``at_s``."""
    cmd = f"demoreel inspect {shlex.quote(str(take))} --at {at_s:.2f}"
    if derived is not None and derived != derived_path_for(take):
        cmd += f" --derived {shlex.quote(str(derived))}"
    return cmd


def view_command(take: Path, derived: Path | None = None) -> str:
    """The ``demoreel view`` command that opens the take in Rerun (seek to the time there)."""
    cmd = f"demoreel view {shlex.quote(str(take))}"
    if derived is not None and derived != derived_path_for(take):
        cmd += f" --derived {shlex.quote(str(derived))}"
    return cmd
