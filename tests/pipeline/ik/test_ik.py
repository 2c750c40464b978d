"""Baxter right-arm IK: reachable and unreachable targets, limits, modes, the pipeline channels."""

import dataclasses

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from demoreel.pipeline import ik
from demoreel.pipeline.config import IkConfig, PipelineConfig, config_from_dict, load_config
from demoreel.pipeline.ik.kernel import ArmKernel
from demoreel.pipeline.ik.pool import Pool
from demoreel.pipeline.robot import baxter, kinematics, rotations
from demoreel.pipeline.robot.reachable import poses_of, smooth_joint_paths
from demoreel.pipeline.runner import process_take
from demoreel.schemas.errors import InputError

CHAIN = kinematics.baxter_right_arm("right_gripper")


def _pose(q_rad, tip="right_gripper"):
    p, R = kinematics.forward_kinematics(kinematics.baxter_right_arm(tip), np.atleast_2d(q_rad))
    return p, rotations.quat_xyzw_from_rotation(R)


def _assert_verified(res, p, quat, config):
    """Independent check of what solve_ik reports: FK of q_rad against the targets."""
    pos, R = kinematics.forward_kinematics(kinematics.baxter_right_arm(config.tip), res.q_rad)
    pr, ar = kinematics.pose_residuals(pos, R, p, rotations.rotation_from_quat_xyzw(quat))
    np.testing.assert_allclose(res.position_residual_m, pr, atol=1e-12)
    np.testing.assert_allclose(res.orientation_residual_deg, ar, atol=1e-9)
    assert kinematics.within_limits(CHAIN, res.q_rad).all()  # failures included: limits always hold
    ok = (pr <= config.position_tolerance_m) & (ar <= config.orientation_tolerance_deg)
    assert (res.success == ok).all()
    assert ((res.reason == "ok") == res.success).all()


@pytest.mark.parametrize("mode", ["tracks", "sequential"])
@pytest.mark.parametrize("tip", ["right_gripper", "right_hand_link"])
def test_reachable_smooth_trajectory_is_solved_in_tolerance(mode, tip):
    (q_true,) = smooth_joint_paths(1, 40, 0.15, seed=11)
    p, quat = _pose(q_true, tip)
    config = IkConfig(mode=mode, tip=tip)
    res, stats = ik.solve_ik(p, quat, config)
    assert res.q_rad.shape == (40, 7) and res.q_rad.dtype == np.float64
    assert res.success.all() and stats.summary.solved == 40 and stats.summary.failures == {}
    assert res.position_residual_m.max() <= 1e-3 and res.orientation_residual_deg.max() <= 1.0
    assert ik.max_joint_jump_rad(res.q_rad) < 0.5
    _assert_verified(res, p, quat, config)


def test_unreachable_and_joint_limited_targets_fail_with_their_reason():
    p_ok, quat_ok = _pose(baxter.NEUTRAL_RAD)
    p_far = p_ok + [2.0, 0.0, 0.0]  # 2 m beyond the neutral pose: out of any reach
    q_limit = np.array([2.6, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])  # s0 far beyond its 1.70 rad limit
    p_lim, quat_lim = _pose(q_limit)
    p = np.vstack([p_ok, p_far, p_lim, p_ok])
    quat = np.vstack([quat_ok, quat_ok, quat_lim, quat_ok])
    for mode in ("tracks", "sequential"):
        config = IkConfig(mode=mode)
        res, stats = ik.solve_ik(p, quat, config)
        assert res.success.tolist() == [True, False, False, True]
        assert res.reason.tolist() == ["ok", "unreachable", "joint_limits", "ok"]
        assert res.position_residual_m[1] > 1.0
        assert stats.summary.failures == {"unreachable": 1, "joint_limits": 1}
        _assert_verified(res, p, quat, config)
        assert stats.message is None


def test_sequential_first_seed_failure_is_reported_not_chained_from():
    p_ok, quat_ok = _pose(smooth_joint_paths(1, 6, 0.1, seed=3)[0])
    far = p_ok[:1] + [0.0, 0.0, 3.0]
    p, quat = np.vstack([far, p_ok]), np.vstack([quat_ok[:1], quat_ok])
    res, stats = ik.solve_ik(p, quat, IkConfig(mode="sequential"))
    assert not res.success[0] and res.reason[0] == "unreachable"
    assert "first pose not solved from first_seed (unreachable)" in stats.message
    assert stats.first_solved == 1
    # the chain restarts from first_seed, so the reachable poses after it are all solved
    assert res.success[1:].all()


