"""The runner: read a take, run the stages, write ``NAME.derived.mcap`` with provenance.

The stages are plain functions over arrays (``demoreel.pipeline.frames``, ``clean``, ``orientation``,
``smooth``); :func:`clean_take` composes stages 1-6 without any I/O. The runner's pipeline is
the list :data:`STEPS`: each step takes the take, the :class:`~demoreel.pipeline.derived.Derived` built
so far and the config, and returns the extended ``Derived`` and its statistics. A later stage
(IK, DMP) is one function and one ``Step`` appended to the list.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from demoreel import __version__
from demoreel.pipeline import clean, frames, orientation, smooth
from demoreel.pipeline.config import CleanConfig, PipelineConfig
from demoreel.pipeline.derived import (
    AXES,
    POINTS,
    ROBOT_FRAME,
    Derived,
    Histogram,
    WindowStats,
    derived_path_for,
    read_derived,
    read_provenance,
    write_derived,
)
from demoreel.schemas.codec import PoseSeries
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import Take, read_take, sha256_file


@dataclass(frozen=True)
class CleanOutput:
    """Stages 1-6 of one take: per-window statistics, poses and histograms."""

    windows: WindowStats
    pose: PoseSeries
    histograms: dict[str, Histogram]


def clean_take(skeleton, joint_names: tuple[str, ...], config: CleanConfig) -> tuple[CleanOutput, dict]:
    """Stages 1-6 on arrays: robot frame, windows, cosine filter, medians, orientation,
    offsets and smoothing.

    Parameters
    ----------
    skeleton : ``demoreel.schemas.codec.SkeletonFrames`` of the take
    joint_names : the layout's joint names
    config : the ``[clean]`` section

    Returns
    -------
    The output and ``{"frames": ..., "clean": ..., "orientation": ..., "smooth": ...}``;
    ``demoreel.pipeline.frames.TakeError`` for a take the stages cannot use.
    """
    arm, s_frames = frames.arm_in_robot_frame(skeleton, joint_names, config.origin)
    win, s_clean = clean.clean_windows(arm, config)
    quat, valid, s_orient = orientation.orientation(win.median_m)
    wrist, s_smooth = smooth.offset_and_smooth(win.median_m[valid, 0], config.offsets, config.gaussian_sigma)
    ws = dataclasses.replace(win.stats, has_pose=valid)
    pose = PoseSeries(ws.stamp_ns[valid], wrist, quat, ROBOT_FRAME)
    stats = {"frames": s_frames, "clean": s_clean, "orientation": s_orient, "smooth": s_smooth}
    return CleanOutput(ws, pose, clean.histograms(ws, config.histogram_bins)), stats


# ------------------------------------------------------------------------------------- steps


@dataclass(frozen=True)
class Step:
    """One stage of the runner: ``run(take, derived_so_far, config) -> (derived, stats)``;
    ``derived_so_far`` is None for the first step. Skipped when ``enabled(config)`` is false."""

    name: str
    run: Callable[[Take, Derived | None, PipelineConfig], tuple[Derived, dict]]
    enabled: Callable[[PipelineConfig], bool] = lambda config: True
    # Several takes at once, with the same results as ``run`` on each (archive reprocessing);
    # None: the runner calls ``run`` take by take.
    run_many: Callable[[list[Take], list[Derived], PipelineConfig], list[tuple[Derived, dict]]] | None = None


def _clean_step(take: Take, _: Derived | None, config: PipelineConfig) -> tuple[Derived, dict]:
    out, stats = clean_take(take.skeleton, take.joint_names, config.clean)
    return Derived(windows=out.windows, pose=out.pose, histograms=out.histograms), stats


def _with_ik(derived: Derived, result, config: PipelineConfig) -> Derived:
    from demoreel.pipeline.baxter import RIGHT_ARM_JOINTS
    from demoreel.pipeline.derived import IkStatus, JointStates

    pose, ws = derived.pose, derived.windows
    js = JointStates(pose.stamp_ns, RIGHT_ARM_JOINTS, result.q_rad)
    status = IkStatus(
        pose.stamp_ns,
        ws.index[ws.has_pose],
        result.success,
        result.position_residual_m,
        result.orientation_residual_deg,
        tuple(str(r) for r in result.reason),
        config.ik.tip,
    )
    return dataclasses.replace(derived, ik_joint_states=js, ik_status=status)


def _ik_step(take: Take, derived: Derived | None, config: PipelineConfig) -> tuple[Derived, dict]:
    from demoreel.pipeline.ik import solve_ik  # torch is imported only when the IK stage runs

    result, stats = solve_ik(derived.pose.position, derived.pose.quat_xyzw, config.ik)
    return _with_ik(derived, result, config), stats


def _ik_many(takes: list[Take], deriveds: list[Derived], config: PipelineConfig) -> list[tuple[Derived, dict]]:
    from demoreel.pipeline.ik import solve_ik_batch

    results, stats = solve_ik_batch([(d.pose.position, d.pose.quat_xyzw) for d in deriveds], config.ik)
    return [(_with_ik(d, r, config), st) for d, r, st in zip(deriveds, results, stats["takes"], strict=True)]


STEPS: list[Step] = [
    Step("clean", _clean_step),
    Step("ik", _ik_step, lambda config: config.ik.enabled, run_many=_ik_many),
]


# -------------------------------------------------------------------------------- provenance


@functools.cache
def code_version() -> str:
    """The package version plus a digest of the sources that make derived files, so a change
    to a stage (or a message definition) makes older derived files out of date."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for sub, pattern in (("pipeline", "*.py"), ("schemas", "*.py"), ("schemas/msg", "*.msg")):
        for p in sorted((root / sub).glob(pattern)):
            h.update(p.name.encode() + b"\0" + p.read_bytes())
    return f"{__version__}+src.{h.hexdigest()[:12]}"


