"""The cleaning stage, stages 1-6 composed: robot frame, windows, cosine filter, medians,
orientation, offsets and smoothing, on one take's arrays."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from demoreel.pipeline.clean import frames, orientation, smooth
from demoreel.pipeline.clean import windows as clean
from demoreel.pipeline.config import CleanConfig
from demoreel.pipeline.contents import ROBOT_FRAME, Histogram, WindowStats
from demoreel.schemas.arrays import PoseSeries, SkeletonFrames, first_body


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
    skeleton: SkeletonFrames, joint_names: tuple[str, ...], config: CleanConfig, *, t0_ns: int | None = None
) -> tuple[CleanOutput, CleanTakeStats]:
    """Stages 1-6 on arrays: robot frame, windows, cosine filter, medians, orientation,
    offsets and smoothing, of the frames of the take's one body (the first frame's; frames of
    other bodies are dropped and counted, ``FrameStats.other_body``).

    Parameters
    ----------
    skeleton : the take's frames
    joint_names : the layout's joint names
    config : the ``[clean]`` section
    t0_ns : where window 0 starts, for frames that are a stretch of a longer take (the live
        view's recent windows); None: the first frame's stamp

    Returns
    -------
    The output and its statistics; ``demoreel.pipeline.clean.frames.TakeError`` for a take the
    stages cannot use.
    """
    one = first_body(skeleton.body_id)  # a take follows one person: the first frame's body
    if not one.all():
        skeleton = skeleton.subset(one)
    arm, s_frames = frames.arm_in_robot_frame(skeleton, joint_names, config.origin)
    s_frames = dataclasses.replace(s_frames, other_body=int((~one).sum()))
    win, s_clean = clean.clean_windows(arm, config, t0_ns=t0_ns)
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