def test_tracks_beat_a_seeded_chain_that_switches_branches():
    # Large smooth motions (0.3 x each joint's range): along this one the thesis's seeded chain
    # runs into a limit, loses 45% of the poses and jumps 1.45 rad (found with bench_ik's generator).
    q_true = smooth_joint_paths(12, 80, 0.3, seed=7)[2]
    p, quat = _pose(q_true)
    seq, _s_seq = ik.solve_ik(p, quat, IkConfig(mode="sequential"))
    trk, _s_trk = ik.solve_ik(p, quat, IkConfig(mode="tracks"))
    assert ik.max_joint_jump_rad(seq.q_rad) > 1.0 and seq.success.mean() < 0.8
    assert trk.success.all() and ik.max_joint_jump_rad(trk.q_rad) < 0.5
    _assert_verified(trk, p, quat, IkConfig())
    _assert_verified(seq, p, quat, IkConfig(mode="sequential"))


def test_batch_solves_each_take_like_alone():
    targets = poses_of(smooth_joint_paths(3, (20, 35), 0.15, seed=5))
    targets.append((np.zeros((0, 3)), np.zeros((0, 4))))  # an empty take is fine too
    results, stats = ik.solve_ik_batch(targets, IkConfig())
    assert [len(r.success) for r in results] == [len(p) for p, _ in targets]
    assert all(r.success.all() for r in results) and len(stats) == 4
    for r, (p, quat) in zip(results, targets, strict=True):
        _assert_verified(r, p, quat, IkConfig())
        assert ik.max_joint_jump_rad(r.q_rad) < 0.5
        alone, _ = ik.solve_ik(p, quat, IkConfig())
        np.testing.assert_array_equal(alone.q_rad, r.q_rad)  # each take's own seed stream


def test_tool_rotation_turns_the_target_frame():
    q = smooth_joint_paths(1, 10, 0.1, seed=8)[0]
    p, quat = _pose(q)
    # Hand frame given as the tool frame turned -90 deg about z; the fixed rotation undoes it.
    from scipy.spatial.transform import Rotation

    hand = (Rotation.from_quat(quat) * Rotation.from_euler("z", -90, degrees=True)).as_quat()
    config = IkConfig(tool_rotation_rpy_deg=(0.0, 0.0, 90.0))
    res, _ = ik.solve_ik(p, hand, config)
    assert res.success.all()
    np.testing.assert_allclose(
        ik.tool_target_rotation(hand, config), rotations.rotation_from_quat_xyzw(quat), atol=1e-9
    )


def test_bad_targets_and_config_keys():
    with pytest.raises(ValueError, match="finite"):
        ik.solve_ik(np.full((2, 3), np.nan), np.tile([0, 0, 0, 1.0], (2, 1)), IkConfig())
    with pytest.raises(ValueError, match="3 positions but 2"):
        ik.solve_ik(np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (2, 1)), IkConfig())
    with pytest.raises(InputError, match=r"ik\.tracks"):
        config_from_dict({"ik": {"tracks": 4}})
    with pytest.raises(InputError, match=r"ik\.tip"):
        config_from_dict({"ik": {"tip": "left_gripper"}})
    with pytest.raises(InputError, match=r"ik\.tool_rotation_rpy_deg"):
        config_from_dict({"ik": {"tool_rotation_rpy_deg": [0, 90]}})


