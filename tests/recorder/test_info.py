"""``demoreel info``: channels, rates, duration, tracking, gaps; derived files; bad input; light imports."""

import dataclasses
import hashlib
import json

import numpy as np
import pytest
from helpers.cli import run_cli

from demoreel.recorder.info import format_info, take_info
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas import arrays, codec, registry
from demoreel.schemas.layouts import KINECT_V2_JOINTS, TRACKED
from demoreel.schemas.take import write_take
from demoreel.schemas.writer import McapWriter


@pytest.fixture(scope="module")
def gap_take(tmp_path_factory):
    """A noisy pour take with frames 150-170 cut out: one 0.7 s gap after frame 149."""
    st = synthesize("pour", seed=4, noise="kinect")
    keep = np.ones(len(st.frames), bool)
    keep[150:171] = False
    f = st.frames
    frames = dataclasses.replace(
        f,
        stamp_ns=f.stamp_ns[keep],
        body_id=f.body_id[keep],
        positions=f.positions[keep],
        tracking_state=f.tracking_state[keep],
    )
    gt = dataclasses.replace(
        st.ground_truth,
        stamp_ns=st.ground_truth.stamp_ns[keep],
        position=st.ground_truth.position[keep],
        quat_xyzw=st.ground_truth.quat_xyzw[keep],
    )
    path = tmp_path_factory.mktemp("info") / "gap.mcap"
    write_take(
        path, frames, st.joint_names, st.meta, log_time_ns=st.log_time_ns[keep], ground_truth=gt, generator=st.generator
    )
    return path, frames, f


def _natural_gaps(stamp_ns):
    return int(np.sum(np.diff(stamp_ns) > 0.2e9))


