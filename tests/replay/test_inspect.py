"""``demoreel inspect``: one frame's joints, filter verdict, window, pose and IK, without torch or rerun."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers.derived import make_derived, make_take


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    return make_take(tmp_path_factory.mktemp("inspect"))


@pytest.fixture(scope="module")
def view(take):
    from demoreel.replay.take_view import load_view

    return load_view(take)


def hand_cosine(positions_cam: np.ndarray, names: tuple[str, ...], i: int) -> float:
    w, h, t = (positions_cam[i, names.index(n)].astype(np.float64) for n in ("WristRight", "HandRight", "ThumbRight"))
    wh, wt = h - w, t - w
    return float(wh @ wt / np.linalg.norm(wh) / np.linalg.norm(wt))


def test_report_numbers_match_the_take_and_derived_file(view):
    from demoreel.replay.frame import frame_report

    take, d = view.take, view.derived
    r = frame_report(view, 3.3)
    i = r["frame"]["index"]
    assert view.time_s[i] <= 3.3 < view.time_s[i + 1]
    sb = take.joint_index("SpineBase")
    joints = {j["name"]: j for j in r["frame"]["joints"]}
    assert len(joints) == 25
    np.testing.assert_allclose(joints["SpineBase"]["robot_m"], [0, 0, 0], atol=1e-12)
    # eq. 3.6 by hand: x = t_z - z, y = t_x - x, z = y - t_y
    p, t = (
        take.skeleton.positions[i, take.joint_index("HandRight")].astype(float),
        take.skeleton.positions[i, sb].astype(float),
    )
    np.testing.assert_allclose(joints["HandRight"]["robot_m"], [t[2] - p[2], t[0] - p[0], p[1] - t[1]], atol=1e-6)
    assert r["filter"]["cosine"] == pytest.approx(hand_cosine(take.skeleton.positions, take.joint_names, i), abs=1e-6)
    k = int((take.skeleton.stamp_ns[i] - take.skeleton.stamp_ns[0]) // 500_000_000)
    assert r["window"]["index"] == k == 6
    assert r["window"]["records_in"] == d.windows.records_in[k]
    assert r["window"]["start_s"] == pytest.approx(3.0) and r["window"]["end_s"] == pytest.approx(3.5)
    np.testing.assert_allclose(r["window"]["std_m"]["thumb"], d.windows.std_m[k, 2])
    np.testing.assert_allclose(r["pose"]["position_m"], d.pose.position[k])
    assert r["pose"]["time_s"] == pytest.approx(3.25)
    np.testing.assert_allclose(list(r["ik"]["joints_rad"].values()), d.ik_joint_states.position[k])
    assert r["ik"]["position_residual_m"] == pytest.approx(d.ik_status.position_residual_m[k])
    assert r["ground_truth"]["frame_id"] == "base"


def test_verdict_and_reason_for_kept_and_discarded_records(view):
    from demoreel.pipeline.clean.windows import COSINE, KEPT
    from demoreel.replay.frame import format_report, frame_report

    kept = int(np.flatnonzero(view.verdict == KEPT)[0])
    dropped = int(np.flatnonzero(view.verdict == COSINE)[0])
    rk = frame_report(view, float(view.time_s[kept]))
    rd = frame_report(view, float(view.time_s[dropped]))
    assert rk["filter"]["kept"] and rk["filter"]["cosine"] <= 0.95 and "<= 0.95" in rk["filter"]["why"]
    assert not rd["filter"]["kept"] and rd["filter"]["cosine"] > 0.95 and "> 0.95" in rd["filter"]["why"]
    assert "cosine filter: DISCARDED" in format_report(rd) and "cosine filter: KEPT" in format_report(rk)


def test_a_frame_with_a_missing_thumb_is_undefined(tmp_path):
    from demoreel.pipeline.clean.windows import UNDEFINED
    from demoreel.replay.frame import frame_report
    from demoreel.replay.take_view import load_view
    from demoreel.schemas.take import read_take, write_take

    src = make_take(tmp_path, "src", seconds=3.0)
    t = read_take(src)
    pos = t.skeleton.positions.copy()
    pos[10, t.joint_index("ThumbRight")] = np.nan
    frames = type(t.skeleton)(
        t.skeleton.stamp_ns, t.skeleton.body_id, pos, t.skeleton.tracking_state, t.skeleton.layout, t.skeleton.frame_id
    )
    write_take(tmp_path / "nan.mcap", frames, t.joint_names, t.meta)
    v = load_view(tmp_path / "nan.mcap")
    assert v.derived is None and v.verdict[10] == UNDEFINED
    r = frame_report(v, float(v.time_s[10]))
    assert r["filter"]["cosine"] is None and "undefined" in r["filter"]["why"] and "pose" not in r
    json.dumps(r, allow_nan=False)  # NaN never reaches the JSON


@pytest.mark.slow
def test_cli_json_and_text(take, cli):
    proc = cli("inspect", take, "--at", "5.2", "--json")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["frame"]["time_s"] <= 5.2 and r["window"]["index"] == 10 and "ik" in r
    text = cli("inspect", take, "--at", "5.2", check=True).stdout
    assert f"frame {r['frame']['index']} at" in text and "window 10 [5.000, 5.500) s" in text and "IK:" in text


@pytest.mark.parametrize(
    "args, message",
    [
        (["--at", "99"], "--at: 99 s is outside the take"),
        (["--at", "1", "--derived", "missing.derived.mcap"], "missing.derived.mcap: no such file"),
    ],
)
def test_cli_bad_input(take, cli, tmp_path, args, message):
    proc = cli("inspect", take, *args, cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr and proc.stderr.count("\n") == 1


def test_inspect_imports_neither_torch_nor_rerun(take):
    code = (
        "import sys; from demoreel.cli.inspect import inspect; from demoreel.replay.frame import frame_report; from demoreel.replay.take_view import load_view;"
        f"frame_report(load_view({str(take)!r}), 1.0);"
        "print(sorted(m for m in ('torch', 'rerun', 'pytorch_kinematics') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_derived_files_cleaning_config_decides_the_verdicts(tmp_path, view):
    """A derived file made with a stricter cosine threshold (and a key from another code
    version) re-runs the filter with that threshold."""
    from demoreel.pipeline.clean.windows import COSINE
    from demoreel.replay.take_view import load_view

    take = make_take(tmp_path, seconds=12.0)  # the same seed as `view`'s take
    make_derived(take, config=json.dumps({"clean": {"cosine_max": 0.6, "from_the_future": 1}}))
    strict = load_view(take)
    assert strict.clean.cosine_max == 0.6
    np.testing.assert_allclose(strict.cosine, view.cosine, equal_nan=True)
    expected = np.isfinite(view.cosine) & (view.cosine > 0.6)
    np.testing.assert_array_equal(strict.verdict == COSINE, expected)
    assert (strict.verdict == COSINE).sum() > (view.verdict == COSINE).sum()


@pytest.mark.parametrize("clean", [{}, {"reject_not_tracked": True}, {"reject_inferred": True, "cosine_max": 0.8}])
def test_verdicts_agree_with_the_cleaning_stage(tmp_path, clean):
    """The replay's per-record verdict is the cleaning stage's keep mask, rule for rule."""
    from demoreel.pipeline.clean.frames import arm_in_robot_frame
    from demoreel.pipeline.clean.windows import KEPT, TRACKING_STATE, clean_windows
    from demoreel.pipeline.config import config_from_dict
    from demoreel.replay.take_view import load_view

    take = make_take(tmp_path, seconds=20.0, seed=4)
    make_derived(take, config=json.dumps({"clean": clean}))
    view = load_view(take)
    cfg = config_from_dict({"clean": clean}).clean
    arm, _ = arm_in_robot_frame(view.take.skeleton, view.take.joint_names, cfg.origin)
    windowed, stats = clean_windows(arm, cfg)
    np.testing.assert_array_equal(view.verdict == KEPT, windowed.keep)
    np.testing.assert_array_equal(view.window, windowed.windows.index)
    assert int((view.verdict == TRACKING_STATE).sum()) == stats.discarded_by_tracking_state
    if clean.get("reject_inferred"):  # bad-hand bursts hold Inferred hands with plausible thumbs
        assert stats.discarded_by_tracking_state > 0


def test_ground_truth_is_shown_with_the_offsets_of_the_derived_files_config(tmp_path):
    """The truth has no offsets; the report adds the config's so it compares with the pose."""
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.runner import process_take
    from demoreel.recorder.synthetic import write_synthetic
    from demoreel.replay.frame import frame_report
    from demoreel.replay.take_view import load_view

    take = write_synthetic(tmp_path / "pick.mcap", "pick-place", seed=3, noise="none")
    config = load_config(preset="pick-place")
    process_take(take, config)
    r = frame_report(load_view(take), 4.1)
    offsets = np.asarray(config.clean.offsets)
    assert np.abs(offsets).max() > 0.1
    g = r["ground_truth"]
    np.testing.assert_allclose(np.subtract(g["position_plus_offsets_m"], g["position_m"]), offsets, atol=1e-12)
    # noise-free take: the window's smoothed median is within a couple of cm of the truth plus offsets
    assert np.linalg.norm(np.subtract(r["pose"]["position_m"], g["position_plus_offsets_m"])) < 0.03