@pytest.mark.slow
def test_process_writes_ik_channels_that_rosbags_reads(tmp_path, cli):
    take = tmp_path / "pour.mcap"
    cli("synth", "pour", "-o", take, "--seed", "2", check=True)
    config = load_config(preset="pour")
    res = process_take(take, config, out_dir=tmp_path)
    assert res.stats["ik"].summary.success_rate == 1.0 and res.summary.ik.solved == res.summary.ik.poses
    got: dict[str, list] = {}
    with AnyReader([res.derived]) as reader:
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append((conn.msgtype, reader.deserialize(raw, conn.msgtype)))
    poses = [m for _, m in got["/clean/pose"]]
    states = got["/ik/joint_states"]
    status = got["/ik/status"]
    assert len(states) == len(status) == len(poses) > 10
    assert {t for t, _ in states} == {"sensor_msgs/msg/JointState"}
    assert {t for t, _ in status} == {"demoreel_msgs/msg/IkStatus"}
    chain = kinematics.baxter_right_arm(config.ik.tip)
    for pose, (_, js), (_, st) in zip(poses, states, status, strict=True):
        assert list(js.name) == list(baxter.RIGHT_ARM_JOINTS)
        assert (js.header.stamp.sec, js.header.stamp.nanosec) == (pose.header.stamp.sec, pose.header.stamp.nanosec)
        assert (st.header.stamp.sec, st.header.stamp.nanosec) == (pose.header.stamp.sec, pose.header.stamp.nanosec)
        assert st.header.frame_id == "right_gripper" and st.success and st.reason == "ok"
        # the stored joint state really puts the gripper on the stored pose
        p, R = kinematics.forward_kinematics(chain, np.asarray(js.position))
        target = np.array([pose.pose.position.x, pose.pose.position.y, pose.pose.position.z])
        quat = [pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w]
        pr, ar = kinematics.pose_residuals(p, R, target[None], rotations.rotation_from_quat_xyzw(quat))
        assert pr[0] == pytest.approx(st.position_residual_m, abs=1e-12) and pr[0] <= 1e-3 and ar[0] <= 1.0
    idx = [st.index for _, st in status]
    assert idx == sorted(idx) and len(set(idx)) == len(idx)
    # each status says whether the step into its pose kept every joint within its URDF limit
    from demoreel.pipeline.ik.speed import speed_check

    q = np.array([js.position for _, js in states])
    stamp = np.array([s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for _, s in status], np.int64)
    check = speed_check(q, stamp, chain.velocity_limits_rad_s)
    assert [s.within_velocity_limits for _, s in status] == check.within.tolist() and check.within.all()
    np.testing.assert_allclose([s.max_speed_ratio for _, s in status], check.ratio, rtol=1e-12)
    assert [s.fastest_joint for _, s in status] == [""] + [chain.joint_names[j] for j in check.joint[1:]]
    ik_sum = res.summary.ik
    assert ik_sum.steps_over_velocity_limit == 0 and ik_sum.max_speed_ratio == pytest.approx(check.ratio.max())

    out = cli("process", take, "-o", tmp_path / "cli", "--preset", "pour", check=True).stdout
    assert f"ik pour.mcap: {len(poses)}/{len(poses)} poses solved (right_gripper)" in out
    assert (
        f"0 of {len(poses) - 1} steps over the velocity limit, fastest {ik_sum.worst_joint} "
        f"{ik_sum.worst_joint_speed_rad_s:.2f} rad/s" in out
    )


def test_ik_can_be_switched_off():
    config = dataclasses.replace(PipelineConfig(), ik=IkConfig(enabled=False))
    from demoreel.pipeline.steps import STEPS

    assert [s.name for s in STEPS if s.enabled(config)] == ["clean"]


@pytest.mark.slow
def test_process_says_when_the_first_pose_fails(tmp_path, cli):
    take = tmp_path / "pick-place.mcap"
    cli("synth", "pick-place", "-o", take, "--seed", "1", check=True)
    # offsets that put the whole demonstration 3 m in front of Baxter: nothing is reachable
    cfg = tmp_path / "far.toml"
    cfg.write_text('preset = "pick-place"\n[clean]\noffsets = [3.0, 0.0, 0.0]\n[ik]\nmode = "sequential"\n')
    proc = cli("process", take, "-o", tmp_path / "out", "--config", cfg, check=True)
    line = next(x for x in proc.stdout.splitlines() if x.startswith("ik "))
    n = int(line.split("/")[1].split()[0])
    assert line.startswith("ik pick-place.mcap: 0/") and f"failed: {n} unreachable" in line
    assert line.endswith("FIRST POSE NOT SOLVED")
    res = process_take(take, load_config(cfg), out_dir=tmp_path / "lib")
    assert res.stats["ik"].message.startswith("first pose not solved from first_seed (unreachable)")
    assert res.stats["ik"].first_solved == -1 and "no pose solved" in res.stats["ik"].message


