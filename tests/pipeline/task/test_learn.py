"""``demoreel learn``, ``plan`` and ``export`` on a task, as a user runs them: real synthetic
takes processed by every stage, a take of the other task given the same label flagged with its
reason, plans conditioned on new goals and via-points, every refusal one line with nothing
written and the takes untouched."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from helpers.takes import digests, rosbags_messages

from demoreel.pipeline.config import TaskConfig
from demoreel.pipeline.taskfile.file import read_task, write_task
from demoreel.recorder.synthetic import KinectNoise, synthesize, write_synthetic
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import TASK, file_kind

SEEDS = range(1, 21)
BAD = {7: "pour-07-burst.mcap", 17: "pour-17-pick.mcap"}


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    """The held-out evaluation's archive (docs/stages/task.md): 20 pour takes, seeds 1-20 with
    Kinect noise, two made bad on purpose: seed 7 with a 5 s bad-hand burst over the turn, and
    seed 17 a pick-and-place take given the label pour; and one pick-and-place take."""
    root = tmp_path_factory.mktemp("archive")
    for seed in SEEDS:
        if seed == 7:
            synthesize("pour", seed=7, noise_model=KinectNoise(burst_at_s=(6.5, 11.5))).write(root / BAD[7])
        elif seed == 17:
            other = synthesize("pick-place", seed=17)
            dataclasses.replace(other, meta=dataclasses.replace(other.meta, label="pour")).write(root / BAD[17])
        else:
            write_synthetic(root / f"pour-{seed:02d}.mcap", "pour", seed=seed)
    write_synthetic(root / "pick-01.mcap", "pick-place", seed=1, duration_s=6.0)
    return root


@pytest.fixture(scope="module")
def learned(archive, tmp_path_factory):
    from helpers.cli import run_cli

    out = tmp_path_factory.mktemp("task") / "pour.task.mcap"
    before = digests(*archive.glob("*.mcap"))
    proc = run_cli(
        "learn", archive, "--label", "pour", "--preset", "pour", "-o", out, "--leave-one-out", "--json", check=True
    )
    assert digests(*[Path(p) for p in before]) == before  # the takes are only read
    return out, json.loads(proc.stdout)


@pytest.mark.slow
def test_learn_writes_a_task_file_other_readers_read(learned):
    out, _ = learned
    assert file_kind(out) == TASK
    task = read_task(out)
    assert len(task.takes) == len(SEEDS) and task.model.label == "pour"
    b, j = task.model.promp.basis_functions, len(task.model.promp.names)
    assert task.model.promp.cov.shape == (j * b, j * b)
    off_diagonal = task.model.promp.cov.reshape(j, b, j, b)[0, :, 1, :]
    assert np.abs(off_diagonal).max() > 0  # joints co-vary: the full covariance, not per joint
    msgs = rosbags_messages(out)  # an independent reader, from the definitions in the file
    assert len(msgs["/task/takes"]) == len(SEEDS) and len(msgs["/task/model"][0].weight_mean) == j * b
    prov = json.loads(task.provenance["takes"])
    assert len(prov) == len(SEEDS) and all(len(p["sha256"]) == 64 for p in prov)


@pytest.mark.slow
def test_both_bad_takes_are_flagged_with_why_and_no_good_take(learned):
    _, report = learned
    flagged = {t["take"]: t for t in report["takes"] if t["outlier"]}
    assert set(flagged) == set(BAD.values())
    for why in flagged.values():
        assert why["reason"] and why["worst_joints"][0] in why["reason"] and "% of the movement" in why["reason"]
        assert not why["used"]
    assert "filled in (no pose" in flagged[BAD[7]]["reason"]  # the burst's windows had no pose
    assert report["used"] == len(SEEDS) - 2 and report["basis_functions"] >= 2


@pytest.mark.slow
def test_held_out_the_conditioned_promp_halves_the_single_take_dmp_error(learned):
    _, report = learned
    good = [t for t in report["takes"] if not t["outlier"]]
    promp = np.median([t["promp_rmse_rad"] for t in good])
    dmp = np.median([t["dmp_rmse_rad"] for t in good])
    assert promp <= 0.5 * dmp, (promp, dmp)
    # against the noise-free truth (the generator's exact poses through the same IK) as well
    truth = np.median([t["promp_truth_rmse_rad"] for t in good])
    assert truth <= 0.6 * np.median([t["dmp_truth_rmse_rad"] for t in good])
    assert report["promp_rmse_rad"] == pytest.approx(np.median([t["promp_rmse_rad"] for t in report["takes"]]))


@pytest.mark.slow
def test_plan_conditions_on_a_new_goal_and_a_via_point_and_exports(learned, tmp_path, cli):
    out, _ = learned
    task_copy = tmp_path / "pour.task.mcap"
    task_copy.write_bytes(out.read_bytes())
    proc = cli("plan", task_copy, "--name", "left", "--goal-offset", "0,0.05,0", "--via", "3:0,0,0.03", "--json")
    assert proc.returncode == 0, proc.stderr
    status = json.loads(proc.stdout)
    assert status["status"] == "ok" and status["final_position_error_m"] < 0.002
    task = read_task(task_copy)
    plan, band = task.plans["left"], task.plan_bands["left"]
    assert np.all(band.lower <= plan.positions + 1e-12) and np.all(plan.positions <= band.upper + 1e-12)
    assert list(band.observed_phase) == pytest.approx([0.0, 1.0, 3.0 / task.model.promp.duration_s])
    # the conditioned mean goes through the joints it was conditioned on
    assert np.abs(plan.positions[0] - band.observed_joints[0]).max() < 0.01
    assert np.abs(plan.positions[-1] - band.observed_joints[1]).max() < 0.01
    csv = tmp_path / "left.csv"
    assert cli("export", "baxter-csv", task_copy, "--plan", "left", "-o", csv).returncode == 0
    rows = csv.read_text().splitlines()
    assert rows[0].startswith("time,right_s0") and len(rows) == len(plan.time_from_start_s) + 1


@pytest.mark.slow
def test_refusals_are_one_line_and_write_nothing(archive, learned, tmp_path, cli):
    out, _ = learned
    before = digests(archive)
    two = tmp_path / "two"
    two.mkdir()
    for p in ("pour-01.mcap", "pour-02.mcap"):
        (two / p).write_bytes((archive / p).read_bytes())
    cases = [
        (("learn", two, "--label", "pour", "--preset", "pour", "-o", tmp_path / "a.task.mcap"), "at least 3"),
        (("learn", archive, "--label", "none", "-o", tmp_path / "b.task.mcap"), "no take is labelled"),
        (("learn", archive, "--label", "pour", "-o", tmp_path / "c.mcap"), "ends in .task.mcap"),
    ]
    for args, what in cases:
        proc = cli(*args)
        assert proc.returncode == 2 and what in proc.stderr and len(proc.stderr.splitlines()) == 1, proc.stderr
        assert not list(tmp_path.glob("*.task.mcap"))
    # a task file of another code version: refused, left as it was
    task = read_task(out)
    old = tmp_path / "old.task.mcap"
    write_task(old, dataclasses.replace(task, provenance={**task.provenance, "code_version": "0.0.1+src.000000000000"}))
    kept = old.read_bytes()
    proc = cli("plan", old, "--name", "x")
    assert proc.returncode == 2 and "learn the task again" in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert old.read_bytes() == kept
    assert {k: v for k, v in digests(archive).items() if k in before} == before  # the takes untouched


def test_takes_that_cannot_make_one_task_are_refused():
    from demoreel.pipeline.dmp.learn import Demonstration
    from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
    from demoreel.pipeline.task.learn import TakeSamples, check_together, learn_task
    from demoreel.pipeline.taskfile.contents import Pose

    t = np.linspace(0, 5, 11)
    demo = Demonstration((t * 1e9).astype(np.int64), t, np.zeros((11, 7)), np.ones(11, bool), RIGHT_ARM_JOINTS)
    pose = Pose(np.zeros(3), np.array([0, 0, 0, 1.0]))
    take = lambda name, **kw: TakeSamples(
        Path(name), "0" * 64, demo, pose, pose, kw.get("tip", "right_gripper"), kw.get("layout", "kinect_v2")
    )
    with pytest.raises(InputError, match="at least 3"):
        learn_task([take("a"), take("b")], "pour", TaskConfig())
    with pytest.raises(InputError, match="IK tip"):
        check_together([take("a"), take("b"), take("c", tip="right_hand_link")], "pour")
    with pytest.raises(InputError, match="layout"):
        check_together([take("a"), take("b", layout="ntu"), take("c")], "pour")


def test_a_take_whose_ik_failed_is_named(processed):
    from demoreel.pipeline.derived.file import read_derived
    from demoreel.pipeline.task.learn import take_samples

    take, derived_path = processed
    d = read_derived(derived_path)
    failed = dataclasses.replace(d.ik_status, success=np.zeros(len(d.ik_status), bool))
    with pytest.raises(InputError, match="the IK failed") as err:
        take_samples(take, "0" * 64, "kinect_v2", dataclasses.replace(d, ik_status=failed), 0.9)
    assert Path(err.value.path) == take
    assert take_samples(take, "0" * 64, "kinect_v2", d, 0.9).demo.names[0] == "right_s0"


@pytest.mark.slow
def test_reprocess_shows_the_verdicts_in_the_summary_table_and_the_report(archive, learned, tmp_path, cli):
    import csv

    out, _ = learned
    where = tmp_path / "archive"
    where.mkdir()
    for p in archive.glob("*.mcap"):
        (where / p.name).write_bytes(p.read_bytes())
    (where / out.name).write_bytes(out.read_bytes())  # the task file beside its takes
    proc = cli("reprocess", where, "--preset", "pour", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    rows = {Path(r["take"]).name: r for r in csv.DictReader((where / "summary.csv").open())}
    assert len(rows) == len(SEEDS) + 1  # the task file is not taken for a take
    assert {n for n, r in rows.items() if r["task_outlier"] == "true"} == set(BAD.values())
    assert rows["pour-01.mcap"]["task"] == out.name and rows["pour-01.mcap"]["task_outlier"] == "false"
    assert "off by up to" in rows[BAD[17]]["task_outlier_reason"]
    assert rows["pick-01.mcap"]["task"] == ""  # a take no task lists
    html = (where / "report.html").read_text()
    assert "Task pour" in html and "task outlier: leave-one-out score" in html
