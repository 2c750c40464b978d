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


def _trajectory(names, lengths, points=5, seed=0):
    """A JointTrajectory by rosbags; ``lengths(i)`` gives point i's (positions, velocities,
    accelerations, effort) lengths."""
    rng = np.random.default_rng(seed)
    point, duration = codec.msg_class("trajectory_msgs/msg/JointTrajectoryPoint"), "builtin_interfaces/msg/Duration"
    pts = [
        point(
            *(rng.normal(size=n) for n in lengths(i)),
            time_from_start=codec.msg_class(duration)(sec=i // 3, nanosec=(333_333_333 * i) % 1_000_000_000),
        )
        for i in range(points)
    ]
    msg = codec.msg_class(registry.JOINT_TRAJECTORY)(
        header=codec.header_msg(12_345_678_901, "base"), joint_names=list(names), points=pts
    )
    return codec.encode(registry.JOINT_TRAJECTORY, msg)


def _path(frame_id, pose_frame_ids, seed=0):
    rng = np.random.default_rng(seed)
    cls = {n: codec.msg_class(f"geometry_msgs/msg/{n}") for n in ("Pose", "PoseStamped", "Point", "Quaternion")}
    poses = [
        cls["PoseStamped"](
            header=codec.header_msg(1_000_000_007 * i, fid),
            pose=cls["Pose"](
                position=cls["Point"](*rng.normal(size=3)), orientation=cls["Quaternion"](*rng.normal(size=4))
            ),
        )
        for i, fid in enumerate(pose_frame_ids)
    ]
    msg = codec.msg_class(registry.PATH)(header=codec.header_msg(5, frame_id), poses=poses)
    return codec.encode(registry.PATH, msg)


@pytest.mark.parametrize("names", [("a",), ("s0", "s1", "e0"), tuple(f"right_joint_{i}" for i in range(7)), ()])
@pytest.mark.parametrize("counts", [(1, 1, 0, 0), (1, 0, 0, 0), (1, 1, 1, 0), (1, 0, 1, 1), (1, 1, 0, 3)])
def test_trajectories_decode_in_bulk_as_rosbags_does(names, counts):
    """Every alignment the CDR padding can take (names' lengths, empty and odd arrays)."""
    j = len(names)
    sizes = lambda i: tuple(j if c == 1 else c for c in counts[:2]) + counts[2:]
    data = _trajectory(names, sizes)
    msg = codec.decode(registry.JOINT_TRAJECTORY, data)
    stamp, frame_id, got_names, t, q, v = codec.decode_joint_trajectory_arrays(data)
    assert (stamp, frame_id, got_names) == (12_345_678_901, "base", names)
    assert t.tolist() == [p.time_from_start.sec + p.time_from_start.nanosec / 1e9 for p in msg.points]
    np.testing.assert_array_equal(q, np.array([p.positions for p in msg.points]).reshape(5, j))
    if counts[1] and j:
        np.testing.assert_array_equal(v, np.array([p.velocities for p in msg.points]).reshape(5, j))
    else:
        assert v is None
    assert codec.decode_joint_trajectory_arrays(_trajectory(names, sizes, points=0))[3].shape == (0,)


def test_a_trajectory_whose_points_differ_is_left_to_rosbags():
    names = ("a", "b")
    ragged = _trajectory(names, lambda i: (2, 2 if i != 3 else 0, 0, 0))  # point 3 has no velocities
    assert codec.decode_joint_trajectory_arrays(ragged) is None
    assert codec.decode_joint_trajectory_arrays(_trajectory(names, lambda i: (3, 0, 0, 0))) is None  # 3 per 2 joints
    whole = _trajectory(names, lambda i: (2, 2, 0, 0))
    assert codec.decode_joint_trajectory_arrays(whole[:-4]) is None  # truncated
    assert codec.decode_joint_trajectory_arrays(whole + b"\0" * 8) is None  # bytes after it


@pytest.mark.parametrize("frame_id", ["", "b", "base", "odom_frame"])
@pytest.mark.parametrize("pose_frame", ["", "map", "base_link"])
def test_paths_decode_in_bulk_as_rosbags_does(frame_id, pose_frame):
    data = _path(frame_id, [pose_frame] * 6)
    msg = codec.decode(registry.PATH, data)
    stamp, fid, stamps, pose = codec.decode_path_arrays(data)
    assert (stamp, fid) == (5, frame_id) and stamps.tolist() == [1_000_000_007 * i for i in range(6)]
    want = [
        [*(getattr(p.pose.position, a) for a in "xyz"), *(getattr(p.pose.orientation, a) for a in "xyzw")]
        for p in msg.poses
    ]
    np.testing.assert_array_equal(pose, np.array(want))
    assert codec.decode_path_arrays(_path(frame_id, []))[2].shape == (0,)


def test_a_path_whose_poses_differ_is_left_to_rosbags():
    assert codec.decode_path_arrays(_path("base", ["a", "a", "bb", "a"])) is None
    assert codec.decode_path_arrays(_path("base", ["a"] * 3)[:-8]) is None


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


@pytest.mark.parametrize("tip", ["", "a", "right_hand", "right_gripper"])
def test_ik_statuses_decode_in_bulk_as_rosbags_does(tip):
    """Every alignment the three strings give (the tip's length, reasons and joints of several lengths)."""
    from demoreel.pipeline.contents import IkStatus
    from demoreel.pipeline.derived.codec import _ik_status_in_bulk, decode_ik_status, encode_ik_status

    rng = np.random.default_rng(3)
    n = 40
    reasons = ("ok", "unreachable", "joint_limits", "not_converged", "")
    joints = ("", "right_s0", "right_w1", "x", "joint_with_a_long_name")
    st = IkStatus(
        stamp_ns=np.arange(n, dtype=np.int64) * 500_000_007 + 3,
        index=np.arange(n, dtype=np.int64) * 2,
        success=rng.random(n) < 0.7,
        position_residual_m=rng.random(n) * 1e-3,
        orientation_residual_deg=rng.random(n),
        reason=tuple(rng.choice(reasons, n)),
        tip=tip,
        within_velocity_limits=rng.random(n) < 0.5,
        max_speed_ratio=rng.random(n) * 2,
        fastest_joint=tuple(rng.choice(joints, n)),
    )
    payloads = encode_ik_status(st)
    bulk = _ik_status_in_bulk(payloads)
    assert bulk is not None
    msgs = [codec.decode(registry.IK_STATUS, p) for p in payloads]
    assert bulk.tip == tip and bulk.reason == tuple(m.reason for m in msgs) == st.reason
    assert bulk.fastest_joint == tuple(m.fastest_joint for m in msgs) == st.fastest_joint
    for name in ("index", "success", "position_residual_m", "orientation_residual_deg"):
        np.testing.assert_array_equal(getattr(bulk, name), [getattr(m, name) for m in msgs])
    for name in ("within_velocity_limits", "max_speed_ratio"):
        np.testing.assert_array_equal(getattr(bulk, name), [getattr(m, name) for m in msgs])
    np.testing.assert_array_equal(bulk.stamp_ns, st.stamp_ns)
    # a truncated or padded message is not one of these layouts: rosbags decodes (and refuses) it
    assert _ik_status_in_bulk([*payloads[:-1], payloads[-1][:-3]]) is None
    assert _ik_status_in_bulk([*payloads[:-1], payloads[-1] + b"\0" * 8]) is None
    assert decode_ik_status([]).tip == ""


def test_a_definition_differing_only_in_comments_is_the_same_definition():
    """A file written by a demoreel whose .msg files had other comments decodes alike: only the
    declarations decide how its messages decode."""
    text = registry.definition(registry.WINDOW_STATS)
    recommented = "\n".join(
        f"  {line.split('#')[0].strip()}   # another comment" if line.split("#")[0].strip() else "# other words"
        for line in text.splitlines()
    )
    assert recommented != text and registry.same_definition(recommented, registry.WINDOW_STATS)
    fewer = "\n".join(x for x in text.splitlines() if not x.startswith("float64 orientation_spread_deg"))
    assert not registry.same_definition(fewer, registry.WINDOW_STATS)
    retyped = text.replace("float64 orientation_spread_deg", "float32 orientation_spread_deg")
    assert retyped != text and not registry.same_definition(retyped, registry.WINDOW_STATS)
