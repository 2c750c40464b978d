"""Importers: Kinect CSV and NTU .skeleton files -> takes, read back by demoreel and by rosbags."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.cli import ROOT
from helpers.takes import rosbags_messages, write_csv, write_ntu

from demoreel.recorder.importers import formats as importers
from demoreel.recorder.importers import kinect_csv, ntu
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.take import read_take

J = {name: i for i, name in enumerate(KINECT_V2_JOINTS)}


def test_csv_round_trip_subset_of_joints_mixed_case(tmp_path):
    rng = np.random.default_rng(3)
    joints = ("SpineBase", "ElbowRight", "WristRight", "HandRight", "ThumbRight", "HandTipRight")
    n = 120
    positions = rng.normal(size=(n, len(joints), 3)).astype(np.float32)
    states = rng.integers(0, 3, (n, len(joints)))
    states[:, -1] = 2  # HandTipRight gets no _state column
    positions[states == 0] = np.nan  # Kinect writes NaN for joints it does not track
    stamps = 1234.5 + np.arange(n) / 30
    csv = write_csv(
        tmp_path / "take.csv",
        stamps,
        positions,
        states,
        joints,
        case=lambda s: s.upper() if "Wrist" in s else s.lower(),
        state_cols=joints[:-1],
        extra=[],
    )
    out, _ = importers.import_take(csv, tmp_path / "take.mcap", subject="ann", label="pour", take=4)
    take = read_take(out)
    idx = [J[j] for j in joints]
    sk = take.skeleton
    np.testing.assert_array_equal(sk.positions[:, idx], positions)
    np.testing.assert_array_equal(sk.tracking_state[:, idx[:-1]], states[:, :-1])
    assert (sk.tracking_state[:, J["HandTipRight"]] == 2).all()  # no _state column: Tracked
    absent = [i for i in range(25) if i not in idx]
    assert np.isnan(sk.positions[:, absent]).all() and (sk.tracking_state[:, absent] == 0).all()
    np.testing.assert_array_equal(sk.stamp_ns, np.round(stamps * 1e9).astype(np.int64))
    assert take.joint_names == KINECT_V2_JOINTS and sk.frame_id == "kinect_v2_camera"
    assert (take.meta.subject, take.meta.label, take.meta.take) == ("ann", "pour", 4)
    assert take.meta.source == "kinect-csv take.csv" and take.meta.frame_rate == pytest.approx(30, abs=1e-3)


def test_csv_time_ticks_are_exact_and_ignored_columns_pass(tmp_path):
    rng = np.random.default_rng(4)
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    ticks = 5_000_000_000_000 + np.cumsum(rng.integers(330_000, 340_000, 50))
    pos = rng.normal(size=(50, 4, 3)).astype(np.float32)
    csv = write_csv(tmp_path / "t.csv", ticks.tolist(), pos, np.full((50, 4), 2), joints, time_col="time_ticks")
    frames, _ = kinect_csv.read_kinect_csv(csv)
    np.testing.assert_array_equal(frames.stamp_ns, ticks * 100)
    np.testing.assert_array_equal(frames.positions[:, [J[j] for j in joints]], pos)


def test_synthetic_take_through_csv_equals_itself(tmp_path):
    synth = synthesize("pick-place", seed=2, duration_s=3.0)
    fr = synth.frames
    csv = write_csv(tmp_path / "s.csv", (fr.stamp_ns / 1e9).tolist(), fr.positions, fr.tracking_state)
    out, _ = importers.import_take(csv, tmp_path / "s.mcap")
    back = read_take(out).skeleton
    np.testing.assert_array_equal(back.positions, fr.positions)  # NaN where the noise dropped joints
    np.testing.assert_array_equal(back.tracking_state, fr.tracking_state)
    np.testing.assert_array_equal(back.stamp_ns, fr.stamp_ns)


def test_ntu_round_trip_body_selection_and_gaps(tmp_path):
    rng = np.random.default_rng(5)
    a, b = 72057594037931101, 72057594037931222
    per_frame = [[a]] * 5 + [[b, a]] * 3 + [[b]] * 4 + [[a, b]] * 6
    path = tmp_path / "S001C002P003R002A013.skeleton"
    truth = write_ntu(path, per_frame, rng)
    for body, bid in ((0, a), (1, b)):
        frames_idx, pos, st = truth[bid]
        got, _ = ntu.read_ntu(path, body=body)
        np.testing.assert_array_equal(got.stamp_ns, frames_idx * 1_000_000_000 // 30)
        np.testing.assert_array_equal(got.positions, pos)
        np.testing.assert_array_equal(got.tracking_state, st)
        assert (got.body_id == bid).all()
    gap = np.diff(ntu.read_ntu(path)[0].stamp_ns).max()  # body 0 is absent from frames 8-11
    assert gap == 12 * 1_000_000_000 // 30 - 7 * 1_000_000_000 // 30
    out, _ = importers.import_take(path, tmp_path / "n.mcap", body=1)
    take = read_take(out)
    assert len(take.skeleton) == 13 and take.skeleton.body_id[0] == b
    assert (take.meta.subject, take.meta.label, take.meta.take) == ("P003", "A013", 2)


def test_a_csv_of_two_people_imports_one_and_counts_the_other(tmp_path):
    # the frames alternated between two body ids and were imported as one person moving
    rng = np.random.default_rng(11)
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    n = 20
    stamps = np.repeat(np.arange(n) / 30, 2)  # both bodies in every frame, at one time
    pos = rng.normal([0, 0, 2], 0.2, (2 * n, 4, 3)).astype(np.float32)
    body = np.tile([72057594037927999, 72057594037928000], n)
    csv = write_csv(tmp_path / "two.csv", stamps.tolist(), pos, np.full((2 * n, 4), 2), joints, extra=["body_id"])
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join([lines[0]] + [f"{row},{b}" for row, b in zip(lines[1:], body, strict=True)]) + "\n")
    for which, offset in ((0, 0), (1, 1)):
        out, imported = importers.import_take(csv, tmp_path / f"b{which}.mcap", body=which)
        got = read_take(out).skeleton
        assert imported.other_body_frames == n and len(got) == n
        assert (got.body_id == body[offset]).all()
        np.testing.assert_array_equal(got.positions[:, [J[j] for j in joints]], pos[offset::2])


def test_format_guess(tmp_path):
    rng = np.random.default_rng(6)
    write_ntu(tmp_path / "x.txt", [[1]] * 2, rng)
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    write_csv(tmp_path / "y.txt", [0.0, 0.1], np.zeros((2, 4, 3)), np.full((2, 4), 2), joints)
    assert importers.guess_format(tmp_path / "x.txt") == "ntu"
    assert importers.guess_format(tmp_path / "y.txt") == "kinect-csv"


def test_cli_import_guesses_format_and_rosbags_reads_every_channel(tmp_path, cli):
    rng = np.random.default_rng(7)
    truth = write_ntu(tmp_path / "a.skeleton", [[9]] * 30, rng)
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    pos = rng.normal(size=(40, 4, 3)).astype(np.float32)
    write_csv(tmp_path / "b.csv", (np.arange(40) / 30).tolist(), pos, np.full((40, 4), 1), joints)
    for src, fmt_args in ((tmp_path / "a.skeleton", []), (tmp_path / "b.csv", ["--format", "kinect-csv"])):
        out = tmp_path / (src.stem + ".mcap")
        proc = cli("import", src, "-o", out, "--subject", "bob", "--notes", "lab 2", *fmt_args, check=True)
        assert str(out) in proc.stdout and "frames" in proc.stdout
        msgs = rosbags_messages(out)
        assert set(msgs) == {"/skeleton"}
        take = read_take(out)
        assert len(msgs["/skeleton"]) == len(take.skeleton)
        m = msgs["/skeleton"][-1]
        np.testing.assert_array_equal(m.positions.reshape(25, 3), take.skeleton.positions[-1])
        assert m.layout == "kinect_v2" and m.header.frame_id == "kinect_v2_camera"
        assert take.meta.subject == "bob" and take.meta.notes == "lab 2"
    np.testing.assert_array_equal(read_take(tmp_path / "a.mcap").skeleton.positions, truth[9][1])
    back = read_take(tmp_path / "b.mcap").skeleton
    np.testing.assert_array_equal(back.positions[:, [J[j] for j in joints]], pos)
    assert (back.tracking_state[:, [J[j] for j in joints]] == 1).all()


def test_the_documented_example_csv_imports(tmp_path):
    readme = (ROOT / "docs" / "formats" / "kinect-csv.md").read_text()
    example = readme.split("```csv\n", 1)[1].split("```", 1)[0]
    (tmp_path / "ex.csv").write_text(example)
    frames, _ = kinect_csv.read_kinect_csv(tmp_path / "ex.csv")
    assert len(frames) == 2 and frames.stamp_ns[1] == 12_033_300_000
    assert frames.positions[0, J["WristRight"], 2] == np.float32(1.902)
    assert frames.tracking_state[1, J["ThumbRight"]] == 0 and np.isnan(frames.positions[1, J["ThumbRight"]]).all()
    assert frames.tracking_state[1, J["HandRight"]] == 1


def test_windows_line_endings(tmp_path):
    """Files saved on the tracker's Windows machine end lines with CR LF."""
    rng = np.random.default_rng(8)
    truth = write_ntu(tmp_path / "a.skeleton", [[1], [1, 2], [2]], rng)
    joints = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
    pos = rng.normal(size=(3, 4, 3)).astype(np.float32)
    write_csv(tmp_path / "a.csv", [0.0, 0.1, 0.2], pos, np.full((3, 4), 2), joints)
    for name in ("a.skeleton", "a.csv"):
        (tmp_path / f"crlf-{name}").write_bytes((tmp_path / name).read_bytes().replace(b"\n", b"\r\n"))
    np.testing.assert_array_equal(importers.read_frames(tmp_path / "crlf-a.skeleton").frames.positions, truth[1][1])
    back = importers.read_frames(tmp_path / "crlf-a.csv").frames
    np.testing.assert_array_equal(back.positions[:, [J[j] for j in joints]], pos)
    np.testing.assert_array_equal(back.stamp_ns, [0, 100_000_000, 200_000_000])


def test_ntu_irregular_spacing_and_untracked_nan_take_the_careful_path(tmp_path):
    rng = np.random.default_rng(9)
    truth = write_ntu(tmp_path / "a.skeleton", [[4]] * 3, rng)
    lines = (tmp_path / "a.skeleton").read_text().split("\n")
    lines[4] = "  " + lines[4].replace(" ", "   ")  # frame 0, SpineBase
    fields = lines[10].split()  # frame 0, WristLeft: not tracked, no position
    lines[10] = " ".join(["nan"] * 3 + fields[3:11] + ["0"])
    (tmp_path / "b.skeleton").write_text("\n".join(lines))
    got, _ = ntu.read_ntu(tmp_path / "b.skeleton")
    expect = truth[4][1].copy()
    expect[0, J["WristLeft"]] = np.nan
    np.testing.assert_array_equal(got.positions, expect)
    assert got.tracking_state[0, J["WristLeft"]] == 0
    np.testing.assert_array_equal(got.tracking_state[1:], truth[4][2][1:])