def provenance(config: PipelineConfig, take_path: Path, take_sha256: str) -> dict[str, str]:
    """The ``provenance`` metadata record of a derived file (DESIGN.md)."""
    return {
        "config": config.to_json(),
        "config_sha256": config.sha256(),
        "code_version": code_version(),
        "input": Path(take_path).name,
        "input_sha256": take_sha256,
        "made_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def is_up_to_date(
    take: str | Path, derived: str | Path, config: PipelineConfig, take_sha256: str | None = None
) -> bool:
    """Whether ``derived`` was made from exactly this take's bytes, this config and this code
    (``take_sha256``: the take's digest, if the caller has it already)."""
    derived = Path(derived)
    if not derived.is_file():
        return False
    try:
        prov = read_provenance(derived)
    except InputError:
        return False
    return (
        prov.get("config_sha256") == config.sha256()
        and prov.get("code_version") == code_version()
        and prov.get("input_sha256") == (take_sha256 or sha256_file(take))
    )


# ---------------------------------------------------------------------------------- summary


def _distribution(values: np.ndarray) -> dict[str, float | None]:
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"mean": None, "median": None, "p95": None, "max": None}
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
    }


def accuracy(pose: PoseSeries, ground_truth: PoseSeries, offsets_m) -> dict[str, float | int | None]:
    """RMSE of ``pose`` against the ground truth taken at the pose stamps.

    Ground truth has no offsets, so the configured offsets are subtracted from ``pose``
    first. The ground truth is interpolated to the pose stamps (linear in position, slerp in
    orientation; stamps outside its span take its end values).

    Returns ``{"position_rmse_cm", "orientation_rmse_deg", "poses"}``.
    """
    if len(pose) == 0 or len(ground_truth) < 2:
        return {"position_rmse_cm": None, "orientation_rmse_deg": None, "poses": len(pose)}
    gt_t = (ground_truth.stamp_ns - ground_truth.stamp_ns[0]) / 1e9
    t = np.clip((pose.stamp_ns - ground_truth.stamp_ns[0]) / 1e9, gt_t[0], gt_t[-1])
    gt_p = np.column_stack([np.interp(t, gt_t, ground_truth.position[:, i]) for i in range(3)])
    gt_r = Slerp(gt_t, Rotation.from_quat(ground_truth.quat_xyzw))(t)
    err_p = pose.position - np.asarray(offsets_m, np.float64) - gt_p
    angle = (Rotation.from_quat(pose.quat_xyzw) * gt_r.inv()).magnitude()
    return {
        "position_rmse_cm": float(100 * np.sqrt((err_p**2).sum(axis=1).mean())),
        "orientation_rmse_deg": float(np.degrees(np.sqrt((angle**2).mean()))),
        "poses": len(pose),
    }


def summarize(derived: Derived, config: PipelineConfig, ground_truth: PoseSeries | None = None) -> dict:
    """Cleaning statistics (and accuracy, with ground truth) of one derived file, as JSON-ready
    numbers: read from the file's arrays, so fresh and up-to-date outputs report alike."""
    ws = derived.windows
    h = derived.histograms.get("discarded_fraction")
    out: dict = {
        "windows": len(ws),
        "windows_without_pose": int((~ws.has_pose).sum()),
        "records_in": int(ws.records_in.sum()),
        "records_discarded": int(ws.records_discarded.sum()),
        "discarded_fraction": {
            **_distribution(ws.discarded_fraction[ws.records_in > 0]),
            "histogram": None if h is None else {"bin_edges": h.bin_edges.tolist(), "counts": h.counts.tolist()},
        },
    }
    for kind, arr in (("range_m", ws.range_m), ("std_m", ws.std_m)):
        sel = arr[ws.has_pose]
        out[kind] = {
            point: {axis: _distribution(sel[:, p, a]) for a, axis in enumerate(AXES)} for p, point in enumerate(POINTS)
        }
    if ground_truth is not None:
        out["accuracy"] = accuracy(derived.pose, ground_truth, config.clean.offsets)
    if derived.ik_status is not None:
        out["ik"] = ik_summary(derived.ik_status, derived.ik_joint_states)
    return out


