"""BVH import on real motion capture files (tests/data/bvh, from bvhtoolbox's sdist): forward
kinematics against an independent one, the maps, units, the hand from the wrist, errors."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_cli
from scipy.spatial.transform import Rotation

from demoreel.recorder.importers import bvh
from demoreel.recorder.importers.formats import guess_format, import_take
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS, NOT_TRACKED, TRACKED
from demoreel.schemas.take import read_take

DATA = Path(__file__).resolve().parents[2] / "data" / "bvh"
MOCAPBANK, MIXAMO = DATA / "test_mocapbank.bvh", DATA / "test_freebvh.bvh"


def independent_fk(path: Path) -> dict[str, np.ndarray]:
    """Joint positions (N, 3) per joint name, file units: a recursive reading of the text and
    scipy's intrinsic Euler rotations, frame by frame (nothing shared with the importer)."""
    words = path.read_text().split()
    joints: list[tuple[str, int, np.ndarray, list[str]]] = []
    stack: list[int] = []
    i = 1  # after HIERARCHY
    while words[i] != "MOTION":
        w = words[i]
        if w in ("ROOT", "JOINT", "End"):
            name = words[i + 1] if w != "End" else joints[stack[-1]][0] + "/End"
            assert words[i + 2] == "{" and words[i + 3] == "OFFSET"
            offset = np.array(words[i + 4 : i + 7], float)
            i += 7
            chans: list[str] = []
            if words[i] == "CHANNELS":
                chans = words[i + 2 : i + 2 + int(words[i + 1])]
                i += 2 + len(chans)
            joints.append((name, stack[-1] if stack else -1, offset, chans))
            stack.append(len(joints) - 1)
        elif w == "}":
            stack.pop()
            i += 1
        else:
            raise AssertionError(w)
    n = int(words[i + 2])
    values = np.array(words[i + 6 :], float).reshape(n, -1)
    out = {name: np.zeros((n, 3)) for name, *_ in joints}
    for f in range(n):
        col = 0
        world: list[tuple[np.ndarray, Rotation]] = []
        for name, parent, offset, chans in joints:
            t = offset.copy()
            order, angles = "", []
            for c in chans:
                v = values[f, col]
                col += 1
                if c.endswith("position"):
                    t["XYZ".index(c[0])] += v
                else:
                    order += c[0]
                    angles.append(v)
            local = Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
            if parent < 0:
                p, r = t, local
            else:
                pp, pr = world[parent]
                p, r = pp + pr.apply(t), pr * local
            world.append((p, r))
            out[name][f] = p
    return out


@pytest.mark.parametrize("path", [MOCAPBANK, MIXAMO])
def test_forward_kinematics_matches_an_independent_one(path):
    b = bvh.read_bvh(path)
    pos, rot = bvh.forward_kinematics(b)
    ref = independent_fk(path)
    assert set(ref) == {j.name for j in b.joints}
    for i, j in enumerate(b.joints):
        np.testing.assert_allclose(pos[:, i], ref[j.name], atol=1e-9, err_msg=j.name)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-9)
    assert b.frame_time_s == pytest.approx(0.033333 if path == MOCAPBANK else 0.0333333)


def test_real_files_import_with_their_naming_units_and_frame_time(tmp_path):
    assert guess_format(MOCAPBANK) == "bvh"
    got = bvh.read_bvh_take(MOCAPBANK)
    assert got.map.name == "biovision" and got.unit == ("cm", 0.01)  # guessed from the arm's length
    fr = got.frames
    assert len(fr) == 455
    np.testing.assert_array_equal(fr.stamp_ns[:3], [0, 33_333_000, 66_666_000])
    # the skeleton ends at the wrist: hand and thumb come from the wrist's own rotation
    assert got.joints["HandRight"] == "from RightWrist's rotation" == got.joints["ThumbRight"]
    k = {n: i for i, n in enumerate(KINECT_V2_JOINTS)}
    w, h, t = (fr.positions[:, k[j]].astype(np.float64) for j in ("WristRight", "HandRight", "ThumbRight"))
    np.testing.assert_allclose(np.linalg.norm(h - w, axis=1), bvh.HAND_LENGTH_M, atol=1e-5)
    cos = ((h - w) * (t - w)).sum(1) / np.linalg.norm(h - w, axis=1) / np.linalg.norm(t - w, axis=1)
    assert cos.max() < 0.95  # the cleaning's cosine filter keeps every record
    # metres: bone lengths are the file's (rigid: the heading turn and the shift keep them)
    b = bvh.read_bvh(MOCAPBANK)
    elbow = b.joints[b.index("RightWrist")].offset
    np.testing.assert_allclose(
        np.linalg.norm(w - fr.positions[:, k["ElbowRight"]], axis=1), 0.01 * np.linalg.norm(elbow), atol=1e-5
    )
    # joints the naming lacks are NotTracked without a position
    assert (fr.tracking_state[:, k["HandTipRight"]] == NOT_TRACKED).all() and np.isnan(
        fr.positions[:, k["HandTipRight"]]
    ).all()
    assert (fr.tracking_state[:, k["WristRight"]] == TRACKED).all()
    # faces the camera at the first frame: the right shoulder on the camera's +x side, the hips at 2.5 m
    assert fr.positions[0, k["ShoulderRight"], 0] > fr.positions[0, k["ShoulderLeft"], 0]
    np.testing.assert_allclose(fr.positions[0, k["SpineBase"]], [0, 0, bvh.DISTANCE_M], atol=1e-6)


