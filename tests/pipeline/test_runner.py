"""The runner, ``demoreel process`` and the derived file read back by us and by rosbags."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from demoreel.pipeline import contents
from demoreel.pipeline import derived as dv
from demoreel.pipeline.config import (
    COMMAND_LINE,
    LABEL,
    RECORDED,
    ConfigRequest,
    PipelineConfig,
    config_from_dict,
    load_config,
)
from demoreel.pipeline.derived.provenance import code_version, is_up_to_date
from demoreel.pipeline.dmp.stage import require_models
from demoreel.pipeline.robot import baxter
from demoreel.pipeline.runner import process_take, process_takes, split_takes, take_config
from demoreel.pipeline.steps import STEPS, Step, run_steps
from demoreel.pipeline.summary import regressions, summarize
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.arrays import PoseSeries, SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import REPORT_MARK, SUMMARY_CSV_HEADER
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import TakeMeta, read_take, sha256_file, write_take

CLEAN_TOPICS = (dv.WINDOWS_TOPIC, dv.POSE_TOPIC, dv.HISTOGRAMS_TOPIC)
# [ik] and [dmp] are on by default; without [[dmp.plan]] tables only `reproduce` is planned.
DMP_TOPICS = (dv.MODEL_TOPIC, dv.CARTESIAN_MODEL_TOPIC) + tuple(
    dv.PLAN_PREFIX + "reproduce" + suffix for suffix in ("", dv.PATH_SUFFIX, dv.STATUS_SUFFIX)
)
DERIVED_TOPICS = CLEAN_TOPICS + (dv.JOINT_STATES_TOPIC, dv.IK_STATUS_TOPIC) + DMP_TOPICS


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("takes")
    return {demo: write_synthetic(d / f"{demo}.mcap", demo, seed=4, duration_s=8) for demo in ("pick-place", "pour")}


def _messages(path: Path) -> dict[str, list[bytes]]:
    c = read_mcap(path)
    return {t: ch.payloads for t, ch in c.channels.items()}


def test_process_writes_the_clean_channels_and_provenance(takes, tmp_path):
    cfg = load_config(preset="pick-place")
    res = process_take(takes["pick-place"], cfg, out_dir=tmp_path)
    assert res.derived == tmp_path / "pick-place.derived.mcap" and not res.skipped
    d = dv.read_derived(res.derived)
    ws = d.windows
    assert len(ws) == res.summary.windows == res.stats["clean"].clean.windows
    assert ws.records_in.sum() == len(read_take(takes["pick-place"]).skeleton)
    assert len(d.pose) == ws.has_pose.sum() and d.pose.frame_id == "base"
    np.testing.assert_array_equal(d.pose.stamp_ns, ws.stamp_ns[ws.has_pose])
    assert (np.diff(ws.stamp_ns) == 500_000_000).all() and (ws.end_ns - ws.start_ns == 500_000_000).all()
    hist = d.histograms["discarded_fraction"]
    assert hist.counts.sum() == (ws.records_in > 0).sum()
    assert d.histograms["std/thumb/x"].counts.sum() == ws.has_pose.sum()
    prov = d.provenance
    assert prov["input_sha256"] == sha256_file(takes["pick-place"]) and prov["input"] == "pick-place.mcap"
    assert prov["config_sha256"] == cfg.sha256() and json.loads(prov["config"])["clean"]["offsets"] == list(
        cfg.clean.offsets
    )
    assert prov["code_version"] == code_version() and prov["made_at"].endswith("+00:00")
    assert len(d.ik_joint_states) == len(d.ik_status) == len(d.pose)
    assert set(d.dmp_plans) == set(d.dmp_plan_status) == {"reproduce", *(q.name for q in cfg.dmp.plan)}
    assert res.stats["dmp"].learn.basis_functions == 7 == len(d.dmp_model.centres)
    acc = res.summary.accuracy
    assert acc.position_rmse_cm < 3 and acc.orientation_rmse_deg < 30


@pytest.mark.slow
def test_same_take_and_config_give_the_same_message_bytes(takes, tmp_path):
    cfg = load_config(preset="pour")
    a = process_take(takes["pour"], cfg, out_dir=tmp_path / "a").derived
    b = process_take(takes["pour"], cfg, out_dir=tmp_path / "b").derived
    ma, mb = _messages(a), _messages(b)
    plans = {dv.PLAN_PREFIX + q.name + sfx for q in cfg.dmp.plan for sfx in ("", dv.PATH_SUFFIX, dv.STATUS_SUFFIX)}
    assert set(ma) == set(DERIVED_TOPICS) | plans and ma == mb
    other = process_take(takes["pour"], config_from_dict({"clean": {"gaussian_sigma": 2.0}}), out_dir=tmp_path / "c")
    assert _messages(other.derived)[dv.POSE_TOPIC] != ma[dv.POSE_TOPIC]


@pytest.mark.slow
def test_takes_processed_together_get_the_same_messages_as_one_by_one(takes, tmp_path, cli):
    """Archive reprocessing batches the IK of a group of takes; the files must not change."""
    cfg = load_config(preset="pour")
    third = write_synthetic(tmp_path / "pour2.mcap", "pour", seed=9, duration_s=6)
    paths = [takes["pick-place"], takes["pour"], third]
    seen = []
    together = process_takes(paths, cfg, out_dir=tmp_path / "together", batch=3, on_result=seen.append)
    assert [r.take for r in together] == paths and sorted(r.take for r in seen) == sorted(paths)
    for r in together:  # per-take IK statistics, not the batch's
        assert r.stats["ik"].summary.poses == len(dv.read_derived(r.derived).pose) == r.summary.ik.poses
    for r in together:
        alone = process_take(r.take, cfg, out_dir=tmp_path / f"alone-{r.take.stem}").derived
        assert _messages(r.derived) == _messages(alone), r.take
    # and through the CLI, in groups of two (one group of two, one of one)
    proc = cli("process", *paths, "--preset", "pour", "-o", tmp_path / "cli", "--batch", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    for r in together:
        assert _messages(tmp_path / "cli" / r.derived.name) == _messages(r.derived)


def test_rosbags_reads_every_channel_with_only_the_stored_definitions(takes, tmp_path):
    path = process_take(takes["pick-place"], PipelineConfig(), out_dir=tmp_path).derived
    d = dv.read_derived(path)
    got: dict[str, list] = {}
    with AnyReader([path]) as reader:
        assert reader.default_typestore is None
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    assert set(got) == set(DERIVED_TOPICS)
    w = got[dv.WINDOWS_TOPIC]
    assert [m.index for m in w] == d.windows.index.tolist()
    k = int(np.flatnonzero(d.windows.has_pose)[3])
    assert w[k].thumb_std.y == d.windows.std_m[k, 2, 1] and w[k].wrist_range.x == d.windows.range_m[k, 0, 0]
    assert w[k].records_in == d.windows.records_in[k] and w[k].header.frame_id == "base"
    assert [m.orientation_spread_deg for m in w] == pytest.approx(d.windows.orientation_spread_deg, nan_ok=True)
    assert [m.orientation_outlier for m in w] == d.windows.orientation_outlier.tolist()
    assert 0 < w[k].orientation_spread_deg < 180
    p = got[dv.POSE_TOPIC]
    assert len(p) == len(d.pose) and p[5].pose.orientation.w == d.pose.quat_xyzw[5, 3]
    (hs,) = got[dv.HISTOGRAMS_TOPIC]
    assert hs.windows == len(d.windows) and [h.name for h in hs.histograms] == list(d.histograms)


def test_derived_round_trip_with_ik_and_plans(tmp_path):
    k = 4
    ws = contents.WindowStats(
        np.arange(k),
        np.arange(k) * 5 + 2,
        np.arange(k) * 5,
        np.arange(k) * 5 + 5,
        np.full(k, 15),
        np.array([0, 15, 2, 1]),
        np.array([0, 1, 2 / 15, 1 / 15], np.float32),
        np.array([True, False, True, True]),
        np.random.default_rng(0).random((k, 3, 3)),
        np.random.default_rng(1).random((k, 3, 3)),
        np.array([False, False, True, False]),
        np.array([12.5, np.nan, 31.0, 7.25]),
    )
    pose = PoseSeries(ws.stamp_ns[ws.has_pose], np.ones((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1)), "base")
    names = tuple(f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    js = contents.JointStates(pose.stamp_ns, names, np.arange(21.0).reshape(3, 7))
    st = contents.IkStatus(
        pose.stamp_ns,
        np.array([0, 2, 3]),
        np.array([True, False, True]),
        np.array([1e-4, 0.2, 0]),
        np.array([0.1, 40.0, 0]),
        ("ok", "unreachable", "ok"),
        "right_gripper",
        np.array([True, False, True]),
        np.array([0.0, 1.25, 0.5]),
        ("", "right_w0", "right_s1"),
    )
    plan = contents.JointPlan(7, names, np.array([0.0, 0.5, 1.0]), np.arange(21.0).reshape(3, 7), np.ones((3, 7)))
    # columns picked by index give rows that are not contiguous in memory: still encodable
    order = [6, 5, 4, 3, 2, 1, 0]
    picked = contents.JointPlan(
        7, tuple(names[i] for i in order), plan.time_from_start_s, plan.positions[:, order], None
    )
    src = contents.Derived(ws, pose, {}, {"x": "y"}, js, st, {"goal_left": plan, "picked": picked})
    back = dv.read_derived(dv.write_derived(tmp_path / "t.derived.mcap", src))
    np.testing.assert_array_equal(back.windows.records_discarded, ws.records_discarded)
    np.testing.assert_array_equal(back.windows.orientation_outlier, ws.orientation_outlier)
    np.testing.assert_array_equal(back.windows.orientation_spread_deg, ws.orientation_spread_deg)
    np.testing.assert_array_equal(back.ik_joint_states.position, js.position)
    assert back.ik_joint_states.name == names and back.ik_status.reason == st.reason
    assert back.ik_status.tip == "right_gripper" and back.ik_status.success.tolist() == [True, False, True]
    assert back.ik_status.within_velocity_limits.tolist() == [True, False, True]
    np.testing.assert_array_equal(back.ik_status.max_speed_ratio, st.max_speed_ratio)
    assert back.ik_status.fastest_joint == st.fastest_joint
    np.testing.assert_allclose(back.dmp_plans["goal_left"].time_from_start_s, [0, 0.5, 1])
    np.testing.assert_array_equal(back.dmp_plans["goal_left"].velocities, np.ones((3, 7)))
    np.testing.assert_array_equal(back.dmp_plans["picked"].positions, plan.positions[:, order])
    assert back.dmp_plans["picked"].velocities is None
    assert back.provenance == {"x": "y"} and back.histograms == {}


@pytest.mark.slow
def test_up_to_date_outputs_are_skipped_unless_forced(takes, tmp_path, cli):
    take = takes["pour"]
    before = sha256_file(take)
    first = cli("process", take, "-o", tmp_path, "--preset", "pour", "--json", check=True)
    out = tmp_path / "pour.derived.mcap"
    assert json.loads(first.stdout)[0]["skipped"] is False
    assert is_up_to_date(take, out, load_config(preset="pour"))
    assert not is_up_to_date(take, out, config_from_dict({"preset": "pour", "clean": {"gaussian_sigma": 2.0}}))
    mtime = out.stat().st_mtime_ns
    again = cli("process", take, "-o", tmp_path, "--preset", "pour", "--json", check=True)
    doc = json.loads(again.stdout)[0]
    assert doc["skipped"] is True and "up to date" in again.stderr and out.stat().st_mtime_ns == mtime
    assert doc["windows"] == json.loads(first.stdout)[0]["windows"]
    cli("process", take, "-o", tmp_path, "--preset", "pour", "--force", check=True)
    assert out.stat().st_mtime_ns != mtime
    assert sha256_file(take) == before  # a take is never modified


@pytest.mark.slow
def test_cli_json_and_table_for_several_takes(takes, tmp_path, cli):
    proc = cli("process", takes["pick-place"], takes["pour"], "-o", tmp_path, "--json", check=True)
    docs = json.loads(proc.stdout)
    assert [Path(d["take"]).name for d in docs] == ["pick-place.mcap", "pour.mcap"]
    for d in docs:
        assert d["records_discarded"] <= d["records_in"] and d["windows_without_pose"] < d["windows"]
        assert set(d["std_m"]) == {"wrist", "hand", "thumb"} and set(d["range_m"]["thumb"]) == {"x", "y", "z"}
        assert sum(d["discarded_fraction"]["histogram"]["counts"]) == d["windows"]
        assert d["accuracy"]["poses"] == d["windows"] - d["windows_without_pose"]
        acc, ik = d["accuracy"], d["ik"]
        assert 0 <= acc["max_orientation_step_deg"] <= 180 and acc["truth_max_orientation_step_deg"] >= 0
        assert acc["max_orientation_step_excess_deg"] <= acc["max_orientation_step_deg"]
        assert 0 < d["orientation_spread_deg"]["median"] < 90 and d["orientation_outlier_windows"] >= 0
        assert (ik["steps_over_velocity_limit"] > 0) == (ik["max_speed_ratio"] > 1)  # default config: no goal
        assert ik["worst_joint"] in baxter.RIGHT_ARM_JOINTS and ik["worst_joint_limit_rad_s"] in (1.5, 4.0)
        assert ik["worst_joint_speed_rad_s"] == pytest.approx(ik["max_speed_ratio"] * ik["worst_joint_limit_rad_s"])
    table = cli("process", takes["pick-place"], "-o", tmp_path, "--force", "--wide", check=True)
    assert "pick-place.mcap" in table.stdout and "RMSE" in table.stdout and "wrote" in table.stdout
    assert "max step deg" in table.stdout and "steps over the velocity limit" in table.stdout


def test_summary_row_has_the_orientation_and_speed_columns_with_units(takes, tmp_path):
    from demoreel.pipeline.summary import COLUMNS

    res = process_take(takes["pour"], load_config(preset="pour"), out_dir=tmp_path)
    row, s = res.summary.row(), res.summary
    assert list(row) == list(COLUMNS)
    assert row["orientation_rmse_deg"] == s.accuracy.orientation_rmse_deg
    assert row["max_orientation_step_deg"] == s.accuracy.max_orientation_step_deg
    assert row["truth_max_orientation_step_deg"] == s.accuracy.truth_max_orientation_step_deg
    assert row["orientation_outlier_windows"] == int(read_derived_windows(res.derived).orientation_outlier.sum())
    assert row["orientation_spread_median_deg"] == s.orientation_spread_deg.median
    assert row["ik_steps_over_velocity_limit"] == 0 and row["ik_worst_joint"] == s.ik.worst_joint
    assert row["ik_worst_joint_speed_rad_s"] == s.ik.worst_joint_speed_rad_s
    assert row["ik_max_joint_speed_rad_s"] >= row["ik_worst_joint_speed_rad_s"]


def read_derived_windows(path):
    return dv.read_derived(path).windows


def _frames(n, names):
    pos = np.random.default_rng(0).normal(size=(n, len(names), 3)).astype(np.float32)
    return SkeletonFrames(
        np.arange(n, dtype=np.int64) * 33_333_333,
        np.zeros(n, np.uint64),
        pos,
        np.full((n, len(names)), 2, np.uint8),
        "kinect_v2",
        "cam",
    )


@pytest.mark.slow
def test_short_take_and_missing_joints_are_one_line_errors(tmp_path, cli):
    from demoreel.schemas.layouts import KINECT_V2_JOINTS

    short = write_take(tmp_path / "short.mcap", _frames(10, KINECT_V2_JOINTS), KINECT_V2_JOINTS, TakeMeta())
    proc = cli("process", short)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith(f"demoreel: {short}:/skeleton:") and "shorter than one window" in proc.stderr
    names = tuple(j for j in KINECT_V2_JOINTS if j != "ThumbRight")
    lame = write_take(tmp_path / "lame.mcap", _frames(40, names), names, TakeMeta())
    proc = cli("process", lame)
    assert proc.returncode == 2 and "ThumbRight" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "lame.derived.mcap").exists() and not list(tmp_path.glob(".*tmp*"))
    proc = cli("process", tmp_path / "missing.mcap")
    assert proc.returncode == 2 and "no such file" in proc.stderr


def test_a_later_stage_is_one_step_in_the_list(takes):
    seen = {}

    def count_poses(take, derived, config):
        seen["poses"] = len(derived.pose)
        return derived, {"poses": len(derived.pose)}

    ((derived, stats),) = run_steps(
        [read_take(takes["pour"])], PipelineConfig(), [*STEPS, Step.each("count", count_poses)]
    )
    assert stats["count"] == {"poses": len(derived.pose)} == seen


@pytest.mark.slow
def test_a_derived_file_of_another_definition_is_one_line_not_a_traceback(takes, tmp_path, cli):
    from demoreel.schemas import registry
    from demoreel.schemas.errors import InputError
    from demoreel.schemas.writer import McapWriter

    good = process_take(takes["pour"], PipelineConfig(), out_dir=tmp_path).derived
    contents = read_mcap(good)
    # the WindowStats of the commit before the orientation fields: the same text less them
    text = registry.definition(registry.WINDOW_STATS)
    older = "\n".join(x for x in text.splitlines() if not x.startswith(("bool orientation", "float64 orientation")))
    old = tmp_path / "old" / "pour.derived.mcap"
    old.parent.mkdir()  # writers never make a missing output folder
    with McapWriter(old) as w:
        for topic, ch in contents.channels.items():
            w.add_channel(topic, ch.typename, older if ch.typename == registry.WINDOW_STATS else None)
            w.write_many(topic, ch.payloads, ch.log_time_ns)
    with pytest.raises(InputError, match="written with another definition"):
        dv.read_derived(old)
    proc = cli("inspect", takes["pour"], "--at", "1.0", "--derived", old)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == (
        f"demoreel: {old}:/clean/windows: {registry.WINDOW_STATS} was written with another definition "
        "(an older demoreel?); reprocess the take with demoreel process --force"
    )


# --------------------------------------------- the config a take gets; results never made worse


def test_a_take_without_a_derived_file_gets_the_preset_of_its_label(takes, tmp_path):
    r = take_config(ConfigRequest.of(), takes["pour"], tmp_path / "pour.derived.mcap")
    assert r.kind == LABEL and r.config == load_config(preset="pour") and "the take's label" in r.origin
    r = take_config(ConfigRequest.of(preset="pick-place"), takes["pour"], tmp_path / "pour.derived.mcap")
    assert r.kind == COMMAND_LINE and r.config == load_config(preset="pick-place")


@pytest.mark.slow
def test_a_run_without_a_config_keeps_the_recorded_one_and_never_makes_results_worse(takes, tmp_path):
    take = tmp_path / "pp.mcap"
    shutil.copy(takes["pick-place"], take)
    first = process_take(take, ConfigRequest.of(preset="pick-place"))
    assert first.config.kind == COMMAND_LINE and first.summary.dmp is not None and not first.kept
    made = sha256_file(first.derived)
    # the first day: `process pp.mcap` again, no preset: the recorded config, so up to date
    again = process_take(take, ConfigRequest.of())
    assert again.skipped and again.config.kind == RECORDED and sha256_file(first.derived) == made
    # offsets that put the hand 3 m out of Baxter's reach: worse results, the file is kept
    worse = ConfigRequest.of(overrides=["clean.offsets=[2,2,2]"])
    kept = process_take(take, worse)
    n = first.summary.ik.poses
    assert kept.config.kind == RECORDED and kept.config.config.clean.offsets == (2.0, 2.0, 2.0)
    assert kept.kept == (f"IK solved 0 of {n} poses, the old file {n} of {n}", "no DMP model, the old file has one")
    assert sha256_file(first.derived) == made and kept.summary.dmp is not None  # what is on disk
    assert kept.stats["dmp"].message == f"no DMP learned: IK solved 0 of {n} poses, and a DMP needs at least two"
    forced = process_takes([take], worse, force=True)[0]
    assert not forced.kept and sha256_file(first.derived) != made and forced.summary.dmp is None
    with pytest.raises(InputError, match=rf"no DMP model: its IK solved 0 of {n} poses, and a DMP needs at least two"):
        require_models(dv.read_derived(first.derived))


def test_worse_results_are_told_by_the_summarys_own_measures(processed):
    take, derived = processed
    cfg = load_config(preset="pick-place")
    old = summarize(read_take(take), dv.read_derived(derived), cfg)
    assert old.ik.solved == old.ik.poses and old.dmp.plans_ok == len(old.dmp.plans) > 1
    assert regressions(old, old) == ()
    fewer = dataclasses.replace(old, ik=dataclasses.replace(old.ik, solved=old.ik.solved - 2))
    assert regressions(old, fewer) == (
        f"IK solved {old.ik.solved - 2} of {old.ik.poses} poses, the old file {old.ik.solved} of {old.ik.poses}",
    )
    shorter = dataclasses.replace(old, ik=dataclasses.replace(old.ik, poses=5, solved=5))
    assert regressions(old, shorter) == ()  # fewer poses (a longer window), all solved: no worse
    assert regressions(old, dataclasses.replace(old, dmp=None)) == ("no DMP model, the old file has one",)
    assert regressions(old, dataclasses.replace(old, ik=None, dmp=None))[0].startswith("no IK (the [ik] stage is off)")
    name = next(iter(n for n in old.dmp.plans if n != "reproduce"))
    plans = {**old.dmp.plans, name: dataclasses.replace(old.dmp.plans[name], status="ik-failed")}
    lost = dataclasses.replace(old, dmp=dataclasses.replace(old.dmp, plans=plans))
    assert regressions(old, lost) == (f"plans no longer ok: {name} ik-failed",)
    assert regressions(lost, old) == ()  # better is never worse


def test_demoreels_own_outputs_among_the_arguments_are_told_by_their_content(processed, tmp_path):
    take, derived = processed
    renamed = shutil.copy(derived, tmp_path / "looks-like-a-take.mcap")  # a derived file, by its content
    report = tmp_path / "r.html"
    report.write_text(f"<!DOCTYPE html><html><head>{REPORT_MARK}</head></html>")
    summary = tmp_path / "summary.csv"
    summary.write_text(SUMMARY_CSV_HEADER + "x\n")
    notes = tmp_path / "notes.txt"
    notes.write_text("a bad take is an error when it is read, not passed over")
    missing = tmp_path / "missing.mcap"
    kept, skipped = split_takes([take, derived, renamed, report, summary, notes, missing])
    assert kept == [take, notes, missing] and skipped == {"derived": 2, "report": 1, "summary": 1}


@pytest.mark.slow
def test_progress_moves_per_take_as_each_finishes_a_step(takes, tmp_path):
    news = []
    results = process_takes(
        [takes["pick-place"], takes["pour"]], ConfigRequest.of(), out_dir=tmp_path, batch=2, on_progress=news.append
    )
    assert all(r.config.kind == LABEL for r in results)  # their labels' presets: two configs, two groups
    for r in results:
        mine = [(p.step, p.done) for p in news if p.take == r.take]
        assert mine == [("clean", 0.25), ("ik", 0.5), ("dmp", 0.75), ("written", 1.0)]
    # the first take is written before the second is cleaned (one group per config)
    order = [(p.take.name, p.step) for p in news]
    assert order.index(("pick-place.mcap", "written")) < order.index(("pour.mcap", "clean"))
