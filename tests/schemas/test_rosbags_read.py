"""An independent reader: rosbags' AnyReader decodes every channel of every kind of take with
only the definitions stored in the file (no default type store), and gets our values."""

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from demoreel.recorder.synthetic import synthesize, write_synthetic
from demoreel.schemas import registry
from demoreel.schemas.take import GROUND_TRUTH_TOPIC, SKELETON_TOPIC, TakeMeta, read_take, write_take


def _read_all(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:
        assert reader.default_typestore is None
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, log_time, raw in reader.messages():
            out.setdefault(conn.topic, []).append((log_time, reader.deserialize(raw, conn.msgtype)))
    return {"_types": types, **out}


def _plain_take(tmp_path: Path) -> Path:
    """A take as the importers and the live recorder write it: no ground truth, no generator."""
    st = synthesize("pick-place", seed=11, noise="kinect", duration_s=4)
    return write_take(
        tmp_path / "plain.mcap",
        st.frames,
        st.joint_names,
        TakeMeta(subject="s1", label="pick-place", source="kinect-csv"),
    )


@pytest.mark.parametrize("kind", ["synthetic-kinect", "synthetic-none", "pour-kinect", "plain"])
def test_rosbags_reads_every_channel_with_the_files_own_definitions(kind, tmp_path):
    if kind == "plain":
        path = _plain_take(tmp_path)
    else:
        demo = "pour" if kind.startswith("pour") else "pick-place"
        path = write_synthetic(tmp_path / f"{kind}.mcap", demo, seed=5, noise=kind.split("-")[-1], duration_s=6)
    take = read_take(path)
    got = _read_all(path)
    types = got.pop("_types")
    expected_topics = {SKELETON_TOPIC} | ({GROUND_TRUTH_TOPIC} if take.ground_truth is not None else set())
    assert set(types) == expected_topics == set(got)
    assert types[SKELETON_TOPIC] == registry.SKELETON

    frames = got[SKELETON_TOPIC]
    assert len(frames) == len(take.skeleton)
    np.testing.assert_array_equal([t for t, _ in frames], take.log_time_ns)
    msgs = [m for _, m in frames]
    np.testing.assert_array_equal(
        [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs], take.skeleton.stamp_ns
    )
    np.testing.assert_array_equal(np.stack([m.positions for m in msgs]).reshape(-1, 25, 3), take.skeleton.positions)
    np.testing.assert_array_equal(np.stack([m.tracking_state for m in msgs]), take.skeleton.tracking_state)
    assert {m.layout for m in msgs} == {"kinect_v2"} and {m.header.frame_id for m in msgs} == {"kinect_v2_camera"}
    assert {int(m.body_id) for m in msgs} == {int(take.skeleton.body_id[0])}

    if take.ground_truth is not None:
        assert types[GROUND_TRUTH_TOPIC] == registry.POSE_STAMPED
        poses = [m for _, m in got[GROUND_TRUTH_TOPIC]]
        gt = take.ground_truth
        assert len(poses) == len(gt) and {p.header.frame_id for p in poses} == {"base"}
        np.testing.assert_array_equal(
            [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in poses], gt.position
        )
        np.testing.assert_array_equal(
            [[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w] for p in poses],
            gt.quat_xyzw,
        )
        np.testing.assert_array_equal([p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in poses], gt.stamp_ns)
