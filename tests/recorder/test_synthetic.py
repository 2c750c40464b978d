"""Synthetic demonstrator: determinism, the motion's shape, the noise model's numbers, ground truth."""

import hashlib
import json

import numpy as np
import pytest
from helpers.cli import run_cli
from scipy.spatial.transform import Rotation

from demoreel.recorder.synthetic import DEMONSTRATIONS, synthesize, true_joints, write_synthetic
from demoreel.schemas.layouts import INFERRED, KINECT_V2_JOINTS, NOT_TRACKED, TRACKED
from demoreel.schemas.take import read_take

J = {n: i for i, n in enumerate(KINECT_V2_JOINTS)}
ARM_BAD = [J["HandRight"], J["HandTipRight"], J["ThumbRight"]]


def _robot(p_cam, t_cam):
    """the frame change of docs/method.md (the thesis's eq. 3.6), written out independently of the generator."""
    return np.stack(
        [t_cam[..., 2] - p_cam[..., 2], t_cam[..., 0] - p_cam[..., 0], p_cam[..., 1] - t_cam[..., 1]], axis=-1
    )


def _wht(positions):
    p = positions.astype(np.float64)
    t = p[:, J["SpineBase"]]
    return [_robot(p[:, J[k]], t) for k in ("WristRight", "HandRight", "ThumbRight")]


def _cos_wt_wh(positions):
    w, h, t = _wht(positions)
    wh, wt = h - w, t - w
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.einsum("ij,ij->i", wh, wt) / np.linalg.norm(wh, axis=1) / np.linalg.norm(wt, axis=1)


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def long_kinect():
    """Two minutes of noisy pick-place and the exact joints it was made from."""
    st = synthesize("pick-place", seed=7, noise="kinect", duration_s=120)
    return st, true_joints(st.generator, st.frames.stamp_ns)


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    for demo in DEMONSTRATIONS:
        a = write_synthetic(tmp_path / f"{demo}-a.mcap", demo, seed=3)
        b = write_synthetic(tmp_path / f"{demo}-b.mcap", demo, seed=3)
        c = write_synthetic(tmp_path / f"{demo}-c.mcap", demo, seed=4)
        assert _sha(a) == _sha(b)
        assert _sha(a) != _sha(c)


def test_none_frames_are_the_exact_joints_and_match_kinect_motion():
    exact = synthesize("pour", seed=5, noise="none")
    assert not np.any(exact.frames.tracking_state != TRACKED)
    rebuilt = true_joints(exact.generator, exact.frames.stamp_ns)
    np.testing.assert_array_equal(rebuilt.astype(np.float32), exact.frames.positions)
    # Noise does not change the motion a seed makes: same script and body in both.
    noisy = synthesize("pour", seed=5, noise="kinect")
    assert noisy.generator["script"] == exact.generator["script"]
    assert noisy.generator["body"] == exact.generator["body"]