def test_info_summary_of_a_take(gap_take):
    path, frames, full = gap_take
    info = take_info(path)
    assert info["kind"] == "take" and info["frames"] == len(frames) and info["layout"] == "kinect_v2"
    assert info["duration_s"] == pytest.approx((frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9, abs=1e-6)
    ch = {c["topic"]: c for c in info["channels"]}
    assert ch["/skeleton"]["messages"] == ch["/ground_truth/pose"]["messages"] == len(frames)
    assert ch["/skeleton"]["type"] == registry.SKELETON
    assert 27 < ch["/skeleton"]["rate_hz"] < 30.5  # 30 Hz less the dropped frames and the cut
    hand = KINECT_V2_JOINTS.index("HandRight")
    assert info["tracking"]["HandRight"]["tracked"] == pytest.approx(
        np.mean(frames.tracking_state[:, hand] == TRACKED), abs=1e-6
    )
    assert info["tracking"]["WristRight"]["tracked"] == 1.0
    assert set(info["tracking"]) == {
        "ShoulderRight",
        "ElbowRight",
        "WristRight",
        "HandRight",
        "HandTipRight",
        "ThumbRight",
    }
    assert sum(info["tracking"]["ThumbRight"].values()) == pytest.approx(1.0)
    assert info["metadata"]["take"]["label"] == "pour"
    assert info["metadata"]["generator"]["params"]["seed"] == 4
    assert len(info["metadata"]["layout.kinect_v2"]["joints"]) == 25
    # the cut is reported with its times; the generator's own dropouts may add others
    cut = [
        g for g in info["gaps"] if g["after_frame"] == 149 - int(np.sum(~np.isin(full.stamp_ns[:150], frames.stamp_ns)))
    ]
    t0 = frames.stamp_ns[0]
    assert len(info["gaps"]) == _natural_gaps(frames.stamp_ns) >= 1
    g = max(info["gaps"], key=lambda g: g["length_s"])
    assert g["from_s"] == pytest.approx((full.stamp_ns[149] - t0) / 1e9, abs=1e-6)
    assert g["to_s"] == pytest.approx((full.stamp_ns[171] - t0) / 1e9, abs=1e-6)
    assert g["length_s"] == pytest.approx(0.733, abs=0.01)
    assert cut == [g]
    assert any("gap" in w for w in info["warnings"])


def test_info_cli_text_and_json(gap_take):
    path, frames, _ = gap_take
    text = run_cli("info", path, check=True).stdout
    assert f"{len(frames)} frames" in text and "layout kinect_v2" in text
    assert "/skeleton" in text and "/ground_truth/pose" in text and "Hz" in text
    assert "HandRight" in text and "ThumbRight" in text
    assert "warning:" in text and "gap(s) longer than 0.2 s" in text
    g = max(take_info(path)["gaps"], key=lambda g: g["length_s"])
    assert f"gap {g['from_s']:.3f} s -> {g['to_s']:.3f} s" in text
    data = json.loads(run_cli("info", path, "--json", check=True).stdout)
    assert data == json.loads(json.dumps(take_info(path)))
    # a wider threshold silences the warning
    quiet = run_cli("info", path, "--gap", "1.0", check=True).stdout
    assert "warning" not in quiet and "gaps > 1 s: none" in quiet


def test_info_of_a_clean_take_says_no_gaps(tmp_path):
    st = synthesize("pick-place", seed=1, noise="none")
    path = write_take(tmp_path / "clean.mcap", st.frames, st.joint_names, st.meta)
    info = take_info(path)
    assert info["gaps"] == [] and info["warnings"] == [] and not info["ground_truth"]
    assert all(f["tracked"] == 1.0 for f in info["tracking"].values())
    assert "gaps > 0.2 s: none" in format_info(info)


def test_info_of_a_derived_file_lists_channels_and_metadata(tmp_path):
    path = tmp_path / "take.derived.mcap"
    poses = arrays.PoseSeries(
        np.arange(5, dtype=np.int64) * 500_000_000 + 250_000_000,
        np.zeros((5, 3)),
        np.tile([0.0, 0.0, 0.0, 1.0], (5, 1)),
        "base",
    )
    with McapWriter(path) as w:
        w.add_metadata("provenance", {"config": json.dumps({"clean": {"window_s": 0.5}}), "config_sha256": "ab" * 32})
        w.add_channel("/clean/pose", registry.POSE_STAMPED)
        w.write_many("/clean/pose", codec.encode_pose_series(poses), poses.stamp_ns)
    info = take_info(path)
    assert info["kind"] == "derived"
    assert info["channels"] == [
        {
            "topic": "/clean/pose",
            "type": registry.POSE_STAMPED,
            "messages": 5,
            "rate_hz": 2.0,
            "first_log_time_ns": 250_000_000,
            "last_log_time_ns": 2_250_000_000,
        }
    ]
    assert info["metadata"]["provenance"]["config"] == {"clean": {"window_s": 0.5}}
    assert "tracking" not in info and "frames" not in info
    text = run_cli("info", path, check=True).stdout
    assert "derived" in text and "/clean/pose" in text and "provenance" in text and "tracking" not in text


@pytest.mark.parametrize(
    "content, where",
    [(b"", "byte 0: empty file"), (b"hello, not mcap", "byte 0: not an MCAP"), (None, "truncated or corrupt")],
)
def test_info_bad_input_is_one_line_exit_2(content, where, tmp_path, gap_take):
    path = tmp_path / "bad.mcap"
    path.write_bytes(gap_take[0].read_bytes()[:4000] if content is None else content)
    proc = run_cli("info", path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(f"demoreel: {path}:")
    assert where in proc.stderr and "Traceback" not in proc.stderr
    missing = run_cli("info", tmp_path / "nope.mcap")
    assert missing.returncode == 2 and "no such file" in missing.stderr


def test_info_imports_neither_torch_nor_rerun(gap_take):
    proc = run_cli("info", gap_take[0], env={"PYTHONPROFILEIMPORTTIME": "1", "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    imported = {line.split("|")[-1].strip().split(".")[0] for line in proc.stderr.splitlines() if "|" in line}
    assert "numpy" in imported and "mcap" in imported  # the import log is real
    assert not imported & {"torch", "rerun", "pytorch_kinematics", "matplotlib", "dask"}


@pytest.mark.slow
def test_info_of_a_derived_file_made_by_process(tmp_path):
    take = tmp_path / "pick-place.mcap"
    run_cli("synth", "pick-place", "-o", take, "--seed", "1", "--duration", "6", check=True)
    run_cli("process", take, "-o", tmp_path / "out", "--preset", "pick-place", check=True)
    derived = tmp_path / "out" / "pick-place.derived.mcap"
    data = json.loads(run_cli("info", derived, "--json", check=True).stdout)
    assert data["kind"] == "derived" and "tracking" not in data
    topics = {c["topic"]: c for c in data["channels"]}
    assert {"/clean/windows", "/clean/pose"} <= set(topics)
    assert topics["/clean/windows"]["rate_hz"] == pytest.approx(2.0, abs=0.01)  # one per 0.5 s window
    assert data["metadata"]["provenance"]["input_sha256"] == hashlib.sha256(take.read_bytes()).hexdigest()
