"""Live recording over UDP (loopback): wire format, the recorder's bookkeeping, clean shutdown."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import ROOT, start_recorder
from helpers.takes import make_frames, rosbags_messages
from helpers.wait import wait_for

from demoreel.recorder import live
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.errors import InputError
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.take import read_take

# --- wire format ---------------------------------------------------------------------------


def test_datagrams_round_trip_through_the_parser():
    frames = make_frames(5)
    for use_ticks in (False, True):
        for i, data in enumerate(live.frame_datagrams(frames, use_ticks=use_ticks)):
            f = live.parse_datagram(data)
            assert f.stamp_ns == (frames.stamp_ns[i] // 100 * 100 if use_ticks else frames.stamp_ns[i])
            np.testing.assert_array_equal(f.positions, frames.positions[i])
            np.testing.assert_array_equal(f.states, frames.tracking_state[i])
            assert f.body_id == 72057594037927999 and f.layout == "kinect_v2"
    minimal = live.parse_datagram(json.dumps({"t": 1.5, "joints": [[0, 0, 1]] * 24 + [None]}).encode())
    assert minimal.stamp_ns == 1_500_000_000 and minimal.body_id == 0
    assert list(minimal.states[-2:]) == [2, 0]  # no states: tracked, and NotTracked where null
    hello = live.parse_datagram(b'{"type": "hello", "subject": "ann", "take": 2}')
    assert hello.meta == {"subject": "ann", "take": 2}


@pytest.mark.parametrize(
    "data, why",
    [
        (b"\xff\xfe", "not JSON"),
        (b"[1, 2]", "not a JSON object"),
        (b'{"t": 1, "joints": [[0, 0, 0]]}', "must list 25"),
        (b'{"joints": []}', "exactly one of"),
        (json.dumps({"t": 1, "ticks": 3, "joints": [[0, 0, 0]] * 25}).encode(), "exactly one of"),
        (json.dumps({"ticks": 1.5, "joints": [[0, 0, 0]] * 25}).encode(), "integer"),
        (json.dumps({"t": 1, "layout": "coco", "joints": [[0, 0, 0]] * 25}).encode(), "unknown layout"),
        (json.dumps({"t": 1, "joints": [[0, 0]] * 25}).encode(), "[x, y, z]"),
        (json.dumps({"t": 1, "joints": [["a", 0, 0]] * 25}).encode(), "[x, y, z]"),
        (json.dumps({"t": 1, "joints": [None] * 25, "states": [2] * 25}).encode(), "marked tracked"),
        (json.dumps({"t": 1, "joints": [[0, 0, 0]] * 25, "states": [3] * 25}).encode(), "0, 1, 2"),
        (json.dumps({"t": 1, "body": True, "joints": [[0, 0, 0]] * 25}).encode(), "unsigned"),
        (b'{"type": "hello", "colour": "red"}', "unknown keys"),
    ],
)
def test_malformed_datagrams_say_why(data, why):
    with pytest.raises(live.Malformed) as err:
        live.parse_datagram(data)
    assert why in str(err.value)


def test_live_take_counts_what_it_drops_and_keeps_the_rest(tmp_path):
    frames = make_frames(20)
    grams = live.frame_datagrams(frames)
    take = live.LiveTake(tmp_path / "t.mcap", {"subject": "cli wins", "label": None}, source="test")
    assert take.part_path == tmp_path / "t.mcap.part" and take.part_path.exists()
    take.receive(b'{"type": "hello", "subject": "ann", "label": "pour", "take": "3"}', 10)
    for i, g in enumerate(grams[:10]):
        take.receive(g, 1_000 + i)
    take.receive(grams[4], 2_000)  # replayed: device time goes back
    take.receive(b"not json", 2_001)
    take.receive(b'{"type": "hello", "subject": "late"}', 2_002)
    for i, g in enumerate(grams[10:]):
        take.receive(g, 3_000 + i)
    stats = take.close()
    assert (stats.frames, stats.malformed, stats.out_of_order, stats.late_hello) == (20, 1, 1, 1)
    assert "1 malformed" in stats.summary() and "20 frames" in stats.summary()
    assert not take.part_path.exists()
    back = read_take(tmp_path / "t.mcap")
    np.testing.assert_array_equal(back.skeleton.stamp_ns, frames.stamp_ns)
    np.testing.assert_array_equal(back.skeleton.positions, frames.positions)
    np.testing.assert_array_equal(back.log_time_ns, [1_000 + i for i in range(10)] + [3_000 + i for i in range(10)])
    assert (back.meta.subject, back.meta.label, back.meta.take, back.meta.source) == ("cli wins", "pour", 3, "test")


# --- the real recorder, as a subprocess ------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_record_stops_cleanly_on_signal_with_every_frame(tmp_path, sig):
    out = tmp_path / "live.mcap"
    proc, port = start_recorder(out, "--subject", "ann", "--take", "7")
    frames = make_frames(45, seed=int(sig))
    sent = live.send_frames(frames, "127.0.0.1", port, speed=3.0, hello={"label": "pick-place"})
    # garbage in between must be counted, not fatal
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b"\x00garbage", ("127.0.0.1", port))
        s.sendto(b'{"t": 1}', ("127.0.0.1", port))
    threading.Event().wait(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert sent == 45 and out.exists() and not Path(str(out) + ".part").exists()
    assert "45 frames" in err and "2 malformed datagrams" in err
    take = read_take(out)
    np.testing.assert_array_equal(take.skeleton.stamp_ns, frames.stamp_ns)
    np.testing.assert_array_equal(take.skeleton.positions, frames.positions)
    np.testing.assert_array_equal(take.skeleton.tracking_state, frames.tracking_state)
    assert (take.skeleton.body_id == 72057594037927999).all()
    assert np.all(np.diff(take.log_time_ns) > 0)  # receive wall-clock, in order
    assert (take.meta.subject, take.meta.take, take.meta.label) == ("ann", 7, "pick-place")
    msgs = rosbags_messages(out)
    assert len(msgs["/skeleton"]) == 45
    assert msgs["/skeleton"][3].header.stamp.nanosec == frames.stamp_ns[3] % 1_000_000_000


@pytest.mark.slow
def test_stream_synth_into_record_end_to_end(tmp_path, cli):
    out = tmp_path / "synth.mcap"
    proc, port = start_recorder(out)
    log = tmp_path / "sent.csv"
    sender = cli("stream-synth", f"127.0.0.1:{port}", "pour", "--seed", "3", "--speed", "8", "--log", log, check=True)
    assert "sent" in sender.stderr
    threading.Event().wait(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    truth = synthesize("pour", seed=3).frames
    take = read_take(out)
    np.testing.assert_array_equal(take.skeleton.stamp_ns, truth.stamp_ns)
    np.testing.assert_array_equal(take.skeleton.positions, truth.positions)
    np.testing.assert_array_equal(take.skeleton.tracking_state, truth.tracking_state)
    assert (take.meta.subject, take.meta.label) == ("synthetic", "pour")
    logged = np.loadtxt(log, delimiter=",", skiprows=1, dtype=np.int64)
    np.testing.assert_array_equal(logged[:, 0], truth.stamp_ns)
    # paced at 8x real time, not sent as fast as it can be (milliseconds). The bound is loose:
    # on a busy machine a late first send shortens the span between the first and last sends
    span = (logged[-1, 1] - logged[0, 1]) / 1e9
    assert span >= 0.5 * (truth.stamp_ns[-1] - truth.stamp_ns[0]) / 8e9


def test_record_refuses_to_overwrite_and_bad_address(tmp_path, cli):
    (tmp_path / "x.mcap.part").write_bytes(b"left by a crash")
    proc = cli("record", "--listen", "127.0.0.1:0", "-o", tmp_path / "x.mcap")
    assert proc.returncode == 2 and "recover" in proc.stderr and proc.stderr.count("\n") == 1
    assert (tmp_path / "x.mcap.part").read_bytes() == b"left by a crash"
    proc = cli("record", "--listen", "nonsense", "-o", tmp_path / "y.mcap")
    assert proc.returncode == 2 and "HOST:PORT" in proc.stderr and not (tmp_path / "y.mcap.part").exists()


# --- what a recording shows while it runs ---------------------------------------------------


def test_the_live_status_counts_frames_rate_tracking_and_drops(tmp_path):
    frames = make_frames(40)
    hand = [i for i, n in enumerate(KINECT_V2_JOINTS) if n in live.take.HAND_JOINTS]
    frames.tracking_state[:10, hand[0]] = 1  # the first 10 frames: the wrist only Inferred
    statuses: list[live.LiveStatus] = []
    bound: list = []
    stop = threading.Event()
    stats: dict = {}

    def run() -> None:
        stats["done"] = live.record_udp(
            "127.0.0.1", 0, tmp_path / "t.mcap", on_listening=bound.append, should_stop=stop.is_set,
            on_status=statuses.append,
        )  # fmt: skip

    thread = threading.Thread(target=run)
    thread.start()
    wait_for(lambda: len(statuses) >= 2, what="the status, while no frame arrives")
    assert (
        statuses[0].frames == 0 and statuses[0].tracked_fraction is None and statuses[0].line().startswith("0 frames")
    )
    live.send_frames(frames, "127.0.0.1", bound[0][1], speed=1.0)  # 40 frames at 30 Hz: 1.3 s
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b"\x00garbage", bound[0])
    wait_for(lambda: statuses and statuses[-1].frames == 40 and statuses[-1].dropped == 1, what="the last status")
    stop.set()
    thread.join(30)
    moving = [s for s in statuses if 0 < s.frames < 40]
    assert moving and all(0 < s.frame_rate_hz < 60 for s in moving)  # sent at 30 frames/s
    assert statuses[-1].tracked_fraction == 30 / 40 == stats["done"].tracked_fraction
    assert "the right hand tracked in 75% of them" in stats["done"].summary()


@pytest.mark.slow
def test_record_shows_its_status_on_a_terminal_and_only_its_lines_elsewhere(tmp_path):
    leader, follower = pty.openpty()
    out = tmp_path / "tty.mcap"
    cmd = [sys.executable, "-m", "demoreel.cli", "record", "--listen", "127.0.0.1:0", "-o", str(out), "--json"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=follower, text=True)
    os.close(follower)
    seen = ""

    def read_until(pattern: str) -> None:
        nonlocal seen
        while not re.search(pattern, seen):
            ready, _, _ = select.select([leader], [], [], 60)
            assert ready, seen
            seen += os.read(leader, 4096).decode(errors="replace")

    read_until(r"listening on 127\.0\.0\.1:\d+")
    port = int(re.search(r"listening on 127\.0\.0\.1:(\d+)", seen)[1])
    sender = threading.Thread(target=live.send_frames, args=(make_frames(60), "127.0.0.1", port))
    sender.start()
    read_until(r"\d+ frames, [\d.]+ frames/s, right hand tracked \d+%, 0 dropped")  # live, while it records
    sender.join()
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=30)
    os.close(leader)
    doc = json.loads(stdout)
    assert proc.returncode == 0 and doc["frames"] == 60 and doc["tracked_fraction"] == 1.0 and doc["take"] == str(out)
    # not a terminal: the start and end lines, nothing between
    proc, port = start_recorder(tmp_path / "log.mcap")
    live.send_frames(make_frames(30), "127.0.0.1", port, speed=4.0)
    threading.Event().wait(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and len(err.splitlines()) == 1 and "30 frames" in err  # the first was read


# --- device times decided with the frames around them; one body --------------------------


def _frame(t: float, body: int = 0) -> bytes:
    return json.dumps({"t": t, "body": body, "joints": [[0.1, 0.2, 2.0]] * 25}).encode()


def _recorded(tmp_path, grams: list[bytes], **kw) -> tuple[live.RecordStats, np.ndarray]:
    lt = live.LiveTake(tmp_path / "t.mcap", {}, **kw)
    for i, g in enumerate(grams):
        lt.receive(g, 1_000_000_000 + i * 33_000_000)
    stats = lt.close()
    return stats, read_take(tmp_path / "t.mcap").skeleton.stamp_ns


def test_one_stray_first_datagram_does_not_empty_the_recording(tmp_path):
    # the case: a first datagram at 2e9 s, then 88 good frames from 1.1 s; the take
    # held 1 frame and the 88 were dropped as "device time did not increase"
    good = [1.1 + i / 30 for i in range(88)]
    stats, stamps = _recorded(tmp_path, [_frame(2e9)] + [_frame(t) for t in good])
    assert stats.frames == 88 and stats.time_jump == 1 and stats.out_of_order == 0
    np.testing.assert_array_equal(stamps, np.round(np.array(good) * 1e9).astype(np.int64))
    assert "1 frames whose device time jumped implausibly far ahead of the frames around them" in stats.summary()


@pytest.mark.parametrize("stray", [0.5, 3.0, 40.0, 1e5])
def test_a_stray_in_the_middle_is_the_one_dropped(tmp_path, stray):
    good = [1.0 + i / 30 for i in range(20)]
    grams = [_frame(t) for t in good[:10]] + [_frame(stray)] + [_frame(t) for t in good[10:]]
    stats, stamps = _recorded(tmp_path, grams)
    assert stats.frames == 20 and stats.time_jump + stats.out_of_order == 1
    np.testing.assert_array_equal(stamps, np.round(np.array(good) * 1e9).astype(np.int64))


def test_a_sender_that_restarts_costs_nothing_and_the_stop_line_says_so(tmp_path):
    before = [500.0 + i / 30 for i in range(30)]
    after = [0.2 + i / 30 for i in range(30)]  # its clock started again from 0
    stats, stamps = _recorded(tmp_path, [_frame(t) for t in before + after])
    assert stats.frames == 60 and stats.restarts == 1 and stats.out_of_order == 0
    assert np.all(np.diff(stamps) > 0)
    # the later frames follow on by their receive times (33 ms apart), their own spacing kept
    assert np.diff(stamps)[29] == 33_000_000
    np.testing.assert_array_equal(np.diff(stamps)[30:], np.diff(np.round(np.array(after) * 1e9).astype(np.int64)))
    assert "the sender's clock changed 1 time(s)" in stats.summary()


def test_frames_of_a_second_body_are_dropped_and_counted(tmp_path):
    grams = []
    for i in range(30):  # two people, interleaved: body 7 first
        grams += [_frame(1.0 + i / 30, body=7), _frame(1.0 + i / 30 + 0.001, body=9)]
    stats, _ = _recorded(tmp_path, grams)
    assert (stats.frames, stats.body_id, stats.other_body, stats.other_body_ids) == (30, 7, 30, [9])
    assert "30 frames of other bodies than body 7 (ids 9)" in stats.summary()
    (tmp_path / "asked").mkdir()
    stats, _ = _recorded(tmp_path / "asked", grams, body=9)
    assert (stats.frames, stats.body_id) == (30, 9)


def test_a_single_stray_frame_of_another_body_does_not_choose_the_body(tmp_path):
    stats, _ = _recorded(tmp_path, [_frame(1.0, body=3)] + [_frame(1.0 + i / 30) for i in range(1, 20)])
    assert (stats.frames, stats.body_id, stats.other_body) == (19, 0, 1)


def test_a_recording_without_a_frame_fails_and_leaves_no_file(tmp_path):
    lt = live.LiveTake(tmp_path / "t.mcap", {})
    lt.receive(b"not json", 1)
    with pytest.raises(InputError, match=r"no frame was received \(dropped 1 malformed datagrams"):
        lt.close()
    assert list(tmp_path.iterdir()) == []


def test_record_with_no_frame_says_so_and_exits_non_zero(tmp_path):
    out = tmp_path / "quiet.mcap"
    proc, _ = start_recorder(out)
    threading.Event().wait(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == f"demoreel: {out}: no frame was received; no take written"
    assert list(tmp_path.iterdir()) == []


def test_a_take_written_at_the_recordings_name_meanwhile_is_kept_and_so_is_the_recording(tmp_path):
    # `record -o live.mcap` replaced, when it stopped, a take `synth` wrote there meanwhile
    out = tmp_path / "live.mcap"
    lt = live.LiveTake(out, {})
    for i in range(10):
        lt.receive(_frame(1.0 + i / 30), 1 + i)
    theirs = synthesize("pour", seed=1, duration_s=2).write(tmp_path / "theirs.mcap")
    theirs.rename(out)  # its checks passed before the recording started
    before = out.read_bytes()
    with pytest.raises(InputError, match=r"appeared while this command ran.*kept, whole, in .*live\.mcap\.part"):
        lt.close()
    assert out.read_bytes() == before
    assert len(read_take(tmp_path / "live.mcap.part").skeleton) == 10  # complete: rename or recover it
