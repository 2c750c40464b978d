"""Stage 1: camera frame -> robot frame (docs/method.md step 1, thesis eq. 3.6)."""

import dataclasses

import numpy as np
import pytest

from demoreel.pipeline.clean.frames import (
    CAMERA_TO_ROBOT,
    TakeError,
    arm_in_robot_frame,
    camera_to_robot,
    origin_of,
    robot_to_camera,
)
from demoreel.schemas.arrays import SkeletonFrames
from demoreel.schemas.layouts import KINECT_V2_JOINTS


def test_known_points_follow_eq_3_6():
    spine = np.array([0.1, -0.2, 2.0])
    # camera: 0.5 m nearer the sensor than SpineBase, 0.1 m to its right (camera -x), 0.5 m up
    p = np.array([[0.0, 0.3, 1.5], [0.1, -0.2, 2.0], [0.4, -0.2, 2.0]])
    got = camera_to_robot(p, spine)
    np.testing.assert_allclose(got, [[0.5, 0.1, 0.5], [0, 0, 0], [0, -0.3, 0]], atol=1e-15)
    np.testing.assert_allclose(robot_to_camera(got, spine), p, atol=1e-15)
    assert np.linalg.det(CAMERA_TO_ROBOT) == pytest.approx(1.0)


def _frames(n=5):
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(n, 25, 3)).astype(np.float32)
    return SkeletonFrames(
        np.arange(n, dtype=np.int64) * 33_333_333,
        np.zeros(n, np.uint64),
        pos,
        np.full((n, 25), 2, np.uint8),
        "kinect_v2",
        "cam",
    )


def test_arm_uses_each_frames_spine_base_or_the_median():
    fr = _frames()
    arm, stats = arm_in_robot_frame(fr, KINECT_V2_JOINTS, "frame")
    i = KINECT_V2_JOINTS.index
    want = camera_to_robot(fr.positions[:, i("ThumbRight")], fr.positions[:, i("SpineBase")])
    np.testing.assert_array_equal(arm.points_robot_m[:, 2], want)
    assert dataclasses.asdict(stats) == {
        "records": 5,
        "not_tracked": 0,
        "inferred": 0,
        "non_finite": 0,
        "other_body": 0,
    }
    med, _ = arm_in_robot_frame(fr, KINECT_V2_JOINTS, "median")
    centre = np.median(fr.positions[:, 0].astype(np.float64), axis=0)
    np.testing.assert_allclose(med.points_robot_m[:, 0], camera_to_robot(fr.positions[:, i("WristRight")], centre))
    np.testing.assert_allclose(origin_of(fr.positions[:, 0], "median")[3], centre)


def test_min_state_counts_the_least_tracked_joint():
    fr = _frames()
    fr.tracking_state[1, KINECT_V2_JOINTS.index("ThumbRight")] = 1
    fr.tracking_state[2, KINECT_V2_JOINTS.index("SpineBase")] = 0
    fr.tracking_state[3, KINECT_V2_JOINTS.index("Head")] = 0  # a joint the arm does not use
    arm, stats = arm_in_robot_frame(fr, KINECT_V2_JOINTS)
    assert arm.min_state.tolist() == [2, 1, 0, 2, 2]
    assert (stats.not_tracked, stats.inferred) == (1, 1)


def test_missing_required_joint_is_a_take_error():
    fr = _frames()
    names = tuple("Nope" if j == "ThumbRight" else j for j in KINECT_V2_JOINTS)
    with pytest.raises(TakeError, match="ThumbRight"):
        arm_in_robot_frame(fr, names)
