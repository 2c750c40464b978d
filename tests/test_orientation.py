"""Stage 5: R = [n o a] and its quaternion, sign-correct and hemisphere-continuous."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoreel.pipeline.orientation import hand_frame, hemisphere_continuous, matrix_to_quat_xyzw, orientation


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
