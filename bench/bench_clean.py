"""Stages 1-6 on a 1-hour take: demoreel's array version beside a vectorised pandas version.

Both get the same decoded take (the synthetic pick-and-place demonstration stretched to an
hour, Kinect noise, about 108,000 frames) and must give the same numbers, with the [clean]
defaults: the SO(3) orientation filter on. The pandas version does what a careful pandas user
would: columns for the robot-frame coordinates, the cosine rule as column arithmetic, one
``groupby`` per window computing median, std, min and max over the kept records, and the
Huber mean of the records' points (``orientation_source = "points"``) as groupby sums. Stage 5
past the window statistics (each kept record's R, the angular spread, outliers, the adaptive
SO(3) filter) and stage 6 are the same numpy functions in both, so the comparison is about
stages 1-4 and the robust means. Also timed: demoreel with the thesis's orientation
(``medians``, no filter, no outliers), to show what the filter costs. Figures are CPU seconds
(``time.process_time``), best of ``--repeat``, after loading.

    .venv/bin/python bench/bench_clean.py [--minutes 62] [--repeat 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import pandas as pd

from demoreel.pipeline.clean import CleanOutput, clean_take, orientation, smooth
from demoreel.pipeline.clean import windows as clean
from demoreel.pipeline.config import CleanConfig
from demoreel.pipeline.contents import ROBOT_FRAME
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.arrays import PoseSeries

GOAL_S = 0.1  # stages 1-6 on a 1-hour take, CPU seconds, orientation filter on
COLS = [f"{p}_{a}" for p in ("w", "h", "t") for a in "xyz"]


def pandas_clean(skeleton, joint_names, config: CleanConfig) -> CleanOutput:
    """Stages 1-6 with pandas for the frame change, the filter and the window statistics."""
    idx = {name: joint_names.index(name) for name in ("SpineBase", "WristRight", "HandRight", "ThumbRight")}
    pos = skeleton.positions
    df = pd.DataFrame({"stamp": skeleton.stamp_ns})
    sb = pos[:, idx["SpineBase"]].astype(np.float64)
    for p, joint in zip("wht", ("WristRight", "HandRight", "ThumbRight"), strict=True):
        j = pos[:, idx[joint]].astype(np.float64)
        df[f"{p}_x"] = sb[:, 2] - j[:, 2]  # eq. 3.6
        df[f"{p}_y"] = sb[:, 0] - j[:, 0]
        df[f"{p}_z"] = j[:, 1] - sb[:, 1]
    window_ns = int(round(config.window_s * 1e9))
    df["k"] = (df["stamp"] - df["stamp"].iloc[0]) // window_ns
    wh = df[["h_x", "h_y", "h_z"]].to_numpy() - df[["w_x", "w_y", "w_z"]].to_numpy()
    wt = df[["t_x", "t_y", "t_z"]].to_numpy() - df[["w_x", "w_y", "w_z"]].to_numpy()
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = (wh * wt).sum(1) / np.sqrt((wh * wh).sum(1) * (wt * wt).sum(1))
    df["keep"] = np.isfinite(cos) & (cos <= config.cosine_max)
    n_windows = int(df["k"].max()) + 1
    kept = df.loc[df["keep"], ["k", *COLS]]
    gb = kept.groupby("k")[COLS]  # one groupby; its cythonised reductions (a lambda would loop)
    full = range(n_windows)
    median = gb.median().reindex(full).to_numpy().reshape(-1, 3, 3)
    std = gb.std(ddof=0).reindex(full).to_numpy().reshape(-1, 3, 3)
    rng = (gb.max() - gb.min()).reindex(full).to_numpy().reshape(-1, 3, 3)
    rec_in = df.groupby("k").size().reindex(full, fill_value=0).to_numpy()
    n_kept = gb.size().reindex(full, fill_value=0).to_numpy()
    points = median
    if config.orientation_source == "points":
        # the Huber mean of demoreel.pipeline.clean.windows.window_means, as groupby arithmetic
        k_rows = kept["k"].to_numpy()
        med_rows = median[k_rows]
        std_rows = std[k_rows]
        vals = kept[COLS].to_numpy().reshape(-1, 3, 3)
        dist = np.sqrt(((vals - med_rows) ** 2).sum(axis=2))
        scale = clean.HUBER_K * np.sqrt((std_rows**2).sum(axis=2))
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(dist > scale, scale / dist, 1.0)
        wcols = [f"w{p}" for p in range(3)]
        weighted = pd.DataFrame((vals * w[:, :, None]).reshape(-1, 9), columns=COLS, index=kept.index).assign(
            k=kept["k"], **{c: w[:, i] for i, c in enumerate(wcols)}
        )
        sums = weighted.groupby("k").sum().reindex(full)
        points = (sums[COLS].to_numpy().reshape(-1, 3, 3)) / sums[wcols].to_numpy()[:, :, None]
    # stage 5 on the records pandas kept: the same numpy functions as demoreel's
    record_R = orientation.record_frames(kept[COLS].to_numpy().T.reshape(3, 3, -1))
    orient, _ = orientation.window_orientation(
        points,
        record_R,
        kept["k"].to_numpy(),
        n_kept,
        source=config.orientation_source,
        sigma_windows=config.orientation_sigma,
        outlier_deg=config.orientation_outlier_deg,
    )
    quat, valid = orient.quat_xyzw, orient.valid
    wrist, _ = smooth.offset_and_smooth(median[valid, 0], config.offsets, config.gaussian_sigma)
    t0 = int(skeleton.stamp_ns[0])
    k = np.arange(n_windows, dtype=np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = ((rec_in - n_kept) / rec_in).astype(np.float32)
    from demoreel.pipeline.contents import WindowStats

    ws = WindowStats(
        k,
        t0 + (2 * k + 1) * window_ns // 2,
        t0 + k * window_ns,
        t0 + (k + 1) * window_ns,
        rec_in,
        rec_in - n_kept,
        frac,
        valid,
        rng,
        std,
        orient.outlier,
        orient.spread_deg,
    )
    pose = PoseSeries(ws.stamp_ns[valid], wrist, quat, ROBOT_FRAME)
    return CleanOutput(ws, pose, clean.histograms(ws, config.histogram_bins))


def best_cpu(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=62.0, help="take length (62 min ~ 108,000 frames)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    st = synthesize("pick-place", seed=0, noise="kinect", duration_s=60 * args.minutes)
    cfg = CleanConfig(offsets=(0.35, -0.1, -0.25))
    ours, _ = clean_take(st.frames, st.joint_names, cfg)
    theirs = pandas_clean(st.frames, st.joint_names, cfg)
    for f in dataclasses.fields(ours.windows):
        a, b = getattr(ours.windows, f.name), getattr(theirs.windows, f.name)
        # degrees near 90 from sums taken in another order: 1e-12 relative
        atol = 1e-9 if f.name == "orientation_spread_deg" else 1e-12
        np.testing.assert_allclose(a, b, rtol=0, atol=atol, err_msg=f.name)
    np.testing.assert_allclose(ours.pose.position, theirs.pose.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.pose.quat_xyzw, theirs.pose.quat_xyzw, rtol=0, atol=1e-12)
    for name, h in ours.histograms.items():
        np.testing.assert_array_equal(h.counts, theirs.histograms[name].counts, err_msg=name)

    thesis = cfg.thesis_orientation()
    t_ours = best_cpu(lambda: clean_take(st.frames, st.joint_names, cfg), args.repeat)
    t_thesis = best_cpu(lambda: clean_take(st.frames, st.joint_names, thesis), args.repeat)
    t_pd = best_cpu(lambda: pandas_clean(st.frames, st.joint_names, cfg), args.repeat)
    n = len(st.frames)
    print(
        f"take: {n:,} frames ({n / 30 / 60:.1f} min at 30 Hz), {len(ours.windows):,} windows, "
        f"{int(ours.windows.records_discarded.sum()):,} records discarded"
    )
    print("same numbers: windows, poses and histograms agree to 1e-12 (the spread in degrees to 1e-9)")
    print(f"{'stages 1-6':<28}{'CPU s':>10}{'frames/s':>14}")
    print(f"{'demoreel (numpy arrays)':<28}{t_ours:>10.4f}{n / t_ours:>14,.0f}")
    print(f"{'pandas groupby':<28}{t_pd:>10.4f}{n / t_pd:>14,.0f}")
    print(f"{'demoreel, thesis orientation':<28}{t_thesis:>10.4f}{n / t_thesis:>14,.0f}   (no SO(3) filter)")
    print(f"ratio pandas / demoreel: {t_pd / t_ours:.1f}x  (aim >= 2x)")
    scaled = t_ours * 108_000 / n
    print(
        f"goal: <= {GOAL_S} s for 108,000 frames; measured {scaled:.4f} s scaled -> "
        f"{'met' if scaled <= GOAL_S else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
