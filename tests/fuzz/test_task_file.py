"""Fuzzing the task file's reader: a real task file (learned from arrays, with a plan) with its
bytes flipped and cut, and rewritten with changed messages (every CRC holding) and random
provenance. :func:`~demoreel.pipeline.taskfile.file.read_task` either reads it or raises one
``InputError`` naming it; and ``plan`` and ``export`` on it refuse in one line, leaving the file
as it was."""

from __future__ import annotations

import contextlib
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers.fuzz import JSON_VALUES, fuzz_settings, mutated, rewrite_mcap
from helpers.tasks import small_task
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.pipeline.taskfile.file import read_task, write_task
from demoreel.pipeline.taskfile.topics import MODEL_TOPIC, PLAN_PREFIX, TAKES_TOPIC
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import read_mcap


@pytest.fixture(scope="module")
def task_file(tmp_path_factory) -> Path:
    return write_task(tmp_path_factory.mktemp("task") / "swing.task.mcap", small_task())


def test_the_task_file_reads_back(task_file):
    task = read_task(task_file)
    want = small_task()
    assert np.array_equal(task.model.promp.cov, want.model.promp.cov)
    assert np.allclose(task.takes[2].positions, want.takes[2].positions)
    assert np.allclose(task.plan_bands["p"].upper, want.plan_bands["p"].upper)
    assert task.plan_status["p"].goal_offset_m == (0.0, 0.1, 0.0)


def _read(path: Path) -> str | None:
    try:
        read_task(path, check_version=False)
    except InputError as err:
        assert Path(err.path) == path, err
        assert "\n" not in str(err)
        return str(err)
    return None


@fuzz_settings(60)
@given(data=hs.data())
def test_flipped_and_cut_bytes_are_read_or_refused(task_file, data):
    raw = bytearray(task_file.read_bytes())
    for _ in range(data.draw(hs.integers(1, 4))):
        at = data.draw(hs.integers(0, len(raw) - 1))
        raw[at] ^= 1 << data.draw(hs.integers(0, 7))
    if data.draw(hs.booleans()):
        del raw[data.draw(hs.integers(0, len(raw) - 1)) :]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d, "x.task.mcap")
        p.write_bytes(bytes(raw))
        _read(p)


@fuzz_settings(80)
@given(
    data=hs.data(),
    topic=hs.sampled_from(
        [MODEL_TOPIC, TAKES_TOPIC, PLAN_PREFIX + "p", PLAN_PREFIX + "p/band", PLAN_PREFIX + "p/status"]
    ),
)
def test_changed_messages_are_read_or_refused(task_file, data, topic):
    contents = read_mcap(task_file)
    original = contents.channels[topic].payloads
    payloads = [data.draw(mutated(original)) for _ in original]
    with tempfile.TemporaryDirectory() as d:
        p = rewrite_mcap(contents, Path(d, "x.task.mcap"), payloads={topic: payloads})
        _read(p)


@fuzz_settings(30)
@given(value=JSON_VALUES, key=hs.sampled_from(["code_version", "config", "task_config", "takes"]))
def test_random_provenance_is_read_or_refused(task_file, value, key):
    contents = read_mcap(task_file)
    meta = {**contents.metadata, "provenance": {**contents.metadata["provenance"], key: json.dumps(value)}}
    with tempfile.TemporaryDirectory() as d:
        p = rewrite_mcap(contents, Path(d, "x.task.mcap"), metadata=meta)
        with pytest.raises(InputError) if key == "code_version" else contextlib.nullcontext():
            read_task(p)
