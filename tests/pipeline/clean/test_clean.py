"""Stages 2-4 and 6 against hand-computed cases, and cleaning against ground truth."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from demoreel.pipeline.clean import clean_take, frames, orientation
from demoreel.pipeline.clean import windows as clean
from demoreel.pipeline.clean.accuracy import accuracy
from demoreel.pipeline.clean.frames import ArmRecords, TakeError
from demoreel.pipeline.clean.smooth import offset_and_smooth
from demoreel.pipeline.config import CleanConfig
from demoreel.schemas.arrays import PoseSeries

W, H, T = np.zeros(3), np.array([0.0, 0.0, 0.1]), np.array([0.06, 0.0, 0.03])  # cos(WT, WH) ~ 0.447


def _arm(points, stamp_ns=None, state=None):
    points = np.asarray(points, np.float64)
    n = len(points)
    st = np.arange(n, dtype=np.int64) * 33_333_334 if stamp_ns is None else np.asarray(stamp_ns, np.int64)
    return ArmRecords(
        st, points, np.full(n, 2, np.uint8) if state is None else np.asarray(state, np.uint8), np.zeros((n, 3))
    )


def test_windows_are_t0_plus_k_half_seconds_stamped_at_their_centres():
    st = np.array([10, 20, 499_999_999, 500_000_010, 1_600_000_000]) + 7_000_000_000
    win = clean.assign_windows(st, 0.5)
    assert win.index.tolist() == [0, 0, 0, 1, 3] and win.count == 4
    assert win.centre_ns()[1] == 7_000_000_010 + 750_000_000


def test_a_take_shorter_than_one_window_is_a_take_error():
    with pytest.raises(TakeError, match="shorter than one window"):
        clean.assign_windows(np.arange(14) * 33_333_333, 0.5)
    clean.assign_windows(np.arange(15) * 33_333_333, 0.5)  # 15 frames at 30 Hz fill it


def test_thumb_on_the_wrist_hand_line_is_discarded_and_the_rest_give_exact_statistics():
    rng = np.random.default_rng(3)
    pts = np.tile(np.stack([W, H, T]), (15, 1, 1)) + rng.normal(0, 0.002, (15, 3, 3))
    pts[4, 2] = pts[4, 0] + 0.9 * (pts[4, 1] - pts[4, 0]) + [0.001, 0, 0]  # thumb collapsed: cos ~ 0.99
    pts[9, 1] = np.nan  # a lost hand
    out, stats = clean.clean_windows(_arm(pts), CleanConfig())
    kept = np.delete(pts, [4, 9], axis=0)
    assert stats.records_discarded == 2 and out.stats.records_discarded[0] == 2
    assert out.stats.discarded_fraction[0] == np.float32(2 / 15)
    np.testing.assert_allclose(out.median_m[0], np.median(kept, axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.stats.range_m[0], kept.max(0) - kept.min(0), atol=1e-15)
    np.testing.assert_allclose(out.stats.std_m[0], kept.std(axis=0), atol=1e-15)
    assert out.keep.tolist() == [i not in (4, 9) for i in range(15)]


def test_cosine_rule_boundary_and_degenerate_vectors():
    pts = np.array([[W, H, T], [W, H, W], [W, W, T], [W, H, H * 2]])
    keep, cos = clean.cosine_keep(pts, 0.95)
    assert keep.tolist() == [True, False, False, False]
    assert cos[0] == pytest.approx(0.03 / np.hypot(0.06, 0.03)) and cos[3] == pytest.approx(1.0)
    assert np.isnan(cos[1]) and np.isnan(cos[2])


def test_an_all_discarded_window_has_no_pose_and_is_flagged():
    good = np.tile(np.stack([W, H, T]), (15, 1, 1))
    bad = np.tile(np.stack([W, H, 0.5 * H]), (15, 1, 1))  # every thumb on the line
    pts = np.concatenate([good, bad, good])
    st = np.arange(45, dtype=np.int64) * 33_333_334
    fr = _arm(pts, st)
    win, stats = clean.clean_windows(fr, CleanConfig())
    assert win.stats.has_pose.tolist() == [True, False, True]
    assert win.stats.discarded_fraction[1] == 1.0 and np.isnan(win.stats.std_m[1]).all()
    assert stats.windows_without_records_kept == 1
    q, valid, _ = orientation.orientation(win.median_m)
    assert valid.tolist() == [True, False, True] and len(q) == 2


def test_grouped_stats_match_per_group_numpy_on_ragged_groups():
    rng = np.random.default_rng(7)
    group = np.sort(rng.choice([0, 1, 2, 4, 5, 9], size=200))
    values = rng.normal(size=(200, 4))
    med, rng_, std, count = clean.grouped_stats(group, values, 11)
    for g in range(11):
        sel = values[group == g]
        assert count[g] == len(sel)
        if len(sel):
            np.testing.assert_allclose(med[g], np.median(sel, axis=0), atol=1e-14)
            np.testing.assert_allclose(rng_[g], np.ptp(sel, axis=0), atol=1e-14)
            np.testing.assert_allclose(std[g], sel.std(axis=0), atol=1e-14)
        else:
            assert np.isnan(med[g]).all()


def test_a_window_set_with_no_kept_record_at_all():
    med, _rng, std, count = clean.grouped_stats(np.zeros(0, np.int64), np.zeros((0, 9)), 3)
    assert count.tolist() == [0, 0, 0] and np.isnan(med).all() and np.isnan(std).all() and med.shape == (3, 9)


def test_records_out_of_time_order_give_the_same_windows():
    rng = np.random.default_rng(5)
    pts = np.tile(np.stack([W, H, T]), (90, 1, 1)) + rng.normal(0, 0.01, (90, 3, 3))
    st = np.arange(90, dtype=np.int64) * 33_333_334
    ordered, _ = clean.clean_windows(_arm(pts, st), CleanConfig())
    perm = np.concatenate([[0], 1 + rng.permutation(89)])  # the first frame stays first (t0)
    shuffled, _ = clean.clean_windows(_arm(pts[perm], st[perm]), CleanConfig())
    np.testing.assert_array_equal(shuffled.median_m, ordered.median_m)
    np.testing.assert_array_equal(shuffled.stats.range_m, ordered.stats.range_m)
    np.testing.assert_allclose(shuffled.stats.std_m, ordered.stats.std_m, rtol=1e-12)
    with pytest.raises(TakeError, match="frame 1"):
        clean.assign_windows(st[[5, 0, 6]], 0.05)


def test_tracking_state_rules():
    pts = np.tile(np.stack([W, H, T]), (15, 1, 1))
    state = [2] * 10 + [1] * 3 + [0] * 2
    for cfg, discarded in (
        (CleanConfig(), 0),
        (CleanConfig(reject_not_tracked=True), 2),
        (CleanConfig(reject_inferred=True), 5),
    ):
        _, stats = clean.clean_windows(_arm(pts, state=state), cfg)
        assert stats.records_discarded == stats.discarded_by_tracking_state == discarded


def test_offsets_then_gaussian_on_the_wrist():
    p = np.zeros((9, 3))
    p[4] = [1.0, 0.0, 0.0]
    out, _ = offset_and_smooth(p, (0.1, 0.2, 0.3), 1.0)
    np.testing.assert_allclose(out[:, 1:], np.tile([0.2, 0.3], (9, 1)))
    assert out[4, 0] == pytest.approx(0.1 + 1 / np.sqrt(2 * np.pi), abs=1e-4) and out[:, 0].sum() == pytest.approx(
        0.9 + 1.0
    )
    same, _ = offset_and_smooth(p, (0, 0, 0), 0.0)
    np.testing.assert_array_equal(same, p)


def test_histograms_count_every_window_once():
    pts = np.tile(np.stack([W, H, T]), (60, 1, 1)) + np.random.default_rng(0).normal(0, 0.01, (60, 3, 3))
    win, _ = clean.clean_windows(_arm(pts), CleanConfig())
    ws = dataclasses.replace(win.stats, orientation_spread_deg=np.array([10.0, 95.0, 179.9, np.nan]))
    hs = clean.histograms(ws, 10)
    assert len(hs) == 1 + 2 * 9 + 1 and hs["discarded_fraction"].counts.sum() == 4
    spread = hs["orientation_spread"]
    assert spread.unit == "deg" and spread.bin_edges[[0, -1]].tolist() == [0.0, 180.0]
    assert spread.counts.tolist() == [1, 0, 0, 0, 0, 1, 0, 0, 0, 1]  # the window without a spread is not counted
    assert hs["std/thumb/z"].counts.sum() == 4 and len(hs["std/thumb/z"].bin_edges) == 11
    assert hs["range/wrist/x"].bin_edges[-1] == pytest.approx(win.stats.range_m.max())


# ---------------------------------------------------------------- against ground truth


def _uncleaned(st):
    """No cleaning: the mean of all records of a window, orientation from the means."""
    arm, _ = frames.arm_in_robot_frame(st.frames, st.joint_names)
    win = clean.assign_windows(arm.stamp_ns, 0.5)
    flat = arm.points_robot_m.reshape(-1, 9)
    fin = np.isfinite(flat).all(axis=1)
    count = np.bincount(win.index[fin], minlength=win.count)
    mean = np.stack([np.bincount(win.index[fin], flat[fin, c], minlength=win.count) for c in range(9)], 1)
    mean = (mean / count[:, None]).reshape(-1, 3, 3)
    q, valid, _ = orientation.orientation(mean)
    return PoseSeries(win.centre_ns()[valid], mean[valid, 0], q, "base")


@pytest.mark.parametrize("demo", ["pick-place", "pour"])
def test_cleaning_beats_no_cleaning_against_ground_truth(demo):
    from demoreel.recorder.synthetic import synthesize

    st = synthesize(demo, seed=1, duration_s=60)
    raw = accuracy(_uncleaned(st), st.ground_truth, (0, 0, 0))
    cfg = CleanConfig(reject_inferred=True, offsets=(0.3, -0.1, 0.2))
    out, _ = clean_take(st.frames, st.joint_names, cfg)
    got = accuracy(out.pose, st.ground_truth, cfg.offsets)
    # the bad-hand bursts (Inferred hand and thumb) ruin the orientation of a plain mean
    assert got.orientation_rmse_deg * 2 < raw.orientation_rmse_deg
    assert got.position_rmse_cm < 1.5 * raw.position_rmse_cm and got.position_rmse_cm < 2.0
    assert got.poses > 0.7 * raw.poses


def test_noise_free_take_is_recovered_exactly_enough():
    from demoreel.recorder.synthetic import synthesize

    st = synthesize("pour", seed=2, noise="none")
    out, stats = clean_take(st.frames, st.joint_names, CleanConfig(gaussian_sigma=0, orientation_sigma=0))
    acc = accuracy(out.pose, st.ground_truth, (0, 0, 0))
    assert stats.clean.records_discarded == 0 and stats.orientation.outlier_windows == 0
    assert acc.orientation_rmse_deg < 1.0 and acc.position_rmse_cm < 0.5
    # the SO(3) filter's price without noise: it rounds off the 90 deg pour turn a little (a
    # fixed sigma of 1.5 windows costs 4 deg; weights that trusted the still windows' zero
    # spread millions of times over the turn's cost 8)
    smoothed, _ = clean_take(st.frames, st.joint_names, CleanConfig(gaussian_sigma=0))
    assert 0.5 < accuracy(smoothed.pose, st.ground_truth, (0, 0, 0)).orientation_rmse_deg < 3.0


@settings(max_examples=60, deadline=None)
@given(
    sizes=hs.lists(hs.integers(0, 20), min_size=1, max_size=12),
    data=hs.data(),
)
def test_grouped_stats_property(sizes, data):
    """Any group sizes (empty, single, duplicates): the numbers numpy gives group by group."""
    m = sum(sizes)
    values = np.array(
        data.draw(
            hs.lists(hs.sampled_from([-1.5, 0.0, 0.25, 2.0, 1e-3]) | hs.floats(-5, 5), min_size=2 * m, max_size=2 * m)
        ),
        np.float64,
    ).reshape(m, 2)
    group = np.repeat(np.arange(len(sizes)), sizes)
    med, rng, std, count = clean.grouped_stats(group, values, len(sizes))
    assert count.tolist() == sizes
    for g, n in enumerate(sizes):
        sel = values[group == g]
        if n:
            np.testing.assert_array_equal(med[g], np.median(sel, axis=0))
            np.testing.assert_array_equal(rng[g], sel.max(0) - sel.min(0))
            np.testing.assert_allclose(std[g], sel.std(axis=0), rtol=1e-12, atol=1e-12)
        else:
            assert np.isnan(med[g]).all() and np.isnan(rng[g]).all() and np.isnan(std[g]).all()


def test_the_cleaning_stages_import_no_file_io():
    """Stages 1-6 are pure computation: no MCAP, CDR or derived-file module comes with them."""
    code = (
        "import sys; import demoreel.pipeline.clean.windows, demoreel.pipeline.clean.frames, demoreel.pipeline.clean.orientation, "
        "demoreel.pipeline.clean.smooth; print(' '.join(sys.modules))"
    )
    loaded = set(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    )
    io_modules = {
        "mcap",
        "rosbags",
        "demoreel.schemas.reader",
        "demoreel.schemas.codec",
        "demoreel.pipeline.derived.file",
    }
    assert "demoreel.pipeline.clean.windows" in loaded and not (io_modules & loaded)