def test_a_skeleton_with_hands_uses_its_own_hand_and_thumb():
    got = bvh.read_bvh_take(MIXAMO)
    assert got.map.name == "mixamo" and got.joints["ThumbRight"] == "mixamorig:RightHandThumb2"
    ref = independent_fk(MIXAMO)
    k = {n: i for i, n in enumerate(KINECT_V2_JOINTS)}
    fr = got.frames.positions.astype(np.float64)
    # distances between mapped joints are the file's, in metres
    for a, b_ in (("WristRight", "ThumbRight"), ("ShoulderRight", "HandRight"), ("SpineBase", "Head")):
        ja, jb = got.joints[a], got.joints[b_]
        np.testing.assert_allclose(
            np.linalg.norm(fr[:, k[a]] - fr[:, k[b_]], axis=1),
            0.01 * np.linalg.norm(ref[ja] - ref[jb], axis=1),
            atol=2e-5,
        )


def test_take_records_the_files_sha256_and_the_map(tmp_path):
    import hashlib

    out, imported = import_take(MOCAPBANK, tmp_path / "m.mcap", label="dance")
    frames = imported.frames
    take = read_take(out)
    rec = take.metadata["import"]
    assert rec["sha256"] == hashlib.sha256(MOCAPBANK.read_bytes()).hexdigest()
    assert rec["map"] == "biovision" and rec["unit"] == "cm" and float(rec["unit_m"]) == 0.01
    assert json.loads(rec["joints"])["ElbowRight"] == "RightElbow"
    assert take.meta.frame_rate == 30.0 and take.meta.device == "bvh" and take.meta.label == "dance"
    np.testing.assert_array_equal(take.skeleton.positions, frames.positions)


def test_a_users_toml_map_and_scale(tmp_path):
    m = tmp_path / "lab.toml"
    m.write_text(
        'name = "lab"\nunit_m = 0.02\n[joints]\nSpineBase = "Hips"\nShoulderRight = "RightShoulder"\n'
        'ElbowRight = "RightElbow"\nWristRight = "RightWrist"\n'
    )
    lab = bvh.load_map(m)
    got = bvh.read_bvh_take(MOCAPBANK, lab)
    assert got.unit == ("lab", 0.02) and set(got.joints) == {
        "SpineBase",
        "ShoulderRight",
        "ElbowRight",
        "WristRight",
        "HandRight",
        "ThumbRight",
    }
    assert bvh.read_bvh_take(MOCAPBANK, lab, scale=0.01).unit == ("scale", 0.01)
    bad = tmp_path / "bad.toml"
    bad.write_text('[joints]\nWristRite = "RightWrist"\n')
    with pytest.raises(InputError, match=r"joints\.WristRite: is not a Kinect v2 joint"):
        bvh.load_map(bad)


def test_a_joint_the_map_needs_and_the_file_lacks_is_one_line(tmp_path):
    cmu = tmp_path / "c.mcap"
    proc = run_cli("import", MOCAPBANK, "-o", cmu, "--map", "cmu")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and not cmu.exists()
    assert (
        "map cmu needs the joint(s) ShoulderRight (RightArm), ElbowRight (RightForeArm), WristRight (RightHand)"
        in proc.stderr
    )


@pytest.mark.parametrize(
    "edit, where, what",
    [
        (lambda t: re.sub(r"Frames:\s+455", "Frames: 456", t), "line 118", "declares 456 frames but has 455"),
        (lambda t: re.sub(r"Frame Time:\s+0.033333", "Frame Time: 0", t), "line 119", "Frame Time must be in"),
        (
            lambda t: t.replace("Zrotation Xrotation Yrotation", "Zrotation Wrotation Yrotation", 1),
            "line 5",
            "unknown channel",
        ),
        (lambda t: t.replace("HIERARCHY", "HIERARCH"), "line 1", "not a BVH file"),
        (lambda t: t[: t.index("MOTION")], "line", "no MOTION section"),
    ],
)
def test_bad_files_name_their_line(tmp_path, edit, where, what):
    p = tmp_path / "bad.bvh"
    p.write_bytes(edit(MOCAPBANK.read_bytes().decode()).encode())  # its CRLF line ends kept
    with pytest.raises(InputError) as err:
        bvh.read_bvh_take(p)
    assert err.value.where.startswith(where) and what in err.value.what


def test_unit_guess_picks_the_unit_that_gives_a_persons_arm():
    b = bvh.read_bvh(MOCAPBANK)
    pos, _ = bvh.forward_kinematics(b)
    m = bvh.MAPS["biovision"]
    assert bvh.guess_unit(b, pos, m) == ("cm", 0.01)
    assert bvh.guess_unit(b, pos * 0.01, m)[0] == "m"
    assert bvh.guess_unit(b, pos / 2.54, m)[0] == "inch"
    assert math.isclose(bvh.UNITS["cmu"], 0.056444, rel_tol=1e-4)


@pytest.mark.slow
def test_a_real_bvh_take_goes_through_process_report_and_plan(tmp_path):
    take = tmp_path / "mocap.mcap"
    run_cli("import", MOCAPBANK, "-o", take, "--label", "mocap", check=True)
    proc = run_cli("process", take, "--preset", "pour", check=True)
    assert "31/31 poses solved" in proc.stdout + proc.stderr
    run_cli("report", take, "-o", tmp_path / "r.html", check=True)
    assert (tmp_path / "r.html").stat().st_size > 100_000
    plan = run_cli("plan", tmp_path / "mocap.derived.mcap", "--name", "left", "--goal-offset", "0,0.10,0", check=True)
    assert "plan left (joint): ok" in plan.stdout + plan.stderr