@pytest.mark.parametrize("demo", DEMONSTRATIONS)
def test_ground_truth_is_eq_3_6_and_r_noa_of_the_exact_frames(demo):
    st = synthesize(demo, seed=2, noise="none")
    gt = st.ground_truth
    assert gt.frame_id == "base" and len(gt) == len(st.frames)
    np.testing.assert_array_equal(gt.stamp_ns, st.frames.stamp_ns)
    w, h, t = _wht(st.frames.positions)
    np.testing.assert_allclose(gt.position, w, atol=1e-6, rtol=0)
    a = (h - w) / np.linalg.norm(h - w, axis=1, keepdims=True)
    n = np.cross(a, t - w)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    o = np.cross(a, n)
    o /= np.linalg.norm(o, axis=1, keepdims=True)
    r_frames = np.stack([n, o, a], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(gt.quat_xyzw, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(gt.quat_xyzw).as_matrix(), r_frames, atol=1e-6)
    # one hemisphere: consecutive quaternions never flip sign
    assert np.all(np.einsum("ij,ij->i", gt.quat_xyzw[1:], gt.quat_xyzw[:-1]) > 0)


def test_skeleton_is_plausible_and_thumb_angle_well_defined():
    st = synthesize("pick-place", seed=0, noise="none")
    p = st.frames.positions.astype(np.float64)
    sb = p[:, J["SpineBase"]]
    assert np.all((sb[:, 2] > 1.9) & (sb[:, 2] < 2.6))  # 2-2.5 m in front of the camera
    assert 0.002 < np.ptp(sb, axis=0).max() < 0.05  # sways, a little
    bone = lambda a, b: np.linalg.norm(p[:, J[a]] - p[:, J[b]], axis=1)
    np.testing.assert_allclose(bone("ShoulderRight", "ElbowRight"), 0.28, atol=1e-5)
    np.testing.assert_allclose(bone("ElbowRight", "WristRight"), 0.25, atol=1e-5)
    assert np.all((bone("WristRight", "HandRight") > 0.08) & (bone("WristRight", "HandRight") < 0.09))
    cos = _cos_wt_wh(p)
    assert cos.min() > 0.5 and cos.max() < 0.75
    # facing the camera: the right shoulder is on the person's right (camera +x), head on top
    assert np.all(p[:, J["ShoulderRight"], 0] > p[:, J["ShoulderLeft"], 0])
    assert np.all(p[:, J["Head"], 1] > p[:, J["SpineShoulder"], 1])
    assert np.all(p[:, J["SpineShoulder"], 1] > p[:, J["SpineBase"], 1])


def test_pick_place_is_a_low_inverted_v_with_nearly_constant_orientation():
    st = synthesize("pick-place", seed=1, noise="none")
    pos, q = st.ground_truth.position, st.ground_truth.quat_xyzw
    x, y, z = pos.T
    assert np.all((x > 0.3) & (x < 0.5)) and np.all(y < 0.05)
    top = int(np.argmax(z))
    assert 0.3 * len(z) < top < 0.7 * len(z)
    assert z[top] - z[0] > 0.15 and z[top] - z[-1] > 0.15 and z[0] < 0.2
    assert y[top] - y[0] > 0.08 and y[-1] - y[top] > 0.08  # up-left, then down-left
    rel = Rotation.from_quat(q) * Rotation.from_quat(q[0]).inv()
    assert np.degrees(rel.magnitude()).max() < 20


def test_pour_lowers_moves_left_then_turns_90_degrees_about_the_approach():
    st = synthesize("pour", seed=1, noise="none")
    pos, q = st.ground_truth.position, st.ground_truth.quat_xyzw
    t = (st.frames.stamp_ns - st.frames.stamp_ns[0]) / 1e9
    z, y = pos[:, 2], pos[:, 1]
    assert z[0] > 0.4 and z[0] - z[-1] > 0.2 and y[-1] - y[0] > 0.15
    r = Rotation.from_quat(q)
    turn = np.degrees((r * r[0].inv()).magnitude())
    assert abs(turn[-1] - 90) < 8
    # the turn comes after the moves: orientation still unchanged when the wrist stops moving left
    moved_left = t[np.argmax(y > y[-1] - 0.01)]
    assert turn[t < moved_left].max() < 8
    # the rotation axis is the approach axis a (3rd column of R)
    rotvec = (r[-1] * r[0].inv()).as_rotvec()
    a0 = r[0].as_matrix()[:, 2]
    assert abs(np.dot(rotvec / np.linalg.norm(rotvec), a0)) > 0.97


def test_duration_rescales_time():
    st = synthesize("pour", seed=0, noise="none", duration_s=30)
    span = (st.frames.stamp_ns[-1] - st.frames.stamp_ns[0]) / 1e9
    assert abs(span - 30) < 1 / 30 and len(st.frames) == 901
    peak = np.linalg.norm(np.diff(st.ground_truth.position, axis=0), axis=1).max() * 30
    assert peak < 0.1  # 2.5 times slower than the default


def test_kinect_jitter_per_joint(long_kinect):
    st, truth = long_kinect
    res = st.frames.positions.astype(np.float64) - truth
    tracked = st.frames.tracking_state == TRACKED
    expected = {
        "WristRight": (0.008, 0.012),
        "HandRight": (0.015, 0.02),
        "ThumbRight": (0.02, 0.03),
        "SpineBase": (0.003, 0.007),
    }
    for name, (lo, hi) in expected.items():
        r = res[tracked[:, J[name]], J[name]]
        robust_std = 1.4826 * np.median(np.abs(r - np.median(r, axis=0)), axis=0)
        assert np.all((lo < robust_std) & (robust_std < hi)), (name, robust_std)


def test_kinect_spikes_on_wrist_robot_x(long_kinect):
    st, truth = long_kinect
    p = st.frames.positions.astype(np.float64)
    err = _robot(p[:, J["WristRight"]], p[:, J["SpineBase"]]) - _robot(
        truth[:, J["WristRight"]], truth[:, J["SpineBase"]]
    )
    spikes = np.flatnonzero(np.abs(err[:, 0]) > 0.04)
    assert len(spikes) >= 10  # ~0.3 a second over 2 minutes
    # the generator's own account of them (spikes under 4 cm can hide in the jitter)
    assert 0.7 * len(st.generator["events"]["spikes_s"]) <= len(spikes) <= len(st.generator["events"]["spikes_s"]) + 2
    assert np.abs(err[spikes, 0]).max() < 0.15
    # single frames: the neighbours of a spike are ordinary
    isolated = [i for i in spikes if 0 < i < len(p) - 1 and abs(err[i - 1, 0]) < 0.04 and abs(err[i + 1, 0]) < 0.04]
    assert len(isolated) >= 0.8 * len(spikes)
    # and only x: y and z stay at jitter size on those frames
    assert np.median(np.abs(err[spikes, 1:])) < 0.02


def test_kinect_thumb_collapses_and_bad_hand_bursts(long_kinect):
    st, _ = long_kinect
    state = st.frames.tracking_state
    cos = _cos_wt_wh(st.frames.positions)
    tracked = (state[:, ARM_BAD] == TRACKED).all(axis=1)
    assert np.sum(tracked & (cos > 0.95)) > 20  # Tracked thumbs that break the cosine rule
    assert np.sum(tracked & (cos > 0.95)) < 0.3 * len(cos)
    # bursts: Inferred and NotTracked only on hand, hand tip and thumb
    others = np.setdiff1d(np.arange(len(KINECT_V2_JOINTS)), ARM_BAD)
    assert np.all(state[:, others] == TRACKED)
    bad = state[:, J["HandRight"]] != TRACKED
    assert np.any(state[:, ARM_BAD] == INFERRED) and np.any(state[:, ARM_BAD] == NOT_TRACKED)
    edges = np.diff(np.concatenate([[0], bad.astype(int), [0]]))
    runs_s = (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) / 30
    assert runs_s.max() <= 8.5 and len(runs_s) >= 1
    assert st.generator["events"]["bursts_s"]
    # NotTracked hand/thumb collapse onto the wrist (zero length, so the cosine rule drops them)
    nt = state[:, J["ThumbRight"]] == NOT_TRACKED
    p = st.frames.positions
    np.testing.assert_array_equal(p[nt, J["ThumbRight"]], p[nt, J["WristRight"]])


def test_kinect_stamp_jitter_and_dropped_frames(long_kinect):
    st, _ = long_kinect
    t = (st.frames.stamp_ns - st.frames.stamp_ns[0]) / 1e9
    k = np.round(t * 30)
    jitter = t - k / 30
    assert 0.0005 < jitter.std() < 0.0015 and np.abs(jitter).max() <= 0.003 + 1e-7  # + one tick
    assert np.all(np.diff(st.frames.stamp_ns) > 0) and np.all(np.diff(st.log_time_ns) > 0)
    assert np.all(st.frames.stamp_ns % 100 == 0)  # Kinect RelativeTime: 100 ns ticks
    nominal = int(k[-1]) + 1
    dropped = 1 - len(t) / nominal
    assert 0.015 < dropped < 0.08
    assert dropped * nominal == pytest.approx(st.generator["events"]["dropped_frames"], abs=1)


def test_written_take_reads_back_the_same_arrays(tmp_path):
    st = synthesize("pour", seed=9)
    path = write_synthetic(tmp_path / "pour.mcap", "pour", seed=9)
    take = read_take(path)
    np.testing.assert_array_equal(take.skeleton.positions, st.frames.positions)
    np.testing.assert_array_equal(take.skeleton.tracking_state, st.frames.tracking_state)
    np.testing.assert_array_equal(take.log_time_ns, st.log_time_ns)
    np.testing.assert_array_equal(take.ground_truth.position, st.ground_truth.position)
    assert take.generator == json.loads(json.dumps(st.generator, sort_keys=True))
    assert take.meta == st.meta and take.meta.source == "synthetic" and take.meta.label == "pour"


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown demonstration"):
        synthesize("juggle")
    with pytest.raises(ValueError, match="noise"):
        synthesize("pour", noise="loud")
    with pytest.raises(ValueError, match="seed"):
        synthesize("pour", seed=-1)
    with pytest.raises(ValueError, match="duration"):
        synthesize("pour", duration_s=0)


@pytest.mark.slow
def test_synth_cli_writes_a_take(tmp_path):
    out = tmp_path / "pp.mcap"
    proc = run_cli("synth", "pick-place", "-o", out, "--seed", "3", "--duration", "12", check=True)
    assert str(out) in proc.stdout and "frames" in proc.stdout
    take = read_take(out)
    assert take.generator["seed"] == 3 and take.generator["demo"] == "pick-place"
    assert abs(take.time_s[-1] - 12) < 0.05
    assert _sha(out) == _sha(write_synthetic(tmp_path / "again.mcap", "pick-place", seed=3, duration_s=12))
    before = _sha(out)
    again = run_cli("synth", "pour", "-o", out)
    assert again.returncode == 2 and "never overwritten" in again.stderr and _sha(out) == before
    bad = run_cli("synth", "juggle", "-o", tmp_path / "x.mcap")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.mcap").exists()
