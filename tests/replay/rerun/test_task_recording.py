"""A task's Rerun recording, read back with Rerun's own reader: every take's joints on the
phase axis, the model's mean and band, the plan's mean and band, the arm on the plan."""

import pytest
from helpers.rerun import read_rrd, verify
from helpers.tasks import small_task

from demoreel.pipeline.taskfile.file import write_task
from demoreel.replay.rerun.save import save_recording
from demoreel.replay.rerun.task import build_task_recording


@pytest.mark.slow
def test_a_task_recording_holds_the_takes_the_band_and_the_plan_on_the_arm(tmp_path, cli):
    task = small_task()
    task_file = write_task(tmp_path / "swing.task.mcap", task)
    rrd = tmp_path / "swing.rrd"
    proc = cli("view", task_file, "--save", rrd)
    assert proc.returncode == 0, proc.stderr
    verify(rrd)
    recs, bps, rows, _ = read_rrd(rrd)
    assert len(recs) == 1 and bps
    n = len(task.takes[0].time_s)
    for take in task.takes:
        assert rows[f"/series/right_s0/takes/{take.name}"]["time"] == n
    assert rows["/series/right_e1/mean"]["time"] == 201
    assert rows["/series/right_e1/band/upper"]["time"] == 201
    m = len(task.plans["p"].time_from_start_s)
    assert rows["/series/right_s0/plan/p"]["time"] == m
    assert rows["/series/right_s0/plan/p/band/lower"]["time"] == m
    assert rows["/plan/p/tip"]["time"] == m and rows["/plan/p/path"]["static"] >= 1
    arm = [e for e in rows if e.startswith("/robot/joints/")]
    assert arm and all(rows[e]["time"] == m for e in arm)  # the arm moves along the plan
    assert rows["/summary"]["static"] >= 1


def test_the_recording_is_built_in_memory_too(tmp_path):
    out = save_recording(lambda sink: build_task_recording(small_task(), sink=sink), tmp_path / "x.rrd", [])
    assert out.stat().st_size > 1000