@pytest.mark.parametrize("tip", baxter.TIP_LINKS)
def test_fused_kernel_matches_the_float64_fk_and_its_derivatives(tip):
    chain = kinematics.baxter_right_arm(tip)
    kernel = ArmKernel(chain, np.float32)
    limits = chain.limits_rad
    # random configurations, some outside the limits (the free solve of classify goes there)
    q = np.random.default_rng(4).uniform(limits[:, 0] - 1, limits[:, 1] + 1, (300, 7))
    J, p, R = kernel(q.T.astype(np.float32))
    assert J.shape == (6, 7, 300) and J.dtype == p.dtype == R.dtype == np.float32
    p64, R64 = kinematics.forward_kinematics(chain, q)
    np.testing.assert_allclose(p.T, p64, atol=1e-5)
    np.testing.assert_allclose(R.transpose(2, 0, 1), R64, atol=1e-5)
    # the Jacobian is the derivative of the float64 FK: central differences, linear and angular
    h = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = h
        (pa, Ra), (pb, Rb) = kinematics.forward_kinematics(chain, q + dq), kinematics.forward_kinematics(chain, q - dq)
        W = (Ra - Rb) / (2 * h) @ np.swapaxes(R64, 1, 2)  # the angular velocity's cross-product matrix
        omega = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        np.testing.assert_allclose(J[:3, j].T, (pa - pb) / (2 * h), atol=2e-5)
        np.testing.assert_allclose(J[3:, j].T, omega, atol=2e-5)
    # a row's result does not depend on the rows beside it (a take solves alike in any batch)
    J1, p1, R1 = kernel(q[17:20].T.astype(np.float32))
    assert np.array_equal(J1, J[..., 17:20]) and np.array_equal(p1, p[:, 17:20]) and np.array_equal(R1, R[..., 17:20])


def test_batch_result_buffers_compact_without_mixing_takes(monkeypatch):
    # Buffers of 16 rows: the pool compacts (and grows) them many times while requests of
    # different takes are in flight; every take must still get its own answer.
    monkeypatch.setattr(Pool, "BUFFER_ROWS", 16)
    targets = poses_of(smooth_joint_paths(5, (25, 35), 0.15, seed=6))
    results, _ = ik.solve_ik_batch(targets, IkConfig())
    monkeypatch.undo()
    for r, (p, quat) in zip(results, targets, strict=True):
        alone, _ = ik.solve_ik(p, quat, IkConfig())
        np.testing.assert_array_equal(alone.q_rad, r.q_rad)
        np.testing.assert_array_equal(alone.position_residual_m, r.position_residual_m)
        assert r.success.all()


# ------------------------------------------------------------ joint speeds and velocity limits


def test_speed_check_against_hand_computed_steps():
    from demoreel.pipeline.ik.speed import speed_check

    limits = CHAIN.velocity_limits_rad_s  # 1.5 (s0-e1) and 4.0 (w0-w2) rad/s
    q = np.zeros((4, 7))
    q[1, 4] = 2.5  # w0 2.5 rad in 0.5 s: 5 rad/s, 1.25 of its limit
    q[2, 4] = 2.5
    q[2, 0] = 0.6  # s0 0.6 rad in 0.5 s: 1.2 rad/s, 0.8 of its limit
    q[3] = q[2]
    q[3, 0] = 0.6 + 1.8  # s0 1.8 rad, but over a 1.5 s gap: 1.2 rad/s again
    stamps = np.array([0, 500, 1000, 2500], np.int64) * 1_000_000
    c = speed_check(q, stamps, limits)
    np.testing.assert_allclose(c.ratio, [0.0, 1.25, 0.8, 0.8])
    assert c.joint.tolist() == [-1, 4, 0, 0] and c.within.tolist() == [True, False, True, True]
    np.testing.assert_allclose(c.speed_rad_s[1, 4], 5.0) and np.testing.assert_allclose(c.speed_rad_s[3, 0], 1.2)
    summary = ik.ik_summary(np.ones(4, bool), np.zeros(4), np.zeros(4), ["ok"] * 4, q, "right_gripper", stamps)
    assert summary.steps_over_velocity_limit == 1 and summary.worst_joint == "right_w0"
    assert summary.worst_joint_speed_rad_s == pytest.approx(5.0) and summary.worst_joint_limit_rad_s == 4.0
    assert summary.max_speed_ratio == pytest.approx(1.25) and summary.max_joint_speed_rad_s == pytest.approx(5.0)
    assert summary.max_joint_step_rad == pytest.approx(2.5)
    # without stamps there is no speed to check
    blind = ik.ik_summary(np.ones(4, bool), np.zeros(4), np.zeros(4), ["ok"] * 4, q, "right_gripper", None)
    assert blind.steps_over_velocity_limit is None and blind.to_json()["worst_joint"] is None


