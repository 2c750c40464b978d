"""The stages as the runner's steps: plain functions over arrays, in order, without I/O.

:func:`clean_take` composes stages 1-6 (``frames``, ``clean``, ``orientation``, ``smooth``).
:data:`STEPS` is the runner's list of :class:`Step`; each takes a batch of takes, the
:class:`~demoreel.pipeline.derived.contents.Derived` of each so far (None before the first step) and the
config, and returns each take's extended ``Derived`` with its statistics. One code path serves
one take and many: a step without a batched form maps its single-take function
(:meth:`Step.each`); the IK step solves a whole batch at once with the same results as take
by take. A later stage is one function and one entry in :data:`STEPS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from demoreel.pipeline.clean import frames, orientation, smooth
from demoreel.pipeline.clean import windows as clean
from demoreel.pipeline.config import CleanConfig, PipelineConfig
from demoreel.pipeline.derived.contents import ROBOT_FRAME, Derived, Histogram, IkStatus, JointStates, WindowStats
from demoreel.pipeline.ik.speed import speed_check
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
from demoreel.schemas.arrays import PoseSeries, SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import Take


@dataclass(frozen=True)
class CleanOutput:
    """Stages 1-6 of one take: per-window statistics, poses and histograms."""

    windows: WindowStats
    pose: PoseSeries
    histograms: dict[str, Histogram]


@dataclass(frozen=True)
class CleanTakeStats:
    """Statistics of stages 1-6, one per stage."""

    frames: frames.FrameStats
    clean: clean.CleanStats
    orientation: orientation.OrientationStats
    smooth: smooth.SmoothStats


def clean_take(
    skeleton: SkeletonFrames, joint_names: tuple[str, ...], config: CleanConfig
) -> tuple[CleanOutput, CleanTakeStats]:
    """Stages 1-6 on arrays: robot frame, windows, cosine filter, medians, orientation,
    offsets and smoothing.

    Parameters
    ----------
    skeleton : the take's frames
    joint_names : the layout's joint names
    config : the ``[clean]`` section

    Returns
    -------
    The output and its statistics; ``demoreel.pipeline.clean.frames.TakeError`` for a take the
    stages cannot use.
    """
    arm, s_frames = frames.arm_in_robot_frame(skeleton, joint_names, config.origin)
    win, s_clean = clean.clean_windows(arm, config)
    kept = win.kept
    points = clean.window_means(kept, win) if config.orientation_source == "points" else win.median_m
    orient, s_orient = orientation.window_orientation(
        points,
        orientation.record_frames(kept.points_m),
        kept.window,
        win.stats.records_in - win.stats.records_discarded,
        source=config.orientation_source,
        sigma_windows=config.orientation_sigma,
        outlier_deg=config.orientation_outlier_deg,
        adaptive=config.orientation_adaptive,
    )
    valid = orient.valid
    wrist, s_smooth = smooth.offset_and_smooth(win.median_m[valid, 0], config.offsets, config.gaussian_sigma)
    ws = dataclasses.replace(
        win.stats,
        has_pose=valid,
        orientation_outlier=orient.outlier,
        orientation_spread_deg=orient.spread_deg,
    )
    pose = PoseSeries(ws.stamp_ns[valid], wrist, orient.quat_xyzw, ROBOT_FRAME)
    out = CleanOutput(ws, pose, clean.histograms(ws, config.histogram_bins))
    return out, CleanTakeStats(s_frames, s_clean, s_orient, s_smooth)


# A step's batched form: (takes, derived so far per take, config) -> (derived, stats) per take.
StepRun = Callable[[list[Take], list[Derived | None], PipelineConfig], list[tuple[Derived, Any]]]


@dataclass(frozen=True)
class Step:
    """One stage of the runner; skipped when ``enabled(config)`` is false."""

    name: str
    run: StepRun
    enabled: Callable[[PipelineConfig], bool] = lambda config: True

    @classmethod
    def each(
        cls,
        name: str,
        run_one: Callable[[Take, Derived | None, PipelineConfig], tuple[Derived, Any]],
        enabled: Callable[[PipelineConfig], bool] = lambda config: True,
    ) -> Step:
        """A step from its single-take form ``run_one(take, derived_so_far, config)``; a stage's
        ``TakeError`` becomes an ``InputError`` naming the take."""

        def run(takes: list[Take], deriveds: list[Derived | None], config: PipelineConfig):
            out = []
            for take, derived in zip(takes, deriveds, strict=True):
                try:
                    out.append(run_one(take, derived, config))
                except frames.TakeError as err:
                    raise InputError(take.path, err.where, err.what) from None
            return out

        return cls(name, run, enabled)


def _clean_one(take: Take, _: Derived | None, config: PipelineConfig) -> tuple[Derived, CleanTakeStats]:
    out, stats = clean_take(take.skeleton, take.joint_names, config.clean)
    return Derived(windows=out.windows, pose=out.pose, histograms=out.histograms), stats


def _ik_batch(takes: list[Take], deriveds: list[Derived], config: PipelineConfig) -> list[tuple[Derived, Any]]:
    from demoreel.pipeline.ik import solve_ik_batch  # torch is imported only when the IK stage runs

    results, stats = solve_ik_batch(
        [(d.pose.position, d.pose.quat_xyzw) for d in deriveds], config.ik, [d.pose.stamp_ns for d in deriveds]
    )
    chain = kinematics.baxter_right_arm(config.ik.tip)
    out = []
    for d, r, st in zip(deriveds, results, stats, strict=True):
        pose, ws = d.pose, d.windows
        js = JointStates(pose.stamp_ns, RIGHT_ARM_JOINTS, r.q_rad)
        speed = speed_check(r.q_rad, pose.stamp_ns, chain.velocity_limits_rad_s)
        status = IkStatus(
            pose.stamp_ns,
            ws.index[ws.has_pose],
            r.success,
            r.position_residual_m,
            r.orientation_residual_deg,
            tuple(str(x) for x in r.reason),
            config.ik.tip,
            speed.within,
            speed.ratio,
            tuple(chain.joint_names[j] if j >= 0 else "" for j in speed.joint),
        )
        out.append((dataclasses.replace(d, ik_joint_states=js, ik_status=status), st))
    return out


def _dmp_batch(takes: list[Take], deriveds: list[Derived], config: PipelineConfig) -> list[tuple[Derived, Any]]:
    from demoreel.pipeline.dmp.stage import run_dmp  # planning solves IK: torch only when it runs

    return run_dmp([t.meta.label for t in takes], deriveds, config)


STEPS: list[Step] = [
    Step.each("clean", _clean_one),
    Step("ik", _ik_batch, lambda config: config.ik.enabled),
    Step("dmp", _dmp_batch, lambda config: config.ik.enabled and config.dmp.enabled),
]


def run_steps(
    takes: list[Take], config: PipelineConfig, steps: list[Step] | None = None
) -> list[tuple[Derived, dict[str, Any]]]:
    """Every enabled step on loaded takes (no I/O): each take's ``Derived`` and its statistics
    by step name."""
    deriveds: list[Derived | None] = [None] * len(takes)
    stats: list[dict[str, Any]] = [{} for _ in takes]
    for step in STEPS if steps is None else steps:
        if not step.enabled(config):
            continue
        for i, (derived, st) in enumerate(step.run(takes, deriveds, config)):
            deriveds[i] = derived
            stats[i][step.name] = st
    assert all(d is not None for d in deriveds), "the first step makes the derived data"
    return list(zip(deriveds, stats, strict=True))  # type: ignore[arg-type]
