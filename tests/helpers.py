"""Helpers the tests share: subprocess runs of the CLI, files of each input format, takes with
derived files, and readers that are not demoreel's (rosbags, rerun)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import select
import struct
import subprocess
import sys
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from hypothesis import settings
from hypothesis import strategies as hs
from mcap.opcode import Opcode
from rosbags.highlevel import AnyReader

from demoreel.pipeline.contents import Derived, IkStatus, JointPlan, JointStates, PlanStatus, WindowStats
from demoreel.pipeline.derived.codec import (
    encode_histograms,
    encode_ik_status,
    encode_joint_states,
    encode_plan,
    encode_plan_status,
    encode_windows,
)
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.robot import baxter, kinematics
from demoreel.recorder.synthetic import write_synthetic
from demoreel.replay.report.page import CHROMIUM_FLAGS
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import PoseSeries, SkeletonFrames
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.reader import McapContents
from demoreel.schemas.take import read_take
from demoreel.schemas.writer import CHUNK_SIZE, McapWriter

ROOT = Path(__file__).resolve().parent.parent


ARTIFACTS = ROOT / "artifacts"


def run_cli(*args: str, check: bool = False, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    """Run ``demoreel ARGS`` as a real subprocess (the installed entry point's module)."""
    proc = subprocess.run(
        [sys.executable, "-m", "demoreel.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=kw.pop("cwd", ROOT),
        **kw,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"demoreel {' '.join(map(str, args))} -> {proc.returncode}\n{proc.stderr}")
    return proc


def write_csv(
    path: Path,
    stamps,
    positions,
    states=None,
    joints=KINECT_V2_JOINTS,
    *,
    time_col="timestamp",
    case=str,
    state_cols=None,
    extra=None,
) -> Path:
    """A Kinect CSV as the BodyBasics recorder writes it: ``positions`` (N, len(joints), 3)."""
    state_cols = joints if state_cols is None else state_cols
    header = [time_col]
    for j in joints:
        header += [case(f"{j}_{a}") for a in "xyz"]
        if j in state_cols:
            header.append(case(f"{j}_state"))
    rows = []
    for i, t in enumerate(stamps):
        row = [repr(float(t)) if isinstance(t, float) else str(t)]
        for k, j in enumerate(joints):
            row += [repr(float(v)) for v in positions[i, k]]
            if j in state_cols:
                row.append(str(int(states[i, k])))
        rows.append(",".join(row))
    path.write_text(",".join(header + list(extra or [])) + "\n" + "\n".join(rows) + "\n")
    return path


def write_ntu(path: Path, bodies_per_frame, rng) -> dict:
    """An NTU .skeleton file; ``bodies_per_frame[k]`` lists the bodyIDs in frame k.

    Returns {bodyID: (frame indices, (M, 25, 3) float32 positions, (M, 25) states)}.
    """
    truth: dict = {}
    lines = [str(len(bodies_per_frame))]
    for k, ids in enumerate(bodies_per_frame):
        lines.append(str(len(ids)))
        for body in ids:
            p = rng.normal([0, 0, 2.5], 0.4, (25, 3)).astype(np.float32)
            s = rng.choice([1, 2], 25, p=[0.2, 0.8])
            lines.append(f"{body} 0 1 2 1 2 0 0.01 -0.02 2")
            lines.append("25")
            for q, st in zip(p, s, strict=True):
                lines.append(
                    " ".join(repr(float(v)) for v in q) + " 250.1 200.2 900.3 500.4 0.5 0.5 0.5 0.5 " + str(st)
                )
            f, ps, ss = truth.setdefault(body, ([], [], []))
            f.append(k), ps.append(p), ss.append(s)
    path.write_text("\n".join(lines) + "\n")
    return {b: (np.array(f), np.stack(p), np.stack(s)) for b, (f, p, s) in truth.items()}


def rosbags_messages(path: Path) -> dict[str, list]:
    """Every message of every channel, decoded by rosbags from the definitions stored in the file."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:  # no default typestore: only the file's definitions
        for conn, _, raw in reader.messages(connections=reader.connections):
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def make_frames(n: int = 60, seed: int = 0, t0_ns: int = 7_000_000_000) -> SkeletonFrames:
    """30 Hz frames with some joints not tracked (NaN, state 0) and some inferred."""
    rng = np.random.default_rng(seed)
    pos = rng.normal([0, 0, 2], 0.3, (n, 25, 3)).astype(np.float32)
    states = rng.choice([0, 1, 2], (n, 25), p=[0.05, 0.15, 0.8]).astype(np.uint8)
    states[:, [0, 10, 11, 24]] = 2
    pos[states == 0] = np.nan
    return SkeletonFrames(
        stamp_ns=t0_ns + np.arange(n, dtype=np.int64) * 1_000_000_000 // 30,
        body_id=np.full(n, 72057594037927999, np.uint64),
        positions=pos,
        tracking_state=states,
        layout="kinect_v2",
        frame_id="kinect_v2_camera",
    )


def start_recorder(out: Path, *args: str) -> tuple[subprocess.Popen, int]:
    """``demoreel record`` on a free loopback port; returns the process and its port."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "demoreel.cli", "record", "--listen", "127.0.0.1:0", "-o", str(out), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    ready, _, _ = select.select([proc.stderr], [], [], 60)
    assert ready, "recorder did not start"
    line = proc.stderr.readline()
    assert "listening on 127.0.0.1:" in line, line
    port = int(line.split("listening on 127.0.0.1:")[1].split(",")[0])
    return proc, port


RERUN = Path(sys.executable).parent / "rerun"


PLAN = "goal_left"


PATH_PLAN = "with_path"


def arm_motion(t_s: np.ndarray) -> np.ndarray:
    """(N, 7) a right-arm motion inside the limits that swings the shoulder and elbow widely."""
    q = np.tile(baxter.NEUTRAL_RAD, (len(t_s), 1))
    q[:, 0] = -0.9 * np.cos(2 * np.pi * t_s / 12.0)
    q[:, 3] = 1.2 - 0.7 * np.cos(2 * np.pi * t_s / 8.0)
    return q


UNREACHED_PLAN = "far_right"


def plan_statuses(t0_ns: int) -> dict[str, PlanStatus]:
    """The ``statuses`` of :func:`make_derived`: ``goal_left`` ok, ``with_path`` leaving
    right_s0's position limit 3 s in, and ``far_right`` (no trajectory) whose goal IK failed."""
    common = {"source": "config", "mode": "joint", "start_offset_m": (0.0, 0.0, 0.0), "goal_rotate_axis": "a"}
    return {
        PLAN: PlanStatus(
            PLAN, stamp_ns=t0_ns + 2 * 10**9, goal_offset_m=(0.0, 0.1, 0.0), goal_rotate_deg=0.0, status="ok",
            joint_mse_rad2=0.004, final_position_error_m=0.002, final_orientation_error_deg=0.5,
            max_joint_speed_rad_s=0.5, translation_done_s=4.0, rho=0.25, rho_relative=0.05, **common,
        ),
        PATH_PLAN: PlanStatus(
            PATH_PLAN, stamp_ns=t0_ns, goal_offset_m=(0.0, 0.0, 0.0), goal_rotate_deg=30.0, status="limits-violated",
            detail="right_s0 leaves its position limit at 3.00 s", violated_joint="right_s0", violated_time_s=3.0,
            violated_kind="position", violated_value=1.8, violated_limit=1.7016, joint_mse_rad2=0.02,
            final_position_error_m=0.01, final_orientation_error_deg=2.5, max_joint_speed_rad_s=0.6,
            translation_done_s=4.5, rho=0.6, rho_relative=0.4, **common,
        ),
        UNREACHED_PLAN: PlanStatus(
            UNREACHED_PLAN, stamp_ns=t0_ns, goal_offset_m=(0.0, -2.0, 0.0), goal_rotate_deg=0.0, status="ik-failed",
            detail="IK failed for the goal pose (unreachable)", ik_failed_end="goal", ik_reason="unreachable", **common,
        ),
    }  # fmt: skip


def make_derived(take_path: Path, *, path_plan: bool = True, config: str = "{}", statuses: bool = False) -> Derived:
    """A derived file beside the take: windows, poses (ground truth at window centres), IK,
    two DMP plans and, for one of them, its endpoint path ``/dmp/plan/NAME/path``; with
    ``statuses``, ``/dmp/plan/NAME/status`` of :func:`plan_statuses` as well (a third plan
    with a status only)."""
    take = read_take(take_path)
    st = take.skeleton.stamp_ns
    t0, w = int(st[0]), 500_000_000
    k = int((st[-1] - t0) // w) + 1
    idx = np.arange(k)
    start = t0 + idx * w
    centre = start + w // 2
    gt = take.ground_truth
    pos = np.stack([np.interp(centre, gt.stamp_ns, gt.position[:, a]) for a in range(3)], 1)
    quat = np.tile(gt.quat_xyzw[0], (k, 1))
    rng = np.random.default_rng(0)
    records_in = np.full(k, 15)
    discarded = rng.integers(0, 5, k)
    ws = WindowStats(
        idx,
        centre,
        start,
        start + w,
        records_in,
        discarded,
        (discarded / records_in).astype(np.float32),
        np.ones(k, bool),
        rng.random((k, 3, 3)) * 0.03,
        rng.random((k, 3, 3)) * 0.01,
        idx % 9 == 4,
        20.0 + 30.0 * rng.random(k),
    )
    tt = (centre - t0) / 1e9
    js = JointStates(centre, baxter.RIGHT_ARM_JOINTS, arm_motion(tt))
    ik = IkStatus(
        centre,
        idx,
        idx % 7 != 3,
        np.linspace(1e-4, 2e-3, k),
        np.full(k, 0.2),
        tuple("ok" if i % 7 != 3 else "unreachable" for i in idx),
        "right_gripper",
        idx % 11 != 5,
        np.where(idx % 11 != 5, 0.4, 1.3) * (idx > 0),
        tuple("" if i == 0 else "right_w1" for i in idx),
    )
    tfs = np.linspace(0.0, 6.0, 61)
    qp = np.tile(baxter.NEUTRAL_RAD, (61, 1))
    qp[:, 0] = 0.5 * np.sin(tfs)
    # joints in a shuffled order: the replay must map them by name
    order = [6, 5, 4, 3, 2, 1, 0]
    plans = {
        PLAN: JointPlan(
            t0 + 2 * 10**9, tuple(baxter.RIGHT_ARM_JOINTS[i] for i in order), tfs, np.ascontiguousarray(qp[:, order])
        ),
        PATH_PLAN: JointPlan(t0, baxter.RIGHT_ARM_JOINTS, tfs, qp),
    }
    d = Derived(
        ws, PoseSeries(centre, pos, quat, "base"), {}, {"code_version": "test", "config": config}, js, ik, plans
    )
    out = derived_path_for(take_path)
    with McapWriter(out) as wr:
        wr.add_metadata("provenance", d.provenance)
        for topic, typ, payloads, times in (
            ("/clean/windows", registry.WINDOW_STATS, encode_windows(ws), ws.stamp_ns),
            ("/clean/pose", registry.POSE_STAMPED, codec.encode_pose_series(d.pose), centre),
            ("/clean/histograms", registry.HISTOGRAM_SET, [encode_histograms({}, t0, k)], [t0]),
            ("/ik/joint_states", registry.JOINT_STATE, encode_joint_states(js), centre),
            ("/ik/status", registry.IK_STATUS, encode_ik_status(ik), centre),
        ):
            wr.add_channel(topic, typ)
            wr.write_many(topic, payloads, times)
        for name, plan in plans.items():
            wr.add_channel(f"/dmp/plan/{name}", registry.JOINT_TRAJECTORY)
            wr.write(f"/dmp/plan/{name}", encode_plan(plan), plan.stamp_ns)
        for name, st in (plan_statuses(t0) if statuses else {}).items():
            wr.add_channel(f"/dmp/plan/{name}/status", registry.DMP_PLAN_STATUS)
            wr.write(f"/dmp/plan/{name}/status", encode_plan_status(st), st.stamp_ns)
        if path_plan:
            chain = kinematics.baxter_right_arm("right_gripper")
            xyz, rot = kinematics.forward_kinematics(chain, qp)
            q4 = kinematics.quat_xyzw_from_rotation(rot)
            pose_cls, ps = codec.msg_class("geometry_msgs/msg/Pose"), codec.msg_class("geometry_msgs/msg/PoseStamped")
            point, quat_cls = (
                codec.msg_class("geometry_msgs/msg/Point"),
                codec.msg_class("geometry_msgs/msg/Quaternion"),
            )
            poses = [
                ps(
                    header=codec.header_msg(t0 + int(tf * 1e9), "base"),
                    pose=pose_cls(
                        position=point(x=p[0], y=p[1], z=p[2]), orientation=quat_cls(x=q[0], y=q[1], z=q[2], w=q[3])
                    ),
                )
                for tf, p, q in zip(tfs, xyz + [0.0, 0.0, 0.1], q4, strict=True)
            ]
            path_msg = codec.msg_class("nav_msgs/msg/Path")(header=codec.header_msg(t0, "base"), poses=poses)
            wr.add_channel(f"/dmp/plan/{PATH_PLAN}/path", "nav_msgs/msg/Path")
            wr.write(f"/dmp/plan/{PATH_PLAN}/path", codec.encode("nav_msgs/msg/Path", path_msg), t0)
    return d


def make_take(
    folder: Path, name: str = "pick", demo: str = "pick-place", seconds: float = 12.0, seed: int = 1, **derived
) -> Path:
    """A synthetic take and its :func:`make_derived` file (``derived``: its keywords)."""
    path = folder / f"{name}.mcap"
    write_synthetic(path, demo, seed=seed, duration_s=seconds)
    make_derived(path, **derived)
    return path


def verify(rrd: Path) -> None:
    proc = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def read_rrd(rrd: Path):
    """(recordings, blueprints, {entity: {timeline: rows}}, {entity: [temporal chunks]})."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    recs, bps = reader.recordings(), reader.blueprints()
    rows: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    chunks: dict[str, list] = defaultdict(list)
    for c in reader.stream(store=recs[0]):
        if c.is_static:
            rows[c.entity_path]["static"] += c.num_rows
        else:
            for tl in c.timeline_names:
                rows[c.entity_path][tl] += c.num_rows
            chunks[c.entity_path].append(c.to_record_batch())
    return recs, bps, rows, chunks


CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@contextmanager
def headless_chromium(user_data_dir: Path, width: int = 1400, height: int = 1000):
    """A selenium driver of Debian's headless Chromium with a new, empty user-data folder,
    logging the console and the network (read them with :func:`page_problems`)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    user_data_dir.mkdir(parents=True, exist_ok=False)
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    flags = (
        *CHROMIUM_FLAGS,
        "--hide-scrollbars",
        f"--user-data-dir={user_data_dir}",
        f"--window-size={width},{height}",
    )
    for flag in flags:
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def open_page(driver, path: Path) -> None:
    """Navigate to a local file after dropping what the browser logged before (its own start page)."""
    driver.get_log("browser"), driver.get_log("performance")
    driver.get(Path(path).resolve().as_uri())


def page_problems(driver, path: Path) -> list[str]:
    """Console errors, and every request the page made but loading itself, or that failed,
    since :func:`open_page` (requests of the browser's own start page are told apart by the
    document that made them)."""
    problems = [f"console {e['level']}: {e['message']}" for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    page = Path(path).resolve().as_uri()
    ours: dict[str, str] = {}
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        params = msg["params"]
        if msg["method"] == "Network.requestWillBeSent":
            url = params["request"]["url"]
            if params.get("documentURL") == page or url == page:
                ours[params["requestId"]] = url
                if url != page and not url.startswith(("data:", "blob:")):
                    problems.append(f"request to {url}")
        elif msg["method"] == "Network.loadingFailed" and params["requestId"] in ours:
            problems.append(f"request for {ours[params['requestId']]} failed: {params.get('errorText')}")
    return problems


def drawn_fraction(png: bytes, threshold: int = 250) -> float:
    """Fraction of a screenshot's pixels darker than ``threshold`` (0-255 luminance): a blank,
    white element has ~0, a drawn plot (axes, grid, lines, grey plot area) much more."""
    import io

    from PIL import Image

    grey = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
    return float((grey < threshold).mean())


# --- fuzzing: settings, digests, rewritten files, every reader of untrusted files -----------

# The hypothesis profile (tests/conftest.py): "ci" (fixed seeds) or "long" (random, 40x as many).
FUZZ_PROFILE = os.environ.get("DEMOREEL_FUZZ", "ci")
LONG_FACTOR = 40


def fuzz_settings(examples: int) -> settings:
    """A fuzz test's settings: ``examples`` cases in CI, ``LONG_FACTOR`` times as many in the
    long run (the rest comes from the loaded profile)."""
    return settings(max_examples=examples * (LONG_FACTOR if FUZZ_PROFILE == "long" else 1))


# Values a float field can be made to hold that a stage may not expect.
INTERESTING_FLOATS = [math.nan, math.inf, -math.inf, 1e300, -1e39, 0.0, -0.0, 5e-324, 1e9, 4.0, -3.5]


@hs.composite
def mutated(draw, payloads: list[bytes]) -> bytes:
    """A real payload with a few typed changes: a bit, a float64, a uint32 length or count, a
    cut, an extension; or random bytes."""
    if not payloads or draw(hs.integers(0, 9)) == 0:
        return draw(hs.binary(max_size=300))
    data = bytearray(draw(hs.sampled_from(payloads)))
    for _ in range(draw(hs.integers(0, 3))):
        kind = draw(hs.sampled_from(["bit", "f64", "u32", "cut", "grow"]))
        at = draw(hs.integers(0, max(len(data) - 1, 0)))
        if kind == "bit" and data:
            data[at] ^= 1 << draw(hs.integers(0, 7))
        elif kind == "f64" and len(data) >= 12:
            o = 4 + 8 * (at // 8 % ((len(data) - 4) // 8))
            data[o : o + 8] = struct.pack("<d", draw(hs.sampled_from(INTERESTING_FLOATS)))
        elif kind == "u32" and len(data) >= 8:
            o = 4 + 4 * (at // 4 % ((len(data) - 4) // 4))
            data[o : o + 4] = struct.pack("<I", draw(hs.sampled_from([0, 1, 3, 7, 25, 1000, 2**31, 2**32 - 1])))
        elif kind == "cut":
            del data[at:]
        elif kind == "grow":
            data += draw(hs.binary(min_size=1, max_size=40))
    return bytes(data)


# JSON documents of every kind, small: metadata values and config files are made of them
JSON_VALUES = hs.recursive(
    hs.none() | hs.booleans() | hs.integers() | hs.floats() | hs.text(max_size=8),
    lambda inner: hs.lists(inner, max_size=4) | hs.dictionaries(hs.text(max_size=6), inner, max_size=4),
    max_leaves=12,
)


def digests(*paths: Path) -> dict[str, str]:
    """sha256 of every file at or under ``paths`` (hidden ones included): equal before and
    after a command means it changed no input and left nothing behind there."""
    out = {}
    for root in map(Path, paths):
        for p in [root] if root.is_file() else sorted(q for q in root.rglob("*") if q.is_file()):
            out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def rewrite_mcap(
    contents: McapContents,
    out: Path,
    *,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    payloads: Mapping[str, Sequence[bytes]] | None = None,
    chunk_size: int = CHUNK_SIZE,
) -> Path:
    """``contents`` (a file as read) written again to ``out`` by demoreel's own writer, so every
    CRC holds, with its metadata records replaced by ``metadata`` and the messages of the
    topics in ``payloads`` by those payloads (log times reused, the last repeated)."""
    with McapWriter(out, chunk_size=chunk_size) as w:
        for name, record in (contents.metadata if metadata is None else metadata).items():
            w.add_metadata(name, dict(record))
        for topic, ch in contents.channels.items():
            w.add_channel(topic, ch.typename, ch.definition)
            data = list((payloads or {}).get(topic, ch.payloads))
            last = int(ch.log_time_ns[-1]) if len(ch.log_time_ns) else 0
            times = list(ch.log_time_ns[: len(data)]) + [last] * max(len(data) - len(ch.log_time_ns), 0)
            w.write_many(topic, data, times)
    return out


def record_offsets(path: Path) -> tuple[list[int], list[int]]:
    """(where every top-level record starts, where every chunk starts) in an MCAP file, found
    by walking the records' own framing (opcode, length) from the magic to the footer."""
    buf = Path(path).read_bytes()
    pos, starts, chunks = 8, [], []
    while pos + 9 <= len(buf):
        op, (length,) = buf[pos], struct.unpack_from("<Q", buf, pos + 1)
        starts.append(pos)
        if op == Opcode.CHUNK:
            chunks.append(pos)
        if op == Opcode.FOOTER:
            break
        pos += 9 + length
    return starts, chunks


def untrusted_readers(
    take: Path, derived: Path, work: Path, broken: Sequence[str] = ("take", "derived")
) -> dict[str, Callable[[], object]]:
    """Every library function that reads a take or a derived file someone else may have
    written, each as a call on ``take`` and ``derived``; what they write goes into ``work``.
    Only those that read a file named in ``broken`` (``"take"``, ``"derived"``): the others
    would only read the intact one again."""
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.derived.file import read_derived, read_plan_status, read_provenance
    from demoreel.pipeline.derived.provenance import is_up_to_date
    from demoreel.pipeline.dmp.export import export_baxter_csv
    from demoreel.pipeline.dmp.stage import derived_config, require_models
    from demoreel.pipeline.summary import summarize
    from demoreel.recorder.info import format_info, take_info
    from demoreel.recorder.recover import recover
    from demoreel.replay.frame import format_report, frame_report
    from demoreel.replay.report.write import write_report
    from demoreel.replay.take_view import load_view
    from demoreel.schemas.outputs import file_kind
    from demoreel.schemas.reader import read_mcap, stream_records

    config = load_config(preset="pick-place")
    n = iter(range(10**9))  # a new output name for each call

    def recovered() -> None:
        out = work / f"recovered-{next(n)}.mcap"
        recover(take, out)
        format_info(take_info(out))

    def exported() -> None:
        for name in sorted(read_derived(derived).dmp_plans or {})[:1]:  # one: each reads the file again
            export_baxter_csv(derived, name, work / f"{name}-{next(n)}.csv")

    def inspected() -> None:
        view = load_view(take, derived)
        for at_s in (0.0, 0.7, float(view.time_s[-1])):
            format_report(frame_report(view, at_s))

    def planned() -> None:
        d = read_derived(derived)
        require_models(d)
        derived_config(d)

    t, d, both = {"take"}, {"derived"}, {"take", "derived"}
    readers = {
        "read_mcap": (t, lambda: read_mcap(take)),
        "read_mcap metadata": (d, lambda: read_mcap(derived, topics=[])),
        "read_take": (t, lambda: read_take(take)),
        "info take": (t, lambda: format_info(take_info(take))),
        "info derived": (d, lambda: format_info(take_info(derived))),
        "file_kind": (both, lambda: (file_kind(take), file_kind(derived))),
        "stream_records": (t, lambda: stream_records(take)),
        "recover": (t, recovered),
        "read_derived": (d, lambda: read_derived(derived)),
        "read_plan_status": (d, lambda: read_plan_status(derived)),
        "provenance": (d, lambda: (read_provenance(derived), is_up_to_date(take, derived, config))),
        "inspect": (both, inspected),
        "plan": (d, planned),
        "summarize": (both, lambda: summarize(read_take(take), read_derived(derived), config)),
        "export": (d, exported),
        "report": (both, lambda: write_report(work / f"report-{next(n)}.html", [(take, derived)], config.report)),
    }
    return {name: read for name, (reads, read) in readers.items() if reads & set(broken)}


def read_or_refused(readers: Mapping[str, Callable[[], object]]) -> dict[str, str | None]:
    """Call every reader: each returns, or raises an ``InputError`` of one short line that
    names a file; any other exception propagates (the fuzz test fails on it). Returns each
    reader's error line, None where it read the file."""
    out: dict[str, str | None] = {}
    for name, read in readers.items():
        try:
            read()
            out[name] = None
        except InputError as err:
            line = str(err)
            assert "\n" not in line and len(line) < 600 and err.path, (name, line)
            out[name] = line
    return out
