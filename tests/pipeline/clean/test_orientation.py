"""Stage 5: R = [n o a] and its quaternion, sign-correct and hemisphere-continuous; beyond the
thesis, the SO(3) filter, orientation outliers, the records' spread and robust means."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from demoreel.pipeline.clean.orientation import (
    angle_deg,
    angular_spread_deg,
    fill_from_neighbours,
    gaussian_so3,
    hand_frame,
    hemisphere_continuous,
    matrix_to_quat_xyzw,
    mean_rotation,
    orientation,
    outlier_windows,
    record_frames,
    window_orientation,
)


def _naive_quat_xyzw(R):
    """Thesis eq. 3.16-3.19: a positive root for every component."""
    w = np.sqrt(1 + R[0, 0] + R[1, 1] + R[2, 2]) / 2
    x = np.sqrt(max(1 + R[0, 0] - R[1, 1] - R[2, 2], 0)) / 2
    y = np.sqrt(max(1 - R[0, 0] + R[1, 1] - R[2, 2], 0)) / 2
    z = np.sqrt(max(1 - R[0, 0] - R[1, 1] + R[2, 2], 0)) / 2
    return np.array([x, y, z, w])


def test_hand_frame_of_known_points():
    # a along +z (wrist to hand), thumb towards +x: n = a x WT = +y, o = a x n = -x
    pts = np.array([[[0, 0, 0], [0, 0, 0.1], [0.05, 0, 0.03]]], float)
    R, valid = hand_frame(pts)
    np.testing.assert_allclose(R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    q = matrix_to_quat_xyzw(R)
    np.testing.assert_allclose(q[0], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)
    assert valid.all()


def test_sign_correct_where_the_naive_formula_loses_the_sign():
    true = Rotation.from_rotvec(np.radians(120) * np.array([1.0, -1.0, 0.5]) / 1.5)
    R = true.as_matrix()
    # the hand points that make this R = [n o a]: hand along a, thumb in the a-o plane
    a, o = R[:, 2], R[:, 1]
    w = np.array([0.3, -0.2, 0.1])
    pts = np.stack([w, w + 0.1 * a, w + 0.05 * a - 0.04 * o])[None]
    Rk, _ = hand_frame(pts)
    np.testing.assert_allclose(Rk[0], R, atol=1e-12)
    q = matrix_to_quat_xyzw(Rk)[0]
    naive = _naive_quat_xyzw(R)
    assert abs(abs(np.dot(q, true.as_quat())) - 1) < 1e-12  # same rotation as the truth
    assert abs(np.dot(naive, true.as_quat())) < 0.99  # the naive one is another rotation
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)
    assert not np.allclose(Rotation.from_quat(naive).as_matrix(), R, atol=1e-3)


def test_consecutive_quaternions_stay_in_one_hemisphere():
    rots = Rotation.from_rotvec(np.linspace(0, 3 * np.pi, 40)[:, None] * [0, 0, 1.0])
    q = rots.as_quat() * np.where(np.arange(40) % 3 == 0, -1, 1)[:, None]
    out = hemisphere_continuous(q)
    assert ((out[1:] * out[:-1]).sum(axis=1) > 0).all() and out[0, 3] >= 0
    np.testing.assert_allclose(Rotation.from_quat(out).as_matrix(), rots.as_matrix(), atol=1e-12)


def test_degenerate_medians_give_no_orientation():
    pts = np.array(
        [
            [[0, 0, 0], [0, 0, 0.1], [0.05, 0, 0.03]],
            [[0, 0, 0], [0, 0, 0.1], [0, 0, 0.05]],  # thumb on the wrist-hand line
            [[0, 0, 0], [0, 0, 0.0], [0.05, 0, 0.03]],  # hand on the wrist
            [[np.nan] * 3, [0, 0, 0.1], [0.05, 0, 0.03]],  # a window without records
        ],
        float,
    )
    q, valid, stats = orientation(pts)
    assert valid.tolist() == [True, False, False, False] and q.shape == (1, 4)
    assert stats.windows_without_orientation == 2
    assert np.isclose(np.linalg.norm(q[0]), 1.0)


@pytest.mark.parametrize("seed", range(3))
def test_random_frames_are_proper_rotations(seed):
    pts = np.random.default_rng(seed).normal(size=(500, 3, 3))
    R, valid = hand_frame(pts)
    assert valid.all()
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    q = matrix_to_quat_xyzw(R)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)


def test_shepperd_matches_scipy_up_to_sign_including_half_turns():
    rots = Rotation.random(2000, random_state=1)
    half = Rotation.from_rotvec(
        np.pi * np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1 / np.sqrt(2), 1 / np.sqrt(2), 0]])
    )
    R = np.concatenate([rots.as_matrix(), half.as_matrix(), np.eye(3)[None]])
    q = matrix_to_quat_xyzw(R)
    ref = Rotation.from_matrix(R).as_quat()
    np.testing.assert_allclose(np.abs((q * ref).sum(axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)


# ------------------------------------------------------- beyond the thesis: SO(3), outliers


def _index(m):
    return np.arange(m, dtype=np.int64)


def test_so3_filter_keeps_a_constant_rotation_whatever_the_signs():
    q = np.tile(Rotation.from_rotvec([0.3, -1.2, 0.4]).as_quat(), (30, 1))
    q[::4] *= -1  # q and -q: the same rotation
    out = gaussian_so3(q, _index(30), 2.0, np.linspace(1, 15, 30))
    np.testing.assert_allclose(angle_deg(out, q), 0.0, atol=1e-6)
    assert ((out[1:] * out[:-1]).sum(axis=1) > 0).all()


def test_so3_filter_through_a_half_turn_does_not_flip():
    # about z from 150 deg to 210 deg: w crosses 0 at 180 deg, where a per-component filter
    # on unaligned quaternions would average q and -q into nothing
    angle = np.radians(np.linspace(150, 210, 41))
    truth = Rotation.from_rotvec(angle[:, None] * [0.0, 0.0, 1.0])
    q = truth.as_quat() * np.where(np.arange(41) % 2, -1.0, 1.0)[:, None]
    out = gaussian_so3(q, _index(41), 1.5, np.ones(41))
    err = angle_deg(out, truth.as_quat())
    # a rotation at constant rate is unchanged inside; at the ends the window is one-sided
    assert err[6:-6].max() < 1e-6 and err.max() < 3.0
    turned = (truth.inv() * Rotation.from_quat(out)).magnitude()
    assert np.degrees(turned).max() < 3.0


def test_so3_filter_weights_and_gaps():
    q = np.tile([0.0, 0.0, 0.0, 1.0], (5, 1))
    q[2] = Rotation.from_rotvec([0, 0, np.radians(30)]).as_quat()
    # a window of weight 0 takes its orientation from its neighbours
    out = gaussian_so3(q, _index(5), 1.0, np.array([1, 1, 0, 1, 1.0]))
    np.testing.assert_allclose(angle_deg(out[2], [0, 0, 0, 1.0]), 0.0, atol=1e-9)
    # windows 40 windows away from the rest are no one's neighbours
    idx = np.array([0, 1, 2, 40, 41])
    far = gaussian_so3(q[[0, 1, 3, 2, 2]], idx, 1.0, np.ones(5))
    np.testing.assert_allclose(angle_deg(far[3:], q[[2, 2]]), 0.0, atol=1e-9)
    # sigma 0: nothing changes
    np.testing.assert_array_equal(gaussian_so3(q, _index(5), 0.0, np.ones(5)), q)


def test_a_single_outlier_window_is_flagged_and_filled_from_its_neighbours():
    rate = np.radians(4.0)  # a slow turn, 4 deg a window, plus 3 deg of noise
    rng = np.random.default_rng(3)
    truth = Rotation.from_rotvec(np.arange(20)[:, None] * rate * np.array([0.0, 1.0, 0.0]))
    noisy = Rotation.from_rotvec(np.radians(3) * rng.normal(size=(20, 3)) / np.sqrt(3)) * truth
    q = noisy.as_quat()
    q[9] = (Rotation.from_rotvec([np.radians(150), 0, 0]) * truth[9]).as_quat()  # a flipped thumb
    index = _index(20)
    bad = outlier_windows(q, index, 45.0)
    assert bad.tolist() == [i == 9 for i in range(20)]
    filled = fill_from_neighbours(q, index, bad)
    np.testing.assert_array_equal(filled[~bad], q[~bad])
    expected = Slerp([8, 10], Rotation.from_quat(q[[8, 10]]))([9]).as_quat()
    np.testing.assert_allclose(angle_deg(filled[9], expected[0]), 0.0, atol=1e-9)
    assert angle_deg(filled[9], truth[9].as_quat()) < 10.0
    assert not outlier_windows(q, index, 0.0).any()  # 0 turns the check off
    # a neighbourhood of fewer than 3 windows judges nothing
    assert not outlier_windows(q[[0, 9]], np.array([0, 9]), 45.0).any()


def test_window_orientation_flags_the_outlier_in_the_window_fields():
    truth = Rotation.from_rotvec(np.arange(12)[:, None] * np.radians(2) * np.array([1.0, 0.0, 0.0]))
    R = truth.as_matrix()
    # 5 records per window whose W, H, T give exactly the window's R; window 6 turned 120 deg
    turned = Rotation.from_rotvec([0, 0, np.radians(120)]).as_matrix()
    R[6] = R[6] @ turned
    a, o = R[:, :, 2], R[:, :, 1]
    w = np.zeros((12, 3))
    pts = np.stack([w, w + 0.085 * a, w + 0.04 * a - 0.05 * o], axis=1)  # (12, 3, 3)
    records = np.repeat(pts, 5, axis=0)
    window = np.repeat(np.arange(12), 5)
    out, stats = window_orientation(
        pts,
        record_frames(np.moveaxis(records, 0, 2)),
        window,
        np.full(12, 5),
        source="points",
        sigma_windows=0.0,
        outlier_deg=45.0,
    )
    assert out.valid.all() and out.outlier.tolist() == [i == 6 for i in range(12)] and stats.outlier_windows == 1
    np.testing.assert_allclose(out.spread_deg, 0.0, atol=1e-5)  # every record agrees with its window
    assert angle_deg(out.quat_xyzw[6], truth[6].as_quat()) < 1e-6  # half-way between 5 and 7


def test_angular_spread_is_the_rms_angle_to_the_window():
    base = Rotation.from_rotvec([0.2, 0.1, -0.3])
    angles = np.radians([0.0, 10.0, 20.0, 30.0])
    recs = Rotation.from_rotvec(angles[:, None] * [0.0, 0.0, 1.0]) * base
    frames_ = np.transpose(recs.as_matrix(), (2, 1, 0))  # [column, axis, record]
    spread = angular_spread_deg(frames_, np.array([0, 0, 0, 1]), np.stack([base.as_matrix(), base.as_matrix()]))
    np.testing.assert_allclose(spread, [np.sqrt((0 + 100 + 400) / 3), 30.0], rtol=1e-9)


def test_record_frames_equal_hand_frame():
    pts = np.random.default_rng(5).normal(size=(300, 3, 3))
    R, _ = hand_frame(pts)
    np.testing.assert_allclose(np.transpose(record_frames(np.moveaxis(pts, 0, 2)), (2, 1, 0)), R, atol=1e-14)


def test_robust_mean_rotation_ignores_a_few_records_far_off():
    centre = Rotation.from_rotvec([0.4, -0.2, 1.0])
    rng = np.random.default_rng(2)
    recs = Rotation.from_rotvec(np.radians(5) * rng.normal(size=(20, 3))) * centre
    q = recs.as_quat()
    q[:3] = (Rotation.from_rotvec([np.pi * 0.9, 0, 0]) * centre).as_quat()  # 3 of 20 far off
    q[::2] *= -1
    mean = mean_rotation(q, np.zeros(20, np.int64), 1, centre.as_quat()[None])
    plain = Rotation.from_quat(q * np.sign((q * centre.as_quat()).sum(1))[:, None]).mean().as_quat()
    assert angle_deg(mean[0], centre.as_quat()) < 3.0 < angle_deg(plain, centre.as_quat())


def test_window_means_are_huber_means_that_shrug_off_a_spike():
    from demoreel.pipeline.clean import windows as clean
    from demoreel.pipeline.clean.frames import ArmRecords
    from demoreel.pipeline.config import CleanConfig

    rng = np.random.default_rng(4)
    base = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.085], [0.05, 0.0, 0.03]])
    pts = base + rng.normal(0, 0.005, (15, 3, 3))
    pts[7, 0] += [0.10, 0.0, 0.0]  # a 10 cm wrist spike
    stamp = np.arange(15, dtype=np.int64) * 33_333_333
    arm = ArmRecords(stamp, pts, np.full(15, 2, np.uint8), np.zeros((15, 3)))
    win, _ = clean.clean_windows(arm, CleanConfig())
    mean = clean.window_means(win.kept, win)
    clean_mean = np.delete(pts, 7, axis=0).mean(axis=0)
    assert np.linalg.norm(mean[0, 0] - clean_mean[0]) < 0.5 * np.linalg.norm(pts[:, 0].mean(0) - clean_mean[0])
    np.testing.assert_allclose(mean[0, 1:], pts[:, 1:].mean(axis=0), atol=2e-3)


# The thesis's method, one config away: /clean/pose of the demo's takes, as the code before
# the SO(3) filter made them (sha256 of the concatenated CDR payloads, recorded from the
# derived files of the commit before it).
THESIS_POSE_SHA256 = {
    ("pick-place", 1): "0fd5091027a5ea0e81f1479c5928d198fd4b8dba9da7e9d07fa73f0ce85303ce",
    # the pour preset's offsets [0.35, -0.15, -0.15] (issue 11), through the code before issue 10
    ("pour", 2): "7a30555e97686eddde8a9adda71ef74dbc81f182c4eb3d30bf27e30682937b28",
}


@pytest.mark.parametrize("demo, seed", list(THESIS_POSE_SHA256))
def test_the_thesis_orientation_is_one_config_away_byte_for_byte(demo, seed):
    import hashlib

    from demoreel.pipeline.clean import clean_take, frames, smooth
    from demoreel.pipeline.clean import windows as clean
    from demoreel.pipeline.config import load_config
    from demoreel.recorder.synthetic import synthesize
    from demoreel.schemas import codec

    st = synthesize(demo, seed=seed, noise="kinect")
    preset = load_config(preset=demo).clean
    thesis = preset.thesis_orientation()
    out, stats = clean_take(st.frames, st.joint_names, thesis)
    payloads = codec.encode_pose_series(out.pose)
    assert hashlib.sha256(b"".join(payloads)).hexdigest() == THESIS_POSE_SHA256[(demo, seed)]
    # and the same bytes as the thesis's steps 4-6 composed by hand
    arm, _ = frames.arm_in_robot_frame(st.frames, st.joint_names, thesis.origin)
    win, _ = clean.clean_windows(arm, thesis)
    q, valid, _ = orientation(win.median_m)
    wrist, _ = smooth.offset_and_smooth(win.median_m[valid, 0], thesis.offsets, thesis.gaussian_sigma)
    by_hand = codec.encode_pose_series(type(out.pose)(win.stats.stamp_ns[valid], wrist, q, "base"))
    assert payloads == by_hand and stats.orientation.outlier_windows == 0
    assert not out.windows.orientation_outlier.any() and np.isfinite(out.windows.orientation_spread_deg[valid]).all()
    # the defaults change the orientation, never the position
    new, _ = clean_take(st.frames, st.joint_names, preset)
    np.testing.assert_array_equal(new.pose.position, out.pose.position)
    assert angle_deg(new.pose.quat_xyzw, out.pose.quat_xyzw).max() > 1.0


@pytest.mark.parametrize("demo", ["pick-place", "pour"])
def test_orientation_goals_on_synthetic_takes(demo):
    """The issue's goals on seeds 0-4 with the preset: orientation RMSE at most half of the
    position-only (thesis) pipeline's, the same position, and no orientation change between
    consecutive poses over 30 deg unless the ground truth turns that fast over the same step."""

    from demoreel.pipeline.clean import clean_take
    from demoreel.pipeline.clean.accuracy import accuracy, orientation_steps_deg, truth_at
    from demoreel.pipeline.config import load_config
    from demoreel.recorder.synthetic import synthesize

    cfg = load_config(preset=demo).clean
    thesis = cfg.thesis_orientation()
    new_rmse, old_rmse = [], []
    for seed in range(5):
        st = synthesize(demo, seed=seed)
        new, _ = clean_take(st.frames, st.joint_names, cfg)
        old, _ = clean_take(st.frames, st.joint_names, thesis)
        a, b = accuracy(new.pose, st.ground_truth, cfg.offsets), accuracy(old.pose, st.ground_truth, cfg.offsets)
        new_rmse.append(a.orientation_rmse_deg)
        old_rmse.append(b.orientation_rmse_deg)
        assert a.position_rmse_cm == b.position_rmse_cm
        _, truth = truth_at(st.ground_truth, new.pose.stamp_ns)
        steps, truth_steps = orientation_steps_deg(new.pose.quat_xyzw), orientation_steps_deg(truth)
        assert (steps <= np.maximum(30.0, truth_steps)).all()
        assert a.max_orientation_step_deg == pytest.approx(steps.max())
        assert a.max_orientation_step_excess_deg == pytest.approx((steps - truth_steps).max())
    assert np.mean(new_rmse) <= 0.5 * np.mean(old_rmse)
    assert max(new_rmse) < min(old_rmse)


def test_adaptive_filter_is_wide_where_the_hand_holds_still_and_narrow_where_it_turns():
    from demoreel.pipeline.clean.orientation import adaptive_so3, window_weights

    k = 60
    t = np.clip((np.arange(k) - 25) / 5.0, 0, 1)
    angle = np.radians(90) * (10 * t**3 - 15 * t**4 + 6 * t**5)  # a 90 deg turn in 5 windows
    truth = Rotation.from_rotvec(angle[:, None] * [0.0, 0.0, 1.0])
    rng = np.random.default_rng(0)
    spread = 30.0  # records scattered by 30 deg, 14 a window: each window's mean is off ~8 deg
    noise = Rotation.from_rotvec(np.radians(spread / np.sqrt(14)) * rng.normal(size=(k, 3)) / np.sqrt(3))
    q = (noise * truth).as_quat()
    weight = window_weights(np.full(k, 14), np.full(k, spread))
    out, sigma = adaptive_so3(q, _index(k), 4.0, weight)
    still = (np.arange(k) < 15) | (np.arange(k) > 40)
    assert np.median(sigma[still]) == 4.0 and sigma[26:30].max() <= 2.0
    rmse = lambda x: np.sqrt((angle_deg(x, truth.as_quat()) ** 2).mean())
    wide, narrow = gaussian_so3(q, _index(k), 4.0, weight), gaussian_so3(q, _index(k), 1.0, weight)
    assert rmse(out) < min(rmse(wide), rmse(narrow)) < rmse(q)
    assert angle_deg(out[24:32], truth[24:32].as_quat()).max() < angle_deg(wide[24:32], truth[24:32].as_quat()).max()


@pytest.mark.parametrize("seed", [6, 18])
def test_a_run_of_outliers_is_eaten_from_its_edges(seed):
    """The default config lets a burst's Inferred thumbs through: runs of bad windows, whose
    middle sees mostly bad neighbours. The repeated passes flag it all."""
    import dataclasses

    from demoreel.pipeline.clean import clean_take
    from demoreel.pipeline.clean.accuracy import truth_at
    from demoreel.pipeline.clean.orientation import _hampel_pass
    from demoreel.pipeline.config import CleanConfig
    from demoreel.recorder.synthetic import synthesize

    st = synthesize("pour", seed=seed)
    cfg = dataclasses.replace(CleanConfig(), orientation_sigma=0)
    raw, _ = clean_take(st.frames, st.joint_names, dataclasses.replace(cfg, orientation_outlier_deg=0))
    index, q = np.flatnonzero(raw.windows.has_pose), raw.pose.quat_xyzw
    one = _hampel_pass(q, index, 45.0, np.arange(len(q)))
    bad = outlier_windows(q, index, 45.0)
    _, truth = truth_at(st.ground_truth, raw.pose.stamp_ns)
    err = angle_deg(q, truth)
    later = bad & ~one
    assert (bad >= one).all() and later.any() and (err[later] > 100).any()
    assert (err[~bad] < 45).all()  # every window more than 45 deg off is caught
    # the stage flags the same windows in /clean/windows, and fills them from their neighbours
    filled, stats = clean_take(st.frames, st.joint_names, cfg)
    assert filled.windows.orientation_outlier[index].tolist() == bad.tolist() and stats.orientation.outlier_windows
    assert angle_deg(filled.pose.quat_xyzw, truth)[bad].max() < 45


def test_slerp_at_is_scipys_slerp():
    from demoreel.pipeline.clean.accuracy import slerp_at

    rng = np.random.default_rng(7)
    t_known = np.cumsum(rng.uniform(0.01, 0.05, 300))
    q = Rotation.random(300, random_state=8).as_quat()
    t = np.concatenate([t_known[[0, 5, -1]], rng.uniform(t_known[0], t_known[-1], 200)])
    got = slerp_at(t_known, q, t)
    want = Slerp(t_known, Rotation.from_quat(q))(t)
    assert np.degrees((Rotation.from_quat(got) * want.inv()).magnitude()).max() < 1e-9
    np.testing.assert_allclose(got, want.as_quat(), atol=1e-12)  # the same hemisphere too: figures plot them
    with pytest.raises(ValueError, match="increasing"):
        slerp_at(np.array([0.0, 1.0, 1.0]), q[:3], np.array([0.5]))