def test_path_choice_weighs_a_step_by_its_time():
    from demoreel.pipeline.ik.path import choose_path

    # three poses of s0; pose 1 has two states: c (-0.05, a small detour) and d (1.0, the
    # straight way to pose 2's 1.3): d is less motion (1.0 + 0.3 against 0.05 + 1.35 rad)
    states = np.zeros((3, 2, 7))
    states[1, 0, 0], states[1, 1, 0] = -0.05, 1.0
    states[2, :, 0] = 1.3
    ok, limits = np.ones((3, 2), bool), CHAIN.limits_rad
    even = np.array([0, 500, 1000], np.int64) * 1_000_000
    assert choose_path(states, ok, limits, 0.0, even)[1] == 1
    assert choose_path(states, ok, limits, 0.0)[1] == 1  # no stamps: as evenly spaced
    # pose 2 comes 5 s after pose 1 (a gap of windows without a pose): the arm has the gap to
    # make the big move, so d's 1.0 rad in 0.5 s is the fast step, not c's 1.35 rad in 5 s
    gap = np.array([0, 500, 5500], np.int64) * 1_000_000
    assert choose_path(states, ok, limits, 0.0, gap)[1] == 0


def test_path_choice_avoids_a_step_over_the_velocity_limit():
    from demoreel.pipeline.ik.path import choose_path

    limits, speeds = CHAIN.limits_rad, CHAIN.velocity_limits_rad_s
    states = np.zeros((3, 2, 7))
    # state 0 moves s0 by 0.4 then 0.4 rad (0.8 rad/s) and e1 out and back by 0.05 rad;
    # state 1 moves s0 0.79 rad in the first 0.5 s (1.58 rad/s, over its 1.5 rad/s limit),
    # then 0.01 rad: less motion in all (0.8 against 0.9 rad)
    states[1, 0, 0], states[1, 0, 3], states[1, 1, 0] = 0.4, 0.05, 0.79
    states[2, :, 0] = 0.8
    ok = np.ones((3, 2), bool)
    stamps = np.array([0, 500, 1000], np.int64) * 1_000_000
    assert choose_path(states, ok, limits, 0.0, stamps).tolist()[1] == 1  # no limits given: least motion
    assert choose_path(states, ok, limits, 0.0, stamps, speeds).tolist()[1] == 0


def test_solving_with_stamps_checks_the_steps_and_refuses_bad_stamps():
    q = smooth_joint_paths(1, 30, 0.2, seed=4)[0]
    p, quat = _pose(q)
    stamps = np.arange(30, dtype=np.int64) * 500_000_000
    res, stats = ik.solve_ik(p, quat, IkConfig(), stamps)
    assert res.success.all() and stats.summary.steps_over_velocity_limit == 0
    assert stats.summary.max_joint_speed_rad_s == pytest.approx(
        np.abs(np.diff(res.q_rad, axis=0)).max() / 0.5, rel=1e-9
    )
    for bad in (stamps[::-1], stamps[:-1], np.zeros(30, np.int64)):
        with pytest.raises(ValueError, match="increasing"):
            ik.solve_ik(p, quat, IkConfig(), bad)


@pytest.mark.parametrize("demo", ["pick-place", "pour"])
def test_joint_speed_goals_on_synthetic_takes(demo):
    """The issue's goals on seeds 0-4 with the preset: no step over a velocity limit, and no
    joint step over 0.5 rad per 0.5 s that the ground truth's own IK path does not make."""
    from demoreel.pipeline.clean import clean_take
    from demoreel.pipeline.clean.accuracy import truth_at
    from demoreel.pipeline.ik.speed import speed_check, step_durations_s
    from demoreel.recorder.synthetic import synthesize

    cfg = load_config(preset=demo)
    ours, truth, stamps = [], [], []
    for seed in range(5):
        st = synthesize(demo, seed=seed)
        out, _ = clean_take(st.frames, st.joint_names, cfg.clean)
        gt_p, gt_r = truth_at(st.ground_truth, out.pose.stamp_ns)
        ours.append((out.pose.position, out.pose.quat_xyzw))
        truth.append((gt_p + np.asarray(cfg.clean.offsets), gt_r))
        stamps.append(out.pose.stamp_ns)
    a, _ = ik.solve_ik_batch(ours, cfg.ik, stamps)
    b, _ = ik.solve_ik_batch(truth, cfg.ik, stamps)
    for ra, rb, st in zip(a, b, stamps, strict=True):
        assert ra.success.all()
        assert speed_check(ra.q_rad, st, CHAIN.velocity_limits_rad_s).within.all()
        per_half_s = lambda q: np.abs(np.diff(q, axis=0)).max(axis=1) * 0.5 / step_durations_s(st)  # noqa: B023
        assert (per_half_s(ra.q_rad) <= np.maximum(0.5, per_half_s(rb.q_rad))).all()
