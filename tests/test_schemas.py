"""Message definitions, the registry's definition texts and the bulk codecs."""

import numpy as np
import pytest
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.stores import Stores, get_typestore

from demoreel.schemas import arrays, codec, registry
from demoreel.schemas.layouts import KINECT_V2_JOINTS


def _frames(n=7, j=25, seed=0):
    rng = np.random.default_rng(seed)
    return arrays.SkeletonFrames(
        stamp_ns=np.arange(n, dtype=np.int64) * 33_333_333 + 1_999_999_999,
        body_id=np.full(n, 72057594037927936 + 5, np.uint64),
        positions=rng.normal(size=(n, j, 3)).astype(np.float32),
        tracking_state=rng.integers(0, 3, (n, j)).astype(np.uint8),
        layout="kinect_v2",
        frame_id="kinect_v2_camera",
    )


def test_bulk_encode_matches_rosbags_serializer_byte_for_byte():
    frames = _frames()
    payloads = codec.encode_skeleton_frames(frames)
    for i, data in enumerate(payloads):
        msg = codec.decode(registry.SKELETON, data)
        assert codec.stamp_ns_of(msg.header.stamp) == frames.stamp_ns[i]
        assert msg.body_id == frames.body_id[i]
        np.testing.assert_array_equal(msg.positions.reshape(-1, 3), frames.positions[i])
        np.testing.assert_array_equal(msg.tracking_state, frames.tracking_state[i])
        assert codec.encode(registry.SKELETON, msg) == data


def test_bulk_decode_round_trip_and_rejects_mixed_layouts():
    frames = _frames()
    back = codec.decode_skeleton_frames(codec.encode_skeleton_frames(frames))
    np.testing.assert_array_equal(back.positions, frames.positions)
    np.testing.assert_array_equal(back.stamp_ns, frames.stamp_ns)
    np.testing.assert_array_equal(back.tracking_state, frames.tracking_state)
    assert (back.layout, back.frame_id) == ("kinect_v2", "kinect_v2_camera")
    mixed = codec.encode_skeleton_frames(frames)[:3] + codec.encode_skeleton_frames(_frames(j=6))
    with pytest.raises(ValueError, match="frame 3"):
        codec.decode_skeleton_frames(mixed)


def test_pose_series_round_trip():
    rng = np.random.default_rng(1)
    poses = arrays.PoseSeries(np.arange(4) * 500_000_000, rng.normal(size=(4, 3)), rng.normal(size=(4, 4)), "base")
    payloads = codec.encode_pose_series(poses)
    msg = codec.decode(registry.POSE_STAMPED, payloads[2])
    assert msg.header.frame_id == "base" and msg.pose.orientation.w == poses.quat_xyzw[2, 3]
    back = codec.decode_pose_series(payloads)
    np.testing.assert_array_equal(back.position, poses.position)


@pytest.mark.parametrize(
    "typename",
    [
        registry.SKELETON,
        registry.WINDOW_STATS,
        registry.HISTOGRAM_SET,
        registry.IK_STATUS,
        registry.JOINT_STATE,
        registry.POSE_STAMPED,
    ],
)
def test_definition_text_is_self_contained(typename):
    """A bare type store (no demoreel types, no standard ones) parses the stored text alone."""
    text = registry.definition(typename)
    types = get_types_from_msg(text, typename)
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    assert typename in store.types
    if typename.startswith("demoreel_msgs"):
        assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text


def test_kinect_layout_has_25_joints_in_sdk_order():
    assert len(KINECT_V2_JOINTS) == 25
    assert KINECT_V2_JOINTS[0] == "SpineBase" and KINECT_V2_JOINTS[24] == "ThumbRight"
    assert KINECT_V2_JOINTS.index("WristRight") == 10 and KINECT_V2_JOINTS.index("HandRight") == 11
