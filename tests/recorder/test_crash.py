"""Crash safety: ``kill -9`` of a real ``demoreel record`` at random moments, then ``recover``.

Every frame the sender sent more than 1 s before the kill must be in the recovered take.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
from helpers.cli import start_recorder
from helpers.takes import make_frames, rosbags_messages

from demoreel.recorder import live
from demoreel.recorder.recover import recover
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import read_take

KILLS = 4


def _record_and_kill(tmp_path, name: str, kill_after_s: float, seed: int):
    """Stream 6 s of frames in real time into a recorder, SIGKILL it ``kill_after_s`` in."""
    out = tmp_path / f"{name}.mcap"
    proc, port = start_recorder(out, "--subject", "crash")
    frames = make_frames(180, seed=seed)
    sent: list[tuple[int, int]] = []
    stop = threading.Event()
    sender = threading.Thread(
        target=live.send_frames,
        args=(frames, "127.0.0.1", port),
        kwargs=dict(hello={"label": "kill test"}, on_sent=lambda s, t: sent.append((s, t)), should_stop=stop.is_set),
    )
    sender.start()
    while not sent:
        time.sleep(0.005)
    time.sleep(max(0.0, kill_after_s - (time.time_ns() - sent[0][1]) / 1e9))
    kill_ns = time.time_ns()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    stop.set()
    sender.join()
    proc.stderr.close()
    proc.stdout.close()
    log = np.array(sent, np.int64)
    return out, frames, log, kill_ns


@pytest.mark.slow
def test_recover_after_sigkill_at_random_moments(tmp_path, cli):
    seed = int.from_bytes(os.urandom(4), "little")
    kill_times = np.random.default_rng(seed).uniform(1.5, 4.0, KILLS)
    for k, kill_after in enumerate(kill_times):
        context = f"(seed {seed}, kill {k} at {kill_after:.3f} s)"
        out, frames, log, kill_ns = _record_and_kill(tmp_path, f"take{k}", kill_after, seed + k)
        part = out.with_name(out.name + ".part")
        assert part.exists() and not out.exists(), context
        fixed = tmp_path / f"fixed{k}.mcap"
        # alternate between naming the take (which does not exist) and naming the .part
        proc = cli("recover", out if k % 2 == 0 else part, "-o", fixed)
        assert proc.returncode == 0, proc.stderr + context
        assert "Recovered" in proc.stdout and "cut at byte" in proc.stdout, proc.stdout
        assert (f"using {part}" in proc.stdout) == (k % 2 == 0)
        take = read_take(fixed)
        got = take.skeleton.stamp_ns
        must = log[log[:, 1] < kill_ns - 1_000_000_000, 0]
        missing = np.setdiff1d(must, got)
        assert len(must) >= 10 and len(missing) == 0, f"{len(missing)} of {len(must)} lost {context}"
        # what came back is exactly the first frames sent, unaltered
        n = len(got)
        np.testing.assert_array_equal(got, frames.stamp_ns[:n], err_msg=context)
        np.testing.assert_array_equal(take.skeleton.positions, frames.positions[:n], err_msg=context)
        assert (take.meta.subject, take.meta.label) == ("crash", "kill test")
        assert len(rosbags_messages(fixed)["/skeleton"]) == n
        assert part.exists()  # recovery reads, never modifies


def test_recover_a_complete_take_copies_it(tmp_path):
    frames = make_frames(30)
    take = live.LiveTake(tmp_path / "ok.mcap")
    for i, g in enumerate(live.frame_datagrams(frames)):
        take.receive(g, 100 + i)
    take.close()
    result = recover(tmp_path / "ok.mcap", tmp_path / "copy.mcap")
    assert result.cut is None and result.messages == 30 and result.per_topic == {"/skeleton": 30}
    assert "was complete" in result.summary()
    a, b = read_take(tmp_path / "ok.mcap"), read_take(tmp_path / "copy.mcap")
    np.testing.assert_array_equal(a.skeleton.positions, b.skeleton.positions)
    np.testing.assert_array_equal(a.log_time_ns, b.log_time_ns)
    assert a.metadata == b.metadata


def test_recover_a_file_cut_anywhere_keeps_the_complete_chunks(tmp_path):
    frames = make_frames(90)
    take = live.LiveTake(tmp_path / "src.mcap")
    for i, g in enumerate(live.frame_datagrams(frames)):
        take.receive(g, 100 + i)
        if i % 30 == 29:
            take.flush()  # three chunks, as a recorder's timed flushes make them
    take.close()
    data = (tmp_path / "src.mcap").read_bytes()
    counts = []
    for cut in range(200, len(data), max(1, len(data) // 40)):
        part = tmp_path / "cut.mcap.part"
        part.write_bytes(data[:cut])
        (tmp_path / "cut.mcap").unlink(missing_ok=True)
        try:
            result = recover(part, tmp_path / "cut.mcap")
        except InputError as err:  # only "nothing to recover" is acceptable
            assert "nothing to recover" in str(err)
            counts.append(0)
            continue
        counts.append(result.messages)
        back = read_take(tmp_path / "cut.mcap").skeleton if result.messages else None
        if back is not None:
            np.testing.assert_array_equal(back.stamp_ns, frames.stamp_ns[: result.messages])
    assert counts == sorted(counts) and set(counts) >= {30, 60}
