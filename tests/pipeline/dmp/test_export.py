"""`demoreel export baxter-csv`: the CSV Baxter's joint_trajectory_file_playback plays."""

import csv
import dataclasses

import numpy as np
import pytest

from demoreel.pipeline import derived as dv
from demoreel.pipeline.config import load_config
from demoreel.pipeline.contents import JointPlan
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
from demoreel.pipeline.runner import process_take
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.take import sha256_file


@pytest.fixture(scope="module")
def derived(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    take = write_synthetic(d / "pick.mcap", "pick-place", seed=2, noise="none", duration_s=8)
    return process_take(take, load_config(preset="pick-place")).derived


def _playback_parse(path):
    """What joint_trajectory_file_playback does with the file: header names, then per line the
    time and a {joint: value} command (every cell through float())."""
    lines = path.read_text().splitlines()
    names = lines[0].rstrip().split(",")
    rows = []
    for line in lines[1:]:
        values = [float(x) for x in line.rstrip().split(",")]
        rows.append((values[0], dict(zip(names[1:], values[1:], strict=True))))
    return names, rows


@pytest.mark.slow
def test_the_csv_is_what_the_playback_example_reads(derived, tmp_path, cli):
    out = tmp_path / "plan.csv"
    proc = cli("export", "baxter-csv", derived, "--plan", "end-left-up", "-o", out, check=True)
    assert f"wrote {out}" in proc.stdout
    names, rows = _playback_parse(out)
    assert names == ["time", *RIGHT_ARM_JOINTS]
    plan = dv.read_derived(derived).dmp_plans["end-left-up"]
    assert len(rows) == len(plan.time_from_start_s)
    times = np.array([t for t, _ in rows])
    assert times[0] == 0.0 and (np.diff(times) > 0).all()
    q = np.array([[cmd[n] for n in RIGHT_ARM_JOINTS] for _, cmd in rows])
    np.testing.assert_array_equal(q, plan.positions)  # repr() round-trips every float
    with open(out, newline="") as f:  # and the csv module agrees
        assert next(csv.reader(f)) == names
    grip = tmp_path / "grip.csv"
    cli("export", "baxter-csv", derived, "--plan", "reproduce", "-o", grip, "--grippers", "100", check=True)
    names, rows = _playback_parse(grip)
    assert names[-2:] == ["left_gripper", "right_gripper"] and rows[5][1]["right_gripper"] == 100.0


@pytest.mark.slow
def test_a_plan_outside_the_limits_is_refused_naming_the_row(derived, tmp_path, cli):
    d = dv.read_derived(derived)
    plan = d.dmp_plans["reproduce"]
    fast = plan.positions.copy()
    fast[120:, 4] += 0.2  # w0 jumps 0.2 rad between two waypoints 10 ms apart: 20 rad/s
    bad = dataclasses.replace(
        d, dmp_plans={"jump": JointPlan(plan.stamp_ns, plan.joint_names, plan.time_from_start_s, fast)}
    )
    path = dv.write_derived(tmp_path / "bad.derived.mcap", bad)
    out = tmp_path / "jump.csv"
    proc = cli("export", "baxter-csv", path, "--plan", "jump", "-o", out)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"demoreel: {path}:/dmp/plan/jump: row 121 (t = 1.20 s): right_w0 moves at")
    assert "above its limit 4.000 rad/s" in line and not out.exists() and not list(tmp_path.glob(".*tmp*"))
    high = plan.positions.copy()
    high[30, 3] = 2.7  # e1 above 2.618 (and the motion there too fast: the position is named first)
    bad = dataclasses.replace(
        d, dmp_plans={"high": JointPlan(plan.stamp_ns, plan.joint_names, plan.time_from_start_s, high)}
    )
    path = dv.write_derived(tmp_path / "high.derived.mcap", bad)
    proc = cli("export", "baxter-csv", path, "--plan", "high", "-o", out)
    assert (
        proc.returncode == 2 and "row 31 (t = 0.30 s): right_e1 at 2.7000 rad is above its upper limit" in proc.stderr
    )


@pytest.mark.slow
def test_export_never_writes_over_an_input_a_take_or_an_existing_file(derived, tmp_path, cli):
    take = derived.with_name("pick.mcap")
    sums = sha256_file(take), sha256_file(derived)
    existing = tmp_path / "old.csv"
    existing.write_text("time\n")
    for target, what in (
        (derived, "overwrite the input"),
        (take, "take is never overwritten"),
        (existing, "never overwritten"),
    ):
        proc = cli("export", "baxter-csv", derived, "--plan", "reproduce", "-o", target)
        assert proc.returncode == 2 and what in proc.stderr, proc.stderr
    assert (sha256_file(take), sha256_file(derived)) == sums and existing.read_text() == "time\n"
    proc = cli("export", "baxter-csv", derived, "--plan", "nope", "-o", tmp_path / "x.csv")
    assert proc.returncode == 2 and "no such plan (plans: end-left-up, reproduce, start-left-up)" in proc.stderr


@pytest.mark.slow
def test_a_plan_whose_ik_failed_has_nothing_to_export(derived, tmp_path, cli):
    copy = tmp_path / "pick.derived.mcap"
    copy.write_bytes(derived.read_bytes())
    cli("plan", copy, "--name", "far", "--goal-offset", "0,3,0", check=True)
    proc = cli("export", "baxter-csv", copy, "--plan", "far", "-o", tmp_path / "far.csv")
    assert (
        proc.returncode == 2 and "/dmp/plan/far: no trajectory (ik-failed: IK failed for the goal pose" in proc.stderr
    )
    assert not (tmp_path / "far.csv").exists()
