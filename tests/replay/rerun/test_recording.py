"""The Rerun recording: entity paths, rows per timeline, embedded blueprint, robot model.

Every .rrd made here passes ``rerun rrd verify`` and is read back with rerun's own RrdReader.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import ROOT
from helpers.derived import PATH_PLAN, PLAN, make_derived, make_take
from helpers.rerun import read_rrd, verify

from demoreel.pipeline.contents import JointStates
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.robot import baxter, kinematics
from demoreel.recorder.synthetic import write_synthetic


@pytest.fixture(scope="module")
def take(tmp_path_factory) -> Path:
    return make_take(tmp_path_factory.mktemp("replay"))


@pytest.fixture(scope="module")
def saved(take, tmp_path_factory):
    from demoreel.replay.rerun.recording import ViewOptions
    from demoreel.replay.rerun.save import save_rrd
    from demoreel.replay.take_view import load_view

    view = load_view(take)
    out = save_rrd(view, tmp_path_factory.mktemp("rrd") / "pick.rrd", ViewOptions(plan=PLAN))
    return view, out, read_rrd(out)


def test_rrd_verifies_and_embeds_the_blueprint(saved):
    _view, out, (recs, bps, _rows, _) = saved
    verify(out)
    assert len(recs) == 1 and recs[0].application_id == "demoreel"
    assert len(bps) == 1 and bps[0].application_id == "demoreel"  # the default blueprint travels in the file
    assert not list(out.parent.glob(".*tmp*"))


def test_entities_and_rows_per_timeline(saved):
    view, _, (_, _, rows, _) = saved
    n = len(view.take.skeleton)
    d = view.derived
    for e in ("/skeleton/joints", "/skeleton/bones", "/skeleton/right_hand", "/skeleton/discarded"):
        assert rows[e]["time"] == n and rows[e]["frame"] == n, e
    for axis in "xyz":
        assert rows[f"/series/wrist/{axis}/raw"]["frame"] == n
        assert rows[f"/series/wrist/{axis}/kept"]["time"] == int((view.verdict == 0).sum())
        assert rows[f"/series/wrist/{axis}/clean"]["time"] == len(d.pose)
        assert "frame" not in rows[f"/series/wrist/{axis}/clean"]  # 2 Hz data is on `time` and `window`
        assert rows[f"/series/wrist/{axis}/clean"]["window"] == len(d.pose)
        assert rows[f"/series/wrist/{axis}/truth"]["frame"] == n  # synthetic truth: one per frame
    assert rows["/clean/pose"]["time"] == len(d.pose) == rows["/clean/pose/trail"]["time"]
    assert rows["/clean/pose"]["window"] == len(d.pose)
    for j in baxter.RIGHT_ARM_JOINTS:
        assert rows[f"/robot/joints/{j}"]["time"] == len(d.ik_joint_states) == rows[f"/robot/joints/{j}"]["window"]
        assert rows[f"/series/joints/{j}/ik"]["time"] == len(d.ik_joint_states)
        for plan in (PLAN, PATH_PLAN):
            assert rows[f"/series/joints/{j}/plan/{plan}"]["time"] == 61
        assert rows[f"/plan_arm/joints/{j}"]["time"] == 61  # the ghost follows --plan
    assert rows[f"/plan/{PLAN}/path"]["static"] == 1 and rows[f"/plan/{PLAN}/tip"]["time"] == 61
    assert rows["/series/windows/discarded_fraction"]["time"] == len(d.windows)
    assert rows["/series/windows/range_cm/thumb/z"]["time"] == len(d.windows)
    assert rows["/series/windows/discarded_fraction"]["window"] == len(d.windows)
    assert rows["/series/ik/position_residual_mm"]["time"] == len(d.ik_status)
    assert rows["/summary"]["static"] == 1
    arm = [e for e in rows if e.startswith("/robot/baxter/visual_geometries/right_")]
    assert any("right_upper_shoulder" in e for e in arm) and any("right_wrist" in e for e in arm)
    assert not any("collision_geometries" in e for e in rows)  # dropped from the converted URDF
    # the log-time timeline is off: `time`, `frame` and `window` are the only timelines
    assert {tl for r in rows.values() for tl in r} == {"static", "time", "frame", "window"}


def _column(chunks, name: str) -> np.ndarray:
    """One column over a list of record batches: numbers as an array, lists as an object
    array of Python lists (one per row)."""
    import pyarrow as pa

    if pa.types.is_list(chunks[0].column(name).type):
        rows = [row for rb in chunks for row in rb.column(name).to_pylist()]
        out = np.empty(len(rows), object)
        for i, row in enumerate(rows):
            out[i] = row
        return out
    return np.concatenate([rb.column(name).to_numpy(zero_copy_only=False) for rb in chunks])


def test_times_are_seconds_since_the_take_start(saved):
    view, _, (_, _, _, chunks) = saved
    t = np.sort(_column(chunks["/skeleton/joints"], "time").astype(np.int64))
    assert t[0] == 0
    np.testing.assert_allclose(t / 1e9, view.time_s, atol=1e-9)
    f = np.sort(_column(chunks["/skeleton/joints"], "frame").astype(np.int64))
    np.testing.assert_array_equal(f, np.arange(len(view.time_s)))
    # a window's pose is stamped at its centre, t0 + (k + 1/2) * 0.5 s
    tp = np.sort(_column(chunks["/clean/pose"], "time").astype(np.int64))
    np.testing.assert_allclose(tp[:3] / 1e9, [0.25, 0.75, 1.25], atol=1e-9)
    # the plan starts at its header stamp, 2 s into the take
    tq = np.sort(_column(chunks[f"/series/joints/right_s0/plan/{PLAN}"], "time").astype(np.int64))
    assert tq[0] == 2 * 10**9 and tq[-1] == 8 * 10**9


def test_skeleton_rows_hold_every_joint_and_discards_are_marked(saved):
    view, _, (_, _, _, chunks) = saved
    pts = _column(chunks["/skeleton/joints"], "Points3D:positions")
    assert {len(p) for p in pts} == {25}
    times = _column(chunks["/skeleton/discarded"], "time").astype(np.int64)
    marks = _column(chunks["/skeleton/discarded"], "Points3D:positions")
    order = np.argsort(times)
    dropped = np.array([len(m) for m in marks])[order]
    np.testing.assert_array_equal(dropped, (view.verdict != 0).astype(int))
    assert 0 < dropped.sum() < len(dropped)  # the kinect noise model makes the filter work
    # a discarded record's ring sits on the hand, in the person frame (robot axes, SpineBase origin)
    hand = view.skeleton_robot_m[:, view.take.joint_index("HandRight")]
    first = int(np.flatnonzero(dropped)[0])
    np.testing.assert_allclose(np.array(marks[order][first][0]), hand[first], atol=1e-5)


def test_joint_transforms_follow_the_urdf(saved):
    view, _, (_, _, _, chunks) = saved
    js = view.derived.ik_joint_states
    rb = chunks["/robot/joints/right_s0"]
    t = _column(rb, "time").astype(np.int64)
    q = np.array([x[0] for x in _column(rb, "Transform3D:quaternion")])[np.argsort(t)]
    tr = np.array([x[0] for x in _column(rb, "Transform3D:translation")])
    # right_s0 turns about z after the URDF origin (0.055695, 0, 0.011038), rpy 0
    s0 = js.position[:, 0]
    np.testing.assert_allclose(q, np.stack([0 * s0, 0 * s0, np.sin(s0 / 2), np.cos(s0 / 2)], 1), atol=1e-6)
    np.testing.assert_allclose(tr, np.tile([0.055695, 0, 0.011038], (len(tr), 1)), atol=1e-6)
    parent = _column(rb, "Transform3D:parent_frame")
    child = _column(rb, "Transform3D:child_frame")
    assert {p[0] for p in parent} == {"right_arm_mount"} and {c[0] for c in child} == {"right_upper_shoulder"}


def test_plan_path_channel_reads_with_rosbags(take):
    """The ``/dmp/plan/NAME/path`` contract is plain ROS 2: an independent reader decodes it."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([derived_path_for(take)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        conns = [c for c in reader.connections if c.topic == f"/dmp/plan/{PATH_PLAN}/path"]
        assert [c.msgtype for c in conns] == ["nav_msgs/msg/Path"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(msgs) == 1 and len(msgs[0].poses) == 61 and msgs[0].header.frame_id == "base"


def test_plan_path_from_the_file_or_forward_kinematics(saved):
    view, _, (_, _, _, chunks) = saved
    assert set(view.plan_paths) == {PATH_PLAN}
    path = view.plan_paths[PATH_PLAN]
    assert len(path) == 61 and path.frame_id == "base"
    # the stored path is the FK lifted 10 cm: the replay shows the stored one, not its own FK
    chain = kinematics.baxter_right_arm("right_gripper")
    plan = view.derived.dmp_plans[PATH_PLAN]
    xyz, _ = kinematics.forward_kinematics(chain, plan.positions)
    np.testing.assert_allclose(path.position, xyz + [0, 0, 0.1], atol=1e-9)
    tip = np.array([x[0] for x in _column(chunks[f"/plan/{PATH_PLAN}/tip"], "Points3D:positions")])
    np.testing.assert_allclose(np.sort(tip[:, 2]), np.sort(xyz[:, 2] + 0.1), atol=1e-5)
    # the other plan has no path channel: its tip is the FK of its (reordered) joints
    p2 = view.derived.dmp_plans[PLAN]
    q2 = p2.positions[:, [p2.joint_names.index(j) for j in baxter.RIGHT_ARM_JOINTS]]
    xyz2, _ = kinematics.forward_kinematics(chain, q2)
    t2 = _column(chunks[f"/plan/{PLAN}/tip"], "time").astype(np.int64)
    tip2 = np.array([x[0] for x in _column(chunks[f"/plan/{PLAN}/tip"], "Points3D:positions")])[np.argsort(t2)]
    np.testing.assert_allclose(tip2, xyz2, atol=1e-5)


def test_summary_reports_take_accuracy_and_ik(saved):
    from demoreel.pipeline.clean.accuracy import accuracy
    from demoreel.replay.rerun.panel import summary_markdown

    view = saved[0]
    text = summary_markdown(view)
    acc = accuracy(view.derived.pose, view.take.ground_truth, (0.0, 0.0, 0.0))
    assert 0 < acc.position_rmse_cm < 5
    assert "pick-place" in text and f"position RMSE {acc.position_rmse_cm:.2f} cm" in text
    n_ok = int(view.derived.ik_status.success.sum())
    assert f"{n_ok}/{len(view.derived.ik_status)} poses solved" in text and "unreachable" in text


def glb_vertices(path) -> int:
    """The vertices a GLB's meshes hold, from its JSON chunk (glTF 2.0's binary container)."""
    data = path.read_bytes()
    assert data[:4] == b"glTF" and int.from_bytes(data[8:12], "little") == len(data), path
    doc = json.loads(data[20 : 20 + int.from_bytes(data[12:16], "little")])
    accessors = doc["accessors"]
    return sum(accessors[p["attributes"]["POSITION"]]["count"] for m in doc["meshes"] for p in m["primitives"])


def test_robot_assets_are_glb_cached_outside_the_repo(tmp_path, monkeypatch):
    import xml.etree.ElementTree as ET

    from demoreel.replay.rerun import robot

    monkeypatch.setenv("DEMOREEL_CACHE", str(tmp_path / "cache"))
    assets = robot.robot_assets()
    assert assets.urdf.is_relative_to(tmp_path) and not assets.urdf.is_relative_to(ROOT)
    root = ET.parse(assets.urdf).getroot()
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(f.endswith(".glb") for f in meshes)
    assert not list(root.iter("collision"))
    for f in set(meshes):
        assert glb_vertices(assets.urdf.parent / f) > 100, f
    # decimated for display: the robot's meshes a recording embeds, well under the stock 22 MB
    assert sum(p.stat().st_size for p in assets.urdf.parent.rglob("*.glb")) < 2.5e6
    ghost = ET.parse(assets.ghost_urdf).getroot()
    links = {link.get("name") for link in ghost.iter("link")}
    assert set(baxter.RIGHT_ARM_JOINTS) <= {j.get("name") for j in ghost.iter("joint")}
    assert not any(name.startswith("left_") for name in links)
    # a second call reuses the cache
    stamp = (tmp_path / "cache" / "baxter_glb" / "stamp.json").stat().st_mtime_ns
    robot.robot_assets()
    assert (tmp_path / "cache" / "baxter_glb" / "stamp.json").stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_view_save_from_the_cli(take, tmp_path, cli):
    out = tmp_path / "one.rrd"
    proc = cli("view", take, "--save", out, "--plan", PLAN)
    assert proc.returncode == 0, proc.stderr
    assert f"rerun {out}" in proc.stdout
    verify(out)


@pytest.mark.slow
def test_view_a_folder_makes_one_recording_per_take(take, tmp_path, cli):
    folder = tmp_path / "session"
    folder.mkdir()
    for name, demo in (("a", "pick-place"), ("b", "pour")):
        write_synthetic(folder / f"{name}.mcap", demo, seed=2, duration_s=4.0)  # no derived file: skeleton only
    proc = cli("view", folder, "--save", tmp_path / "rrds")
    assert proc.returncode == 0, proc.stderr
    ids = set()
    for name in ("a", "b"):
        rrd = tmp_path / "rrds" / f"{name}.rrd"
        verify(rrd)
        recs, bps, rows, _ = read_rrd(rrd)
        ids.add(recs[0].recording_id)
        assert "/skeleton/joints" in rows and "/clean/pose" not in rows and bps
    assert len(ids) == 2


@pytest.mark.slow
def test_view_a_folder_saved_as_one_rrd_holds_every_take_as_its_own_recording(tmp_path, cli):
    from rerun.chunk import RrdReader

    folder = tmp_path / "session"
    folder.mkdir()
    for name, demo in (("a", "pick-place"), ("b", "pour")):
        write_synthetic(folder / f"{name}.mcap", demo, seed=2, duration_s=4.0)
    one = tmp_path / "session.rrd"
    proc = cli("view", folder, "--save", one)
    assert proc.returncode == 0, proc.stderr
    assert one.is_file() and "2 recordings" in proc.stdout  # a file, not a folder named session.rrd
    verify(one)
    reader = RrdReader(one)
    recs = reader.recordings()
    assert len({r.recording_id for r in recs}) == 2 and len(reader.blueprints()) >= 1
    for rec in recs:  # each take's skeleton in its own recording
        assert any(c.entity_path == "/skeleton/joints" for c in reader.stream(store=rec))


@pytest.mark.parametrize(
    "args, message",
    [
        (["missing.mcap", "--save", "x.rrd"], "missing.mcap: no such file"),
        (["TAKE", "--save", "x.rrd", "--plan", "nope"], "/dmp/plan/nope: no such plan (plans: goal_left, with_path)"),
        (["TAKE", "--derived", "TAKE", "--save", "x.rrd"], "not a derived file"),
    ],
)
def test_view_bad_input_is_one_line(take, tmp_path, cli, args, message):
    args = [str(take) if a == "TAKE" else a for a in args]
    proc = cli("view", *args, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("demoreel: ") and message in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "x.rrd").exists()


@pytest.mark.slow
def test_joint_states_without_an_arm_joint_are_bad_input(tmp_path, cli):
    import dataclasses

    from demoreel.pipeline.derived.file import read_derived, write_derived

    take = make_take(tmp_path, seconds=3.0)
    d = read_derived(derived_path_for(take))
    js = d.ik_joint_states
    d = dataclasses.replace(
        d, ik_joint_states=JointStates(js.stamp_ns, js.name[:6], np.ascontiguousarray(js.position[:, :6]))
    )
    write_derived(tmp_path / "six.derived.mcap", d)
    proc = cli("view", take, "--derived", tmp_path / "six.derived.mcap", "--save", tmp_path / "x.rrd")
    assert proc.returncode == 2, proc.stderr
    assert (
        proc.stderr.strip()
        == f"demoreel: {tmp_path / 'six.derived.mcap'}:/ik/joint_states: not Baxter's right-arm joints: lacks right_w2"
    )
    assert not (tmp_path / "x.rrd").exists() and not list(tmp_path.glob(".x.rrd*"))


def test_rerun_joint_transforms_compose_to_the_ik_forward_kinematics():
    """The arm Rerun draws from the joint transforms puts the gripper where pipeline.kinematics
    (the IK's own float64 FK) says: same URDF semantics on both sides."""
    import rerun as rr
    from scipy.spatial.transform import Rotation

    from demoreel.replay.rerun import robot

    tree = rr.urdf.UrdfTree.from_file_path(robot.robot_assets().urdf)
    by_child = {j.child_link: j for j in tree.joints()}
    chain, link = [], "right_gripper"
    while link != "base":
        chain.append(by_child[link])
        link = by_child[link].parent_link
    chain.reverse()
    rng = np.random.default_rng(3)
    lo, hi = baxter.RIGHT_ARM_LIMITS_RAD.T
    q = rng.uniform(lo, hi, (20, 7))
    fk_xyz, fk_rot = kinematics.forward_kinematics(kinematics.baxter_right_arm("right_gripper"), q)
    for m in range(len(q)):
        rot, xyz = Rotation.identity(), np.zeros(3)
        for joint in chain:
            value = (
                float(q[m, baxter.RIGHT_ARM_JOINTS.index(joint.name)]) if joint.name in baxter.RIGHT_ARM_JOINTS else 0.0
            )
            tf = joint.compute_transform(value, clamp=False)
            xyz = xyz + rot.apply(tf.translation.as_arrow_array().to_pylist()[0])
            rot = rot * Rotation.from_quat(tf.quaternion.as_arrow_array().to_pylist()[0])
        np.testing.assert_allclose(xyz, fk_xyz[m], atol=2e-5)
        np.testing.assert_allclose(rot.as_matrix(), fk_rot[m], atol=2e-5)


def test_demo_step_saves_a_recording_per_take(tmp_path):
    """The step ``demoreel demo`` ends with: an .rrd per demonstration and how to open it."""
    from demoreel.cli.demo import make_takes, save_recordings

    summary, lines = {"out": str(tmp_path), "takes": [], "steps": []}, []
    make_takes(tmp_path, summary, lines.append)
    make_derived(Path(summary["takes"][0]["path"]))  # one processed take, one not
    save_recordings(tmp_path, summary, lines.append)
    for entry in summary["takes"]:
        rrd = Path(entry["rrd"])
        assert rrd.parent == tmp_path and rrd.name == Path(entry["path"]).name.replace(".mcap", ".rrd")
        verify(rrd)
        assert any(f"rerun {rrd}" in line and "open it with" in line for line in lines)
    _, _, rows, _ = read_rrd(Path(summary["takes"][0]["rrd"]))
    assert "/plan_arm/joints/right_s0" in rows  # the processed take's first plan drives the ghost


def test_a_plan_is_shown_at_about_30_hz_with_its_ends():
    """A DMP plan integrated at 100 Hz is shown at about 30 Hz: its first and last waypoints
    kept, no gap over one interval, and its smooth curve within 0.3 mrad (0.02°) of every waypoint."""
    from demoreel.replay.rerun.recording import thinned

    t = 2.0 + 0.01 * np.arange(1301)  # 13 s from 2 s into the take
    k = thinned(t, 30.0)
    assert k[0] == 0 and k[-1] == 1300 and np.all(np.diff(k) > 0)
    assert len(k) == 391  # one per 1/30 s interval, and the last
    assert np.diff(t[k]).max() <= 1 / 30 + 0.01 + 1e-9
    q = 0.8 * np.sin(2 * np.pi * t / 13.0) + 0.3 * np.sin(2 * np.pi * t / 4.0)  # ~0.8 rad/s at most
    assert np.abs(np.interp(t, t[k], q[k]) - q).max() < 3e-4
    np.testing.assert_array_equal(thinned(t, None), np.arange(1301))
    np.testing.assert_array_equal(thinned(t[:2], 30.0), [0, 1])


def test_each_mesh_is_logged_once_per_entity_that_draws_it(saved):
    """The recording carries every visual mesh of the converted URDFs (the robot's and the
    ghost arm's) once, static, as the shipped GLB: none per time step, none twice; a gripper's
    two fingers are one mesh drawn twice."""
    import hashlib
    import xml.etree.ElementTree as ET

    from rerun.chunk import RrdReader

    from demoreel.replay.rerun import robot

    assets = robot.robot_assets()
    blobs: dict[str, list[str]] = {}
    for c in RrdReader(saved[1]).stream().filter(components="Asset3D:blob"):
        assert c.is_static, c.entity_path
        for b in c.to_record_batch().column("Asset3D:blob").to_pylist():
            blobs.setdefault(c.entity_path, []).append(hashlib.sha256(bytes(b[0])).hexdigest())
    assert all(len(v) == 1 for v in blobs.values()), {k: len(v) for k, v in blobs.items() if len(v) > 1}

    def shipped(urdf: Path) -> list[str]:
        meshes = [m.get("filename") for m in ET.parse(urdf).getroot().iterfind("link/visual/geometry/mesh")]
        return sorted(hashlib.sha256((urdf.parent / f).read_bytes()).hexdigest() for f in meshes)

    def logged(prefix: str) -> list[str]:
        return sorted(h for e, v in blobs.items() if e.startswith(prefix) for h in v)

    robot_meshes = shipped(assets.urdf)
    assert set(logged("/robot/")) == set(robot_meshes) and len(logged("/robot/")) == len(robot_meshes) - 4
    assert logged("/plan_arm/") == shipped(assets.ghost_urdf)
    for gripper in ("l_gripper", "r_gripper"):
        for part in ("finger", "finger_tip"):
            kept = f"/robot/baxter/visual_geometries/{gripper}_l_{part}/visual_0"
            assert kept in blobs and kept.replace("_l_", "_r_") not in blobs
            (poses,) = [b for b in _static(saved[1], kept) if "InstancePoses3D:translations" in b.schema.names]
            assert len(poses.column("InstancePoses3D:translations")[0].as_py()) == 2  # both fingers


def _static(rrd: Path, entity: str) -> list:
    """The static chunks of ``entity`` in the first recording of ``rrd``, as record batches."""
    from rerun.chunk import RrdReader

    stream = RrdReader(rrd).stream().filter(content=entity, is_static=True)
    return [c.to_record_batch() for c in stream if c.entity_path == entity]


def test_shared_meshes_are_rigidly_attached_twins():
    """Two links with the same mesh under one rigid parent share it, with the twin's pose in the
    keeper's frame; a twin behind a moving joint does not."""
    from demoreel.replay.rerun import robot

    def at(x: float) -> np.ndarray:
        return robot.matrix(np.array([x, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))

    parents = {"a": ("hand", at(0.1)), "b": ("hand", at(0.3)), "hand": ("arm", at(1.0)), "c": ("arm", at(2.0))}
    half_turn = robot.matrix(np.zeros(3), np.array([0.0, 0.0, 1.0, 0.0]))
    visuals = {
        "/a": robot.Visual("a", b"finger", np.eye(4)),
        "/b": robot.Visual("b", b"finger", half_turn),
        "/c": robot.Visual("c", b"finger", np.eye(4)),
    }
    shared = robot.shared_meshes(visuals, parents, moving={"hand"})
    assert list(shared) == ["/a"] and [e for e, _ in shared["/a"]] == ["/b"]
    np.testing.assert_allclose(shared["/a"][0][1], at(0.2) @ half_turn, atol=1e-12)
    rigid = robot.shared_meshes(visuals, parents, moving=set())  # nothing moves: all three are one
    assert [e for e, _ in rigid["/a"]] == ["/b", "/c"]
    np.testing.assert_allclose(rigid["/a"][1][1], at(0.9), atol=1e-12)
