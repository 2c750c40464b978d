"""Rotations in numpy against scipy's Rotation: the same numbers, without importing scipy."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoreel.pipeline.robot import rotations


def _quats(n=2000, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q[:10, :3] *= 1e-9  # near the identity
    q[10:20, 3] *= 1e-9  # near half turns
    q[20:30] *= 1e6  # not normalised
    return q


def test_quaternions_and_matrices_as_scipy():
    q = _quats()
    R = Rotation.from_quat(q).as_matrix()
    np.testing.assert_allclose(rotations.rotation_from_quat_xyzw(q), R, atol=1e-15)
    # Shepperd's branch choice: the same quaternion, sign included, as from_matrix
    np.testing.assert_allclose(
        rotations.quat_xyzw_from_rotation(R, canonical=False), Rotation.from_matrix(R).as_quat(), atol=1e-15
    )
    canonical = rotations.quat_xyzw_from_rotation(R)
    assert (canonical[:, 3] >= 0).all()
    np.testing.assert_allclose(canonical, Rotation.from_matrix(R).as_quat(canonical=True), atol=1e-15)
    assert rotations.rotation_from_quat_xyzw(q[0]).shape == (3, 3)


def test_rotation_vectors_as_scipy():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(2000, 3)) * rng.uniform(0, np.pi, (2000, 1))
    v[:20] *= 1e-8  # the series near 0
    np.testing.assert_allclose(rotations.rotation_from_rotvec(v), Rotation.from_rotvec(v).as_matrix(), atol=1e-14)
    R = Rotation.from_quat(_quats(seed=2)).as_matrix()
    np.testing.assert_allclose(rotations.rotvec_from_rotation(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-13)


def test_roll_pitch_yaw_is_fixed_axis_xyz():
    rpy = np.random.default_rng(3).uniform(-np.pi, np.pi, (2000, 3))
    np.testing.assert_allclose(
        rotations.rotation_from_rpy(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-14
    )


def test_products_inverses_and_angles_as_scipy():
    a, b = Rotation.from_quat(_quats(seed=4)), Rotation.from_quat(_quats(seed=5))
    product = rotations.quat_multiply(a.as_quat(), b.as_quat())
    np.testing.assert_allclose(product, (a * b).as_quat(), atol=1e-14)
    inverse = rotations.quat_inverse(a.as_quat())
    np.testing.assert_allclose(rotations.quat_angle_rad(rotations.quat_multiply(a.as_quat(), inverse)), 0, atol=1e-7)
    np.testing.assert_allclose(rotations.quat_angle_rad(a.as_quat()), a.magnitude(), atol=1e-14)
    assert rotations.rotation_angle_deg(a.as_matrix(), b.as_matrix()) == pytest.approx(
        np.degrees((a.inv() * b).magnitude()), abs=1e-9
    )