def ik_summary(status, joint_states) -> dict:
    """Success, failure reasons, largest residuals and joint step of the stored IK channels."""
    n = len(status)
    reasons, counts = np.unique(np.array(status.reason, dtype=str)[~status.success], return_counts=True)
    q = joint_states.position
    return {
        "poses": n,
        "solved": int(status.success.sum()),
        "failures": {str(r): int(c) for r, c in zip(reasons, counts, strict=True)},
        "first_pose_solved": bool(status.success[0]) if n else None,
        "max_position_residual_mm": float(1000 * status.position_residual_m.max()) if n else None,
        "max_orientation_residual_deg": float(status.orientation_residual_deg.max()) if n else None,
        "max_joint_step_rad": float(np.abs(np.diff(q, axis=0)).max()) if n > 1 else 0.0,
        "tip": status.tip,
    }


# ------------------------------------------------------------------------------------ runner


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_take` did for one take."""

    take: Path
    derived: Path
    skipped: bool  # the derived file was up to date and left alone
    summary: dict
    stats: dict  # per-step statistics; empty when skipped


def run_steps(take: Take, config: PipelineConfig, steps: list[Step] | None = None) -> tuple[Derived, dict]:
    """Every enabled step on a loaded take (no I/O); stage ``TakeError``s become
    ``InputError``s naming the take."""
    return run_steps_many([take], config, steps)[0]


def run_steps_many(
    takes: list[Take], config: PipelineConfig, steps: list[Step] | None = None
) -> list[tuple[Derived, dict]]:
    """:func:`run_steps` on several loaded takes; a step with ``run_many`` (IK) solves them all
    in one batch, with the same results as take by take. Stage ``TakeError``s become
    ``InputError``s naming the take."""
    out: list[tuple[Derived | None, dict]] = [(None, {}) for _ in takes]
    for step in STEPS if steps is None else steps:
        if not step.enabled(config):
            continue
        if step.run_many is not None and out[0][0] is not None and len(takes) > 1:
            done = step.run_many(takes, [d for d, _ in out], config)
            out = [(d, {**st, step.name: s}) for (d, s), (_, st) in zip(done, out, strict=True)]
            continue
        for i, take in enumerate(takes):
            derived, st = out[i]
            try:
                derived, st[step.name] = step.run(take, derived, config)
            except frames.TakeError as err:
                raise InputError(take.path, err.where, err.what) from None
            out[i] = (derived, st)
    assert all(d is not None for d, _ in out), "the first step makes the derived data"
    return out  # type: ignore[return-value]


def process_takes(
    take_paths: list[str | Path],
    config: PipelineConfig,
    *,
    out_dir: str | Path | None = None,
    force: bool = False,
    batch: int = 32,
    on_result: Callable[[ProcessResult], None] | None = None,
) -> list[ProcessResult]:
    """Process takes into their derived files (beside each, or in ``out_dir``).

    Takes go through the steps ``batch`` at a time, so the IK of a whole group is one solve
    (``demoreel.pipeline.ik.solve_ik_batch``: many more poses per second than take by take, the same
    solutions). An up-to-date derived file (same take bytes, config and code, see
    :func:`is_up_to_date`) is left alone unless ``force``. The takes are only read; each
    derived file is written under a temporary name, then renamed. ``on_result`` is called
    as each take's result is ready (a progress bar).
    """
    results: list[ProcessResult] = []
    paths = [Path(p) for p in take_paths]
    for start in range(0, len(paths), max(batch, 1)):
        pending: list[tuple[Path, Path, Take, str]] = []
        for take_path in paths[start : start + max(batch, 1)]:
            out = derived_path_for(take_path, out_dir)
            take = read_take(take_path)
            digest = sha256_file(take_path)  # once: for the up-to-date check and the provenance
            if not force and is_up_to_date(take_path, out, config, digest):
                result = ProcessResult(
                    take_path, out, True, summarize(read_derived(out), config, take.ground_truth), {}
                )
                results.append(result)
                if on_result:
                    on_result(result)
            else:
                pending.append((take_path, out, take, digest))
        if not pending:
            continue
        for (take_path, out, take, digest), (derived, stats) in zip(
            pending, run_steps_many([t for _, _, t, _ in pending], config), strict=True
        ):
            derived = dataclasses.replace(derived, provenance=provenance(config, take_path, digest))
            write_derived(out, derived)
            result = ProcessResult(take_path, out, False, summarize(derived, config, take.ground_truth), stats)
            results.append(result)
            if on_result:
                on_result(result)
    order = {p: i for i, p in enumerate(paths)}
    return sorted(results, key=lambda r: order[r.take])


def process_take(
    take_path: str | Path,
    config: PipelineConfig,
    *,
    out_dir: str | Path | None = None,
    force: bool = False,
) -> ProcessResult:
    """Process one take into its derived file (beside it, or in ``out_dir``); see
    :func:`process_takes`."""
    return process_takes([take_path], config, out_dir=out_dir, force=force)[0]
