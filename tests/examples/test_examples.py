"""The scripts in ``examples/`` run as a researcher would run them, on real takes, and say what
they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers.cli import ROOT

from demoreel.pipeline.config import load_config
from demoreel.pipeline.runner import process_takes
from demoreel.recorder.synthetic import write_synthetic

EXAMPLES = ROOT / "examples"


def run_example(name: str, *args, timeout: float = 600) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stdout


@pytest.fixture(scope="module")
def pour(tmp_path_factory) -> tuple[Path, Path]:
    take = write_synthetic(tmp_path_factory.mktemp("examples") / "pour.mcap", "pour", seed=2)
    (result,) = process_takes([take], load_config(preset="pour"))
    return take, result.derived


def test_every_example_is_tested():
    tested = {"plan_goals.py", "read_take_with_rosbags.py", "reprocess_on_dask.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_reading_a_take_with_rosbags_alone(pour):
    take, _ = pour
    code = (
        f"import runpy, sys; sys.argv = ['x', {str(take)!r}]; runpy.run_path({str(EXAMPLES / 'read_take_with_rosbags.py')!r}, "
        "run_name='__main__'); print(sorted(m for m in sys.modules if m.startswith('demoreel')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    assert lines[0].startswith("pour.mcap: pour by synthetic-2, 387 frames over 13.0 s")
    assert lines[1] == "right wrist tracked in 100.0% of the frames"
    assert lines[-1] == "[]"  # demoreel itself was never imported


@pytest.mark.slow
def test_planning_a_hundred_goals_from_a_derived_file(pour):
    _, derived = pour
    out = run_example("plan_goals.py", derived, "--goals", 100)
    assert out.startswith("100 goals within ±10 cm of the demonstrated one: 100 ok")
    assert "1301 waypoints each" in out


@pytest.mark.slow
def test_reprocessing_on_a_local_dask_cluster(tmp_path):
    (tmp_path / "archive").mkdir()
    for i, demo in enumerate(("pick-place", "pour")):
        write_synthetic(tmp_path / "archive" / f"t{i}.mcap", demo, seed=40 + i, duration_s=4)
    out = run_example("reprocess_on_dask.py", tmp_path / "archive", "--preset", "pick-place")
    assert "2 processed, 0 up-to-date, 0 failed, 0 error" in out and "tcp://127.0.0.1:" in out
    assert (tmp_path / "archive" / "summary.parquet").is_file() and (tmp_path / "archive" / "report.html").is_file()
    assert (tmp_path / "archive" / "t0.derived.mcap").is_file() and (tmp_path / "archive" / "t1.derived.mcap").is_file()
