"""Rerun's own MCAP importer (`rerun mcap convert`) as a second independent reader of our files.

rosbags checks the definitions decode; this checks a viewer-side tool that knows nothing of
demoreel turns every channel into rows: custom types as structs, standard types as poses and
scalar series.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from demoreel.pipeline.config import load_config
from demoreel.pipeline.runner import process_take
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.take import read_take

RERUN = Path(sys.executable).parent / "rerun"
ROW = re.compile(r"^Chunk\(\S+\) with (\d+) rows \([^)]*\) - (\S+) - data columns: \[(.*)\]$")


def _convert_and_count(mcap: Path, tmp_path: Path) -> dict[str, tuple[int, str]]:
    rrd = tmp_path / (mcap.name + ".rrd")
    subprocess.run([RERUN, "mcap", "convert", mcap, "-o", rrd], check=True, capture_output=True, timeout=120)
    verify = subprocess.run([RERUN, "rrd", "verify", rrd], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([RERUN, "rrd", "print", rrd], check=True, capture_output=True, text=True, timeout=120)
    rows: dict[str, tuple[int, str]] = {}
    for line in printed.stdout.splitlines():
        m = ROW.match(line.strip())
        if m and "McapChannel:" not in m[3] and "McapStatistics:" not in m[3]:
            n, entity, columns = int(m[1]), m[2], m[3]
            old = rows.get(entity, (0, ""))
            rows[entity] = (old[0] + n, old[1] + columns)
    return rows


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    d = tmp_path_factory.mktemp("convert")
    take = write_synthetic(d / "pour.mcap", "pour", seed=4)
    result = process_take(take, load_config(preset="pour"))
    return take, result.derived


def test_rerun_reads_every_frame_of_a_take(processed, tmp_path):
    take_path, _ = processed
    frames = len(read_take(take_path).skeleton)
    rows = _convert_and_count(take_path, tmp_path)
    assert rows["/skeleton"][0] == frames
    assert "demoreel_msgs.msg.SkeletonFrame:message" in rows["/skeleton"][1]
    assert rows["/ground_truth/pose"][0] == frames
    assert "InstancePoses3D:translations" in rows["/ground_truth/pose"][1]


def test_rerun_reads_every_channel_of_a_derived_file(processed, tmp_path):
    _, derived_path = processed
    from demoreel.pipeline.derived.file import read_derived

    derived = read_derived(derived_path)
    rows = _convert_and_count(derived_path, tmp_path)
    assert rows["/clean/windows"][0] == len(derived.windows)
    assert "demoreel_msgs.msg.WindowStats:message" in rows["/clean/windows"][1]
    assert rows["/clean/pose"][0] == len(derived.pose)
    assert "InstancePoses3D:quaternions" in rows["/clean/pose"][1]
    assert rows["/clean/histograms"][0] == 1
    assert rows["/ik/status"][0] == len(derived.pose)
    # JointState becomes scalar series named from name[]: the IK curves plot with no demoreel code
    assert rows["/ik/joint_states/position"][0] == len(derived.pose)
    assert "Scalars:scalars" in rows["/ik/joint_states/position"][1]
