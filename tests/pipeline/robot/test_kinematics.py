"""Float64 forward kinematics of Baxter's right arm against URDF numbers, by hand and by Rodrigues."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoreel.pipeline.robot import baxter, kinematics, rotations

SQRT_HALF = np.sqrt(0.5)


def test_chain_has_the_seven_right_arm_joints_and_urdf_limits():
    chain = kinematics.baxter_right_arm("right_gripper")
    assert chain.joint_names == baxter.RIGHT_ARM_JOINTS
    np.testing.assert_allclose(chain.limits_rad, baxter.RIGHT_ARM_LIMITS_RAD, atol=1e-5)
    assert chain.limits_rad[3].tolist() == [-0.05, 2.618]  # e1, read from the URDF text


def test_velocity_limits_come_from_the_urdf():
    chain = kinematics.baxter_right_arm("right_wrist")
    # 1.5 rad/s for s0-e1, 4.0 rad/s for w0-w2, as the URDF's <limit velocity> says
    assert chain.velocity_limits_rad_s.tolist() == [1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0]
    assert not hasattr(baxter, "RIGHT_ARM_VELOCITY_LIMITS_RAD_S")  # read, not hard-coded
    urdf = """<robot name="r">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" velocity="2.5" effort="1"/></joint>
      <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint>
    </robot>"""
    two = kinematics.parse_chain(urdf, "a", "c")
    assert two.velocity_limits_rad_s.tolist() == [2.5, np.inf]


def test_zero_pose_by_hand_from_the_urdf_origins():
    # At q = 0 the arm points straight out along the mount's -45 deg yaw. s0's axis sits at
    # torso->arm mount (0.024645, -0.219645, 0.118588) + Rz(-45 deg) (0.055695, 0, 0.011038);
    # along the arm: s1 0.069, e0 0.102, e1 0.26242, w0 0.10359, w1 0.2707, w2 0.115975,
    # hand 0.11355, gripper 0.025 + 0.1327; up: s1 0.27035; down: e1 0.069 and w1 0.01.
    along = 0.069 + 0.102 + 0.26242 + 0.10359 + 0.2707 + 0.115975 + 0.11355 + 0.025 + 0.1327
    c, s = np.cos(0.7854), np.sin(0.7854)  # the URDF's yaw is -0.7854, not exactly -pi/4
    s0 = np.array([0.024645 + 0.055695 * c, -0.219645 - 0.055695 * s, 0.118588 + 0.011038])
    expected = s0 + np.array([along * c, -along * s, 0.27035 - 0.069 - 0.01])
    p, R = kinematics.forward_kinematics(kinematics.baxter_right_arm("right_gripper"), np.zeros(7))
    np.testing.assert_allclose(p[0], expected, atol=1e-9)
    np.testing.assert_allclose(R[0][:, 2], [c, -s, 0.0], atol=1e-10)  # tool z along the arm
    np.testing.assert_allclose(R[0][:, 0], [0.0, 0.0, -1.0], atol=1e-9)


def test_neutral_pose_matches_known_values():
    # the tip positions pytorch-kinematics 0.10 gave for this URDF (float32 origins: to 1e-6),
    # when the IK still used it; tests/replay/rerun checks random poses against Rerun's parser
    for tip, expected in (
        ("right_gripper", [0.646258, -0.841260, 0.062618]),
        ("right_hand_link", [0.633928, -0.828931, 0.219351]),
        ("right_wrist", [0.625050, -0.820053, 0.332205]),
    ):
        p, R = kinematics.forward_kinematics(kinematics.baxter_right_arm(tip), baxter.NEUTRAL_RAD)
        np.testing.assert_allclose(p[0], expected, atol=1e-6)
        np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-14)


def test_a_row_does_not_depend_on_the_rows_beside_it():
    chain = kinematics.baxter_right_arm()
    q = np.random.default_rng(2).uniform(chain.limits_rad[:, 0], chain.limits_rad[:, 1], (500, 7))
    p, R = kinematics.forward_kinematics(chain, q)
    p1, R1 = kinematics.forward_kinematics(chain, q[123])
    assert np.array_equal(p1[0], p[123]) and np.array_equal(R1[0], R[123])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_few_and_many_rows_walk_to_the_same_bits(dtype):
    # few rows (the IK's steps) and many (a plan's FK) take two routes through the joints:
    # every output, the frames too, must be the same bits for a row either way
    walk = kinematics.ChainWalk(kinematics.baxter_right_arm(), dtype)
    q = np.random.default_rng(5).uniform(-3, 3, (7, kinematics._FEW_ROWS + 44)).astype(dtype)
    many = walk(q, frames=True)
    few = [walk(q[:, i : i + 5], frames=True) for i in range(0, q.shape[1], 5)]
    for k, whole in enumerate(many):
        assert whole is not None
        parts = [f[k] for f in few]
        assert all(part is not None for part in parts)
        assert np.array_equal(whole, np.concatenate(parts, axis=-1)), k


def test_hand_and_gripper_offsets_along_z():
    q = np.random.default_rng(1).uniform(-1, 1, (50, 7))
    pw, Rw = kinematics.forward_kinematics(kinematics.baxter_right_arm("right_wrist"), q)
    ph, Rh = kinematics.forward_kinematics(kinematics.baxter_right_arm("right_hand_link"), q)
    pg, Rg = kinematics.forward_kinematics(kinematics.baxter_right_arm("right_gripper"), q)
    np.testing.assert_allclose(ph, pw + 0.11355 * Rw[:, :, 2], atol=1e-12)
    np.testing.assert_allclose(pg, ph + 0.1577 * Rh[:, :, 2], atol=1e-12)
    np.testing.assert_allclose(Rg, Rw, atol=1e-12)


def test_pose_residuals_and_quaternions():
    R0 = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()[None]
    R1 = (Rotation.from_matrix(R0) * Rotation.from_rotvec([0, 0, np.radians(30)])).as_matrix()
    pos, ang = kinematics.pose_residuals(np.zeros((1, 3)), R1, np.array([[0.003, 0.004, 0.0]]), R0)
    assert pos[0] == pytest.approx(0.005) and ang[0] == pytest.approx(30.0)
    _, tiny = kinematics.pose_residuals(
        np.zeros((1, 3)),
        R0,
        np.zeros((1, 3)),
        (Rotation.from_matrix(R0) * Rotation.from_rotvec([1e-7, 0, 0])).as_matrix(),
    )
    assert tiny[0] == pytest.approx(np.degrees(1e-7), rel=1e-3)  # no arccos noise near zero
    quat = rotations.quat_xyzw_from_rotation(R1)
    assert quat[0, 3] >= 0
    np.testing.assert_allclose(rotations.rotation_from_quat_xyzw(quat), R1, atol=1e-12)


def test_within_limits_and_bad_chains():
    chain = kinematics.baxter_right_arm()
    q = np.tile(baxter.NEUTRAL_RAD, (3, 1))
    q[1, 3] = -0.06
    q[2, 0] = 1.70168 + 1e-3
    assert kinematics.within_limits(chain, q).tolist() == [True, False, False]
    with pytest.raises(ValueError, match="no link"):
        kinematics.parse_chain(baxter.urdf_text(), "base", "right_nose")
    with pytest.raises(ValueError, match="not below"):
        kinematics.parse_chain(baxter.urdf_text(), "right_wrist", "left_wrist")
    with pytest.raises(ValueError, match="tip must be"):
        kinematics.baxter_right_arm("left_gripper")


@pytest.mark.parametrize(
    ("joint", "message"),
    [
        ('<joint name="j1" type="fixed"><parent link="a"/></joint>', "joint 'j1' <child> has no link"),
        ('<joint name="j1" type="fixed"><parent/><child link="b"/></joint>', "joint 'j1' <parent> has no link"),
        ('<joint type="revolute"><parent link="a"/><child link="b"/></joint>', "moving joint has no name"),
    ],
)
def test_malformed_urdf_joints_are_value_errors(joint, message):
    urdf = f'<robot name="r"><link name="a"/><link name="b"/>{joint}</robot>'
    with pytest.raises(ValueError, match=message):
        kinematics.parse_chain(urdf, "a", "b")


def test_z_axis_shortcut_matches_rodrigues():
    # forward_kinematics turns z-axis joints by mixing two columns; Rodrigues' formula is the
    # general path. Both must compose the same chain.
    chain = kinematics.baxter_right_arm()
    q = np.random.default_rng(4).uniform(-3, 3, (20, 7))
    T = np.broadcast_to(chain.origins[0], (20, 4, 4)).copy()
    for i, axis in enumerate(chain.axes):
        T[:, :3, :3] = T[:, :3, :3] @ kinematics._axis_rotations(axis, q[:, i])
        T = T @ chain.origins[i + 1]
    p, R = kinematics.forward_kinematics(chain, q)
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-13)
    np.testing.assert_allclose(R, T[:, :3, :3], atol=1e-13)
