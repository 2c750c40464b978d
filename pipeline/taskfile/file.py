"""Reading and writing a task file, ``NAME.task.mcap``: what ``demoreel learn`` made of many
takes of one label and what ``demoreel plan`` added to it (its channels:
:mod:`~demoreel.pipeline.taskfile.topics`).

:class:`~demoreel.pipeline.taskfile.contents.Task` is both what :func:`read_task` returns and
what :func:`write_task` writes. Reading checks every message (a file someone else wrote is
untrusted) and, unless asked not to, that the file was made by this code: a task's numbers
mean what this version's learning and planning make them mean.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import ROBOT_FRAME
from demoreel.pipeline.derived.codec import (
    decode_path,
    decode_plan,
    decode_plan_status,
    encode_path,
    encode_plan,
    encode_plan_status,
)
from demoreel.pipeline.derived.file import channel_payloads, decoding
from demoreel.pipeline.derived.provenance import code_version
from demoreel.pipeline.taskfile.codec import (
    decode_band,
    decode_model,
    decode_take,
    encode_band,
    encode_model,
    encode_take,
)
from demoreel.pipeline.taskfile.contents import Task, TaskVerdict
from demoreel.pipeline.taskfile.topics import (
    BAND_SUFFIX,
    MODEL_TOPIC,
    PATH_SUFFIX,
    PLAN_PREFIX,
    PROVENANCE,
    STATUS_SUFFIX,
    SUFFIX,
    TAKES_TOPIC,
)
from demoreel.schemas import registry
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import McapContents, read_mcap
from demoreel.schemas.writer import McapWriter


def check_task_name(path: str | Path) -> Path:
    """``path`` if its name ends in ``.task.mcap`` (how archives tell a task file from a take)."""
    path = Path(path)
    if not path.name.endswith(SUFFIX) or path.name == SUFFIX:
        raise InputError(path, "", f"a task file's name ends in {SUFFIX} (archives tell it from a take by it)")
    return path


def task_provenance(config: PipelineConfig, label: str, takes: Sequence[tuple[Path, str, Path]]) -> dict[str, str]:
    """The ``provenance`` record of a task learned now from ``takes`` ((take, sha256, derived))."""
    return {
        "config": config.to_json(),
        "config_sha256": config.sha256(),
        "task_config": json.dumps(asdict(config.task), sort_keys=True),
        "code_version": code_version(),
        "label": label,
        "takes": json.dumps([{"take": str(t), "sha256": s, "derived": str(d)} for t, s, d in takes]),
        "made_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def write_task(path: str | Path, task: Task) -> Path:
    """Write ``task`` atomically (temporary name, then rename); returns the path."""
    with McapWriter(path, replace=True) as w:  # a task file is replaced (the output policy)
        w.add_metadata(PROVENANCE, {k: str(v) for k, v in task.provenance.items()})
        w.add_channel(MODEL_TOPIC, registry.PROMP)
        w.write(MODEL_TOPIC, encode_model(task.model), 0)
        w.add_channel(TAKES_TOPIC, registry.TASK_TAKE)
        for t in task.takes:
            w.write(TAKES_TOPIC, encode_take(t), max(t.stamp_ns, 0))
        for name in sorted(task.plan_status):
            topic = PLAN_PREFIX + name
            plan = task.plans.get(name)
            if plan is not None:
                w.add_channel(topic, registry.JOINT_TRAJECTORY)
                w.write(topic, encode_plan(plan), 0)
            band = task.plan_bands.get(name)
            if band is not None:
                w.add_channel(topic + BAND_SUFFIX, registry.TASK_PLAN_BAND)
                w.write(topic + BAND_SUFFIX, encode_band(band), 0)
            path_poses = task.plan_paths.get(name)
            if path_poses is not None:
                w.add_channel(topic + PATH_SUFFIX, registry.PATH)
                w.write(topic + PATH_SUFFIX, encode_path(path_poses, 0), 0)
            w.add_channel(topic + STATUS_SUFFIX, registry.DMP_PLAN_STATUS)
            w.write(topic + STATUS_SUFFIX, encode_plan_status(task.plan_status[name]), 0)
    return Path(path)


def read_task(path: str | Path, *, check_version: bool = True) -> Task:
    """Load a task file; ``InputError`` when it is not one, a message does not decode or fit,
    or (``check_version``) it was made by another version of demoreel's code."""
    contents = read_mcap(path)
    with decoding(contents.path):
        task = _task_of(contents)
    if check_version:
        made_by = task.provenance.get("code_version", "")
        if made_by != code_version():
            raise InputError(
                contents.path,
                "provenance",
                f"made by demoreel {made_by or '(unknown)'}, this is {code_version()}: learn the task again "
                f"with demoreel learn",
            )
    return task


