"""Reading and writing a derived file, ``NAME.derived.mcap``: everything the batch stages
made of one take (its channels: :mod:`~demoreel.pipeline.derived.topics`).

:class:`~demoreel.pipeline.contents.Derived` is both what :func:`read_derived` returns
and what :func:`write_derived` writes: every field that is not None becomes its channel(s).
Reading checks the arrays (:func:`~demoreel.pipeline.derived.checks.check_derived`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

from demoreel.pipeline.contents import ROBOT_FRAME, Derived, PlanStatus
from demoreel.pipeline.derived.checks import check_derived
from demoreel.pipeline.derived.codec import (
    decode_histograms,
    decode_ik_status,
    decode_joint_states,
    decode_model,
    decode_path,
    decode_plan,
    decode_plan_status,
    decode_windows,
    encode_histograms,
    encode_ik_status,
    encode_joint_states,
    encode_model,
    encode_path,
    encode_plan,
    encode_plan_status,
    encode_windows,
)
from demoreel.pipeline.derived.topics import (
    CARTESIAN_MODEL_TOPIC,
    HISTOGRAMS_TOPIC,
    IK_STATUS_TOPIC,
    JOINT_STATES_TOPIC,
    MODEL_TOPIC,
    PATH_SUFFIX,
    PLAN_PREFIX,
    POSE_TOPIC,
    PROVENANCE,
    STATUS_SUFFIX,
    WINDOWS_TOPIC,
)
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import PoseSeries
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import McapContents, read_mcap, read_metadata
from demoreel.schemas.take import SKELETON_TOPIC
from demoreel.schemas.writer import McapWriter

_T = TypeVar("_T")


def derived_path_for(take_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """``NAME.derived.mcap`` beside the take ``NAME.mcap`` (or inside ``out_dir``)."""
    take_path = Path(take_path)
    name = take_path.name.removesuffix(".mcap") + ".derived.mcap"
    return (Path(out_dir) if out_dir is not None else take_path.parent) / name


def write_derived(path: str | Path, derived: Derived) -> Path:
    """Write ``derived`` atomically (temporary name, then rename); returns the path.

    Log times are the messages' own stamps, so the file sorts on the take's timeline.
    """
    ws, pose = derived.windows, derived.pose
    with McapWriter(path, replace=True) as w:  # a derived file is replaced (the output policy)
        w.add_metadata(PROVENANCE, {k: str(v) for k, v in derived.provenance.items()})
        w.add_channel(WINDOWS_TOPIC, registry.WINDOW_STATS)
        w.write_many(WINDOWS_TOPIC, encode_windows(ws), ws.stamp_ns)
        w.add_channel(POSE_TOPIC, registry.POSE_STAMPED)
        w.write_many(POSE_TOPIC, codec.encode_pose_series(pose), pose.stamp_ns)
        w.add_channel(HISTOGRAMS_TOPIC, registry.HISTOGRAM_SET)
        first = int(ws.start_ns[0]) if len(ws) else 0
        w.write(HISTOGRAMS_TOPIC, encode_histograms(derived.histograms, first, len(ws)), first)
        if derived.ik_joint_states is not None:
            w.add_channel(JOINT_STATES_TOPIC, registry.JOINT_STATE)
            js = derived.ik_joint_states
            w.write_many(JOINT_STATES_TOPIC, encode_joint_states(js), js.stamp_ns)
        if derived.ik_status is not None:
            w.add_channel(IK_STATUS_TOPIC, registry.IK_STATUS)
            w.write_many(IK_STATUS_TOPIC, encode_ik_status(derived.ik_status), derived.ik_status.stamp_ns)
        for topic, model in ((MODEL_TOPIC, derived.dmp_model), (CARTESIAN_MODEL_TOPIC, derived.dmp_cartesian)):
            if model is not None:
                w.add_channel(topic, registry.DMP_MODEL)
                w.write(topic, encode_model(model), model.stamp_ns)
        for query, plan in sorted((derived.dmp_plans or {}).items()):
            topic = PLAN_PREFIX + query
            w.add_channel(topic, registry.JOINT_TRAJECTORY)
            w.write(topic, encode_plan(plan), plan.stamp_ns)
        for query, poses in sorted((derived.dmp_plan_paths or {}).items()):
            topic = PLAN_PREFIX + query + PATH_SUFFIX
            stamp = int(poses.stamp_ns[0]) if len(poses) else 0
            w.add_channel(topic, registry.PATH)
            w.write(topic, encode_path(poses, stamp), stamp)
        for query, st in sorted((derived.dmp_plan_status or {}).items()):
            topic = PLAN_PREFIX + query + STATUS_SUFFIX
            w.add_channel(topic, registry.DMP_PLAN_STATUS)
            w.write(topic, encode_plan_status(st), st.stamp_ns)
    return Path(path)


def channel_payloads(contents: McapContents, topic: str, typename: str) -> list[bytes] | None:
    ch = contents.channels.get(topic)
    if ch is None:
        return None
    if ch.typename != typename:
        raise InputError(contents.path, topic, f"has type {ch.typename}, expected {typename}")
    if not registry.same_definition(ch.definition, typename):
        # the messages are decoded with this version's definition; another one's fields differ
        raise InputError(
            contents.path,
            topic,
            f"{typename} was written with another definition (an older demoreel?); "
            "reprocess the take with demoreel process --force",
        )
    return ch.payloads


def read_plan_status(path: str | Path) -> dict[str, PlanStatus]:
    """Only the ``/dmp/plan/NAME/status`` messages of a derived file (cheap: nothing else decoded)."""
    topics = [
        t
        for t, ch in read_mcap(path, topics=[]).channels.items()
        if t.startswith(PLAN_PREFIX) and t.endswith(STATUS_SUFFIX) and ch.typename == registry.DMP_PLAN_STATUS
    ]
    if not topics:
        return {}
    contents = read_mcap(path, topics=topics)
    with decoding(contents.path):
        return _per_plan(contents, STATUS_SUFFIX, registry.DMP_PLAN_STATUS, decode_plan_status)


def read_provenance(path: str | Path) -> dict[str, str]:
    """Only the ``provenance`` record, through the file's metadata index: a few kilobytes read,
    not the whole file (:func:`~demoreel.schemas.reader.read_metadata`; the full read that
    uses the file checks the rest)."""
    return read_metadata(path, PROVENANCE) or {}


def read_derived(path: str | Path) -> Derived:
    """Load a derived file into arrays; ``InputError`` if it is not one, or if a message does
    not decode (a file someone else wrote is untrusted)."""
    contents = read_mcap(path)
    with decoding(contents.path):
        return _derived_of(contents)


@contextlib.contextmanager
def decoding(path: str | Path) -> Iterator[None]:
    """Decode messages of the derived file ``path`` inside this block: any failure but an
    ``InputError`` (rosbags and numpy raise many types for payloads that do not fit) becomes
    one ``InputError`` naming the file."""
    try:
        yield
    except InputError:
        raise
    except Exception as err:
        raise InputError(
            path, "", f"a message does not decode ({err.__class__.__name__}): not a derived file"
        ) from None


def _derived_of(contents: McapContents) -> Derived:
    path = contents.path
    windows = channel_payloads(contents, WINDOWS_TOPIC, registry.WINDOW_STATS)
    poses = channel_payloads(contents, POSE_TOPIC, registry.POSE_STAMPED)
    hists = channel_payloads(contents, HISTOGRAMS_TOPIC, registry.HISTOGRAM_SET)
    if windows is None or poses is None or hists is None:
        if SKELETON_TOPIC in contents.channels:  # the take itself, given where its derived file goes
            made = derived_path_for(path)
            raise InputError(
                path, "", f"is a take, not a derived file: give {made} (`demoreel process {path}` makes it)"
            )
        raise InputError(path, "", f"not a derived file: needs {WINDOWS_TOPIC}, {POSE_TOPIC} and {HISTOGRAMS_TOPIC}")
    pose = codec.decode_pose_series(poses)
    if not poses:
        pose = PoseSeries(pose.stamp_ns, pose.position, pose.quat_xyzw, ROBOT_FRAME)
    js = channel_payloads(contents, JOINT_STATES_TOPIC, registry.JOINT_STATE)
    st = channel_payloads(contents, IK_STATUS_TOPIC, registry.IK_STATUS)
    plans = _per_plan(contents, "", registry.JOINT_TRAJECTORY, decode_plan)
    paths = _per_plan(contents, PATH_SUFFIX, registry.PATH, decode_path)
    status = _per_plan(contents, STATUS_SUFFIX, registry.DMP_PLAN_STATUS, decode_plan_status)
    models = {}
    for topic in (MODEL_TOPIC, CARTESIAN_MODEL_TOPIC):
        payloads = channel_payloads(contents, topic, registry.DMP_MODEL)
        models[topic] = decode_model(payloads[0], path, topic) if payloads else None
    derived = Derived(
        windows=decode_windows(windows),
        pose=pose,
        histograms=decode_histograms(hists[0]) if hists else {},
        provenance=dict(contents.metadata.get(PROVENANCE, {})),
        ik_joint_states=None if js is None else decode_joint_states(js),
        ik_status=None if st is None else decode_ik_status(st),
        dmp_plans=plans or None,
        path=path,
        dmp_model=models[MODEL_TOPIC],
        dmp_cartesian=models[CARTESIAN_MODEL_TOPIC],
        dmp_plan_paths=paths or None,
        dmp_plan_status=status or None,
    )
    check_derived(derived, path)
    return derived


def _per_plan(contents: McapContents, suffix: str, typename: str, decode: Callable[[bytes], _T]) -> dict[str, _T]:
    """NAME -> the decoded first message of every ``/dmp/plan/NAME{suffix}`` channel of ``typename``."""
    out: dict[str, _T] = {}
    for topic, ch in sorted(contents.channels.items()):
        if not (topic.startswith(PLAN_PREFIX) and topic.endswith(suffix) and ch.typename == typename and ch.payloads):
            continue
        name = topic.removeprefix(PLAN_PREFIX)
        name = name.removesuffix(suffix) if suffix else name
        if "/" not in name:
            out[name] = decode(ch.payloads[0])
    return out