def _first(contents: McapContents, topic: str, typename: str) -> bytes | None:
    payloads = channel_payloads(contents, topic, typename)
    if payloads is None:
        return None
    if len(payloads) != 1:
        raise InputError(contents.path, topic, f"{len(payloads)} messages where a task file has one")
    return payloads[0]


def _task_of(contents: McapContents) -> Task:
    path = contents.path
    model_payload = _first(contents, MODEL_TOPIC, registry.PROMP)
    takes_payloads = channel_payloads(contents, TAKES_TOPIC, registry.TASK_TAKE)
    if model_payload is None or not takes_payloads:
        raise InputError(path, "", f"not a task file: needs {MODEL_TOPIC} and {TAKES_TOPIC}")
    model = decode_model(model_payload, path)
    j = len(model.promp.names)
    takes = tuple(decode_take(p, j, path) for p in takes_payloads)
    plans, bands, paths, status = {}, {}, {}, {}
    for topic in sorted(contents.channels):
        if not topic.startswith(PLAN_PREFIX) or not topic.endswith(STATUS_SUFFIX):
            continue
        name = topic.removeprefix(PLAN_PREFIX).removesuffix(STATUS_SUFFIX)
        if not name or "/" in name:
            continue
        status[name] = decode_plan_status(_first(contents, topic, registry.DMP_PLAN_STATUS) or b"")
        payload = _first(contents, PLAN_PREFIX + name, registry.JOINT_TRAJECTORY)
        if payload is not None:
            plans[name] = decode_plan(payload)
        payload = _first(contents, PLAN_PREFIX + name + BAND_SUFFIX, registry.TASK_PLAN_BAND)
        if payload is not None:
            bands[name] = decode_band(payload, name, path)
        payload = _first(contents, PLAN_PREFIX + name + PATH_SUFFIX, registry.PATH)
        if payload is not None:
            paths[name] = decode_path(payload)
    task = Task(
        model=model,
        takes=takes,
        provenance=dict(contents.metadata.get(PROVENANCE, {})),
        plans=plans,
        plan_paths=paths,
        plan_bands=bands,
        plan_status=status,
        path=path,
    )
    check_task(task, path)
    return task


def check_task(task: Task, path: str | Path) -> None:
    """``InputError`` naming the channel unless a task's plans fit it: each trajectory of the
    task's joints, finite, its waypoints in time order, with a band of the same waypoints."""
    names = task.model.promp.names
    for name, plan in task.plans.items():
        t = plan.time_from_start_s
        fine = (
            tuple(plan.joint_names) == tuple(names)
            and len(t) > 0
            and np.isfinite(plan.positions).all()
            and np.all(np.diff(t) > 0)
        )
        fine = fine and (plan.velocities is None or np.isfinite(plan.velocities).all())
        band = task.plan_bands.get(name)
        if band is not None:
            fine = (
                fine and band.lower.shape == plan.positions.shape and np.allclose(band.time_from_start_s, t, atol=1e-6)
            )
        if not fine:
            raise InputError(
                path, PLAN_PREFIX + name, "a plan that is not the task's joints, not finite, or not in time order"
            )
    for name, poses in task.plan_paths.items():
        if poses.frame_id != ROBOT_FRAME or not np.isfinite(poses.position).all():
            raise InputError(path, PLAN_PREFIX + name + PATH_SUFFIX, "a path that is not finite poses in base")


def read_task_verdicts(path: str | Path) -> dict[str, TaskVerdict]:
    """Each take's verdict in the task file ``path``, by the take's sha256 (what a take's summary
    shows; any version of the file)."""
    return read_task(path, check_version=False).verdicts()
