"""Regression tests of the output policy and of failures that used to lose data or leave files:
each case failed (wrote over a take, read a corrupt file silently, crashed the recorder, left a
temporary file) before its fix. Every failure is one ``demoreel:`` line and exit status 2."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.derived import make_take
from mcap.reader import make_reader

from demoreel.recorder import live
from demoreel.recorder.recover import recover
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.atomic import temp_path_for
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import read_take
from demoreel.schemas.writer import McapWriter


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _one_line(proc, *fragments: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("demoreel: "), line
    for f in fragments:
        assert f in line, (f, line)
    return line


@pytest.fixture(scope="module")
def take(tmp_path_factory) -> Path:
    return write_synthetic(tmp_path_factory.mktemp("take") / "ok.mcap", "pick-place", seed=3, duration_s=4)


# --- never over an input, never over a take ------------------------------------------------


def test_view_save_onto_its_take_is_refused(take):
    before = _sha(take)
    _one_line(run_cli("view", take, "--save", take), "overwrite the input")
    assert _sha(take) == before


def test_view_save_onto_another_take_is_refused(take, tmp_path):
    other = write_synthetic(tmp_path / "other.mcap", "pour", seed=1, duration_s=3)
    before = _sha(other)
    _one_line(run_cli("view", take, "--save", other), "a take is never overwritten")
    assert _sha(other) == before and not list(tmp_path.glob(".*tmp*"))


def test_stream_synth_log_never_writes_over_a_file(take):
    before = _sha(take)
    _one_line(run_cli("stream-synth", "127.0.0.1:9", "--log", take), "a take is never overwritten")
    assert _sha(take) == before


def test_process_never_replaces_a_take_named_like_a_derived_file(take, tmp_path):
    impostor = tmp_path / "ok.derived.mcap"
    impostor.write_bytes(take.read_bytes())
    before = _sha(impostor)
    _one_line(run_cli("process", take, "-o", tmp_path), "a take is never overwritten")
    assert _sha(impostor) == before


def test_process_two_takes_onto_one_output_is_an_error_before_any_work(take, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = write_synthetic(tmp_path / "a" / "x.mcap", "pick-place", seed=1, duration_s=3)
    b = write_synthetic(tmp_path / "b" / "x.mcap", "pour", seed=1, duration_s=3)
    out = tmp_path / "out"
    _one_line(run_cli("process", a, b, "-o", out), "two outputs of this run would share this path")
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.slow
def test_an_output_whose_folder_is_missing_or_a_file_is_one_line(take, tmp_path):
    _one_line(run_cli("synth", "pour", "-o", tmp_path / "nope" / "t.mcap"), "does not exist")
    _one_line(run_cli("synth", "pour", "-o", take / "t.mcap"), "is not a directory")
    _one_line(run_cli("process", take, "-o", tmp_path / "no" / "such"), "does not exist")


@pytest.mark.slow
def test_a_command_that_fails_leaves_no_output_folder_of_its_own(take, tmp_path):
    # the folders process, view --save and reprocess make for their outputs go again when the
    # command fails before writing into them; the error is the only line on stderr (no blank
    # line of a progress bar before it when stderr is not a terminal)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(take.read_bytes()[: take.stat().st_size // 2])
    (tmp_path / "out").mkdir()
    proc = run_cli("process", cut, "-o", tmp_path / "out" / "a")
    _one_line(proc, "cut.mcap")
    assert proc.stderr.startswith("demoreel: ") and proc.stderr.count("\n") == 1
    _one_line(run_cli("view", take, cut, "--save", tmp_path / "out" / "b"), "cut.mcap")
    (tmp_path / "takes" / "session").mkdir(parents=True)
    (tmp_path / "takes" / "session" / "t.mcap").write_bytes(take.read_bytes())
    dead = run_cli("reprocess", tmp_path / "takes", "--out", tmp_path / "out" / "c", "--scheduler", "tcp://127.0.0.1:9")
    _one_line(dead, "127.0.0.1:9")
    assert list((tmp_path / "out").iterdir()) == []  # only what was there before: nothing


# --- corrupt files are refused, recover keeps what holds ------------------------------------


def test_a_bit_flip_in_a_chunk_is_refused_with_its_byte_and_recover(take, tmp_path):
    buf = bytearray(take.read_bytes())
    at = len(buf) // 3  # inside the skeleton's chunks
    buf[at] ^= 0x10
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(buf))
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where.startswith("byte ") and f"try `demoreel recover {bad} -o " in err.value.what
    offset = int(err.value.where.split()[1])
    assert offset <= at  # the chunk that holds the flip starts at or before it
    _one_line(run_cli("info", bad), "corrupt", "recover")


def test_recover_drops_the_chunk_whose_crc_fails_and_never_calls_the_file_complete(tmp_path):
    big = write_synthetic(tmp_path / "big.mcap", "pour", seed=5, duration_s=120)  # two chunks
    good = read_take(big)
    with open(big, "rb") as f:
        last = make_reader(f).get_summary().chunk_indexes[-1]
    buf = bytearray(big.read_bytes())
    buf[last.chunk_start_offset + last.chunk_length // 2] ^= 0x01  # inside the last chunk's data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(buf))
    result = recover(bad, tmp_path / "fixed.mcap")
    assert not result.complete and result.bad_chunks == (last.chunk_start_offset,)
    assert "was complete" not in result.summary()
    assert "failed their CRC" in result.summary()
    back = read_take(tmp_path / "fixed.mcap")
    assert 0.5 * len(good.skeleton) < len(back.skeleton) < len(good.skeleton)
    # every frame it kept is one of the take's own frames, unchanged
    idx = np.searchsorted(good.skeleton.stamp_ns, back.skeleton.stamp_ns)
    np.testing.assert_array_equal(good.skeleton.stamp_ns[idx], back.skeleton.stamp_ns)
    np.testing.assert_array_equal(good.skeleton.positions[idx], back.skeleton.positions)


def test_a_damaged_metadata_record_is_caught_by_the_data_crc(take, tmp_path):
    buf = take.read_bytes()
    at = buf.index(b"synthetic-3")  # the subject, in the take metadata record (outside chunks)
    bad = tmp_path / "meta.mcap"
    bad.write_bytes(buf[:at] + b"synthetic-4" + buf[at + 11 :])
    with pytest.raises(InputError, match="data section fails its CRC"):
        read_mcap(bad, topics=[])


# --- the recorder: no datagram can stop it --------------------------------------------------


def _frame(t: float, **over) -> bytes:
    obj = {"t": t, "joints": [[0.1, 0.2, 2.0]] * 25, **over}
    return json.dumps(obj).encode()


@pytest.mark.parametrize(
    "poison, why",
    [
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
        (b'{"ticks": ' + b"9" * 400 + b', "joints": []}', '"ticks" must be an integer from 0 to'),
        (_frame(1e300), '"t" must be a number of seconds from 0 to'),
        (_frame(2.0, joints=[[1e39, 0.0, 0.0]] * 25), "not a finite number within 100 m"),
        (_frame(2.0, joints=[[float("inf"), 0.0, 0.0]] * 25).replace(b"Infinity", b"1e999"), "within 100 m"),
        (b'{"t": 2.0, "joints": [[0.1, 0.2, 2.0]], "body": ' + b"7" * 100 + b"}", ""),
        (b"\xff\xfe garbage", "not JSON"),
    ],
)
def test_no_datagram_ends_a_recording(tmp_path, poison, why):
    lt = live.LiveTake(tmp_path / "t.mcap", {})
    lt.receive(_frame(1.0), 1)
    lt.receive(poison, 2)
    lt.receive(_frame(1.5), 3)
    stats = lt.close()
    assert stats.frames == 2 and stats.malformed == 1
    assert why in next(iter(stats.reasons))
    assert len(read_take(tmp_path / "t.mcap").skeleton) == 2


def test_a_far_future_frame_is_dropped_not_adopted(tmp_path):
    lt = live.LiveTake(tmp_path / "t.mcap", {})
    for t in (1.0, 1.033, 3e9, 1e5, 1.066, 1.1):  # 3e9 s: beyond any stamp; 1e5 s: a day ahead
        lt.receive(_frame(t), 1)
    stats = lt.close()
    assert stats.frames == 4 and stats.time_jump == 1 and stats.malformed == 1 and stats.out_of_order == 0
    assert "jumped implausibly far ahead" in stats.summary()


# --- full disks, read-only folders, killed runs ---------------------------------------------


@contextlib.contextmanager
def _tmpfs(where: Path, size: str, *, read_only: bool = False):
    where.mkdir()
    opts = f"size={size}" + (",ro" if read_only else "")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.decode().strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_leaves_nothing(take, tmp_path):
    with _tmpfs(tmp_path / "tiny", "64k") as tiny:
        line = _one_line(run_cli("synth", "pour", "-o", tiny / "t.mcap", "--duration", "60"), "no space left on device")
        assert str(tiny / "t.mcap") in line and list(tiny.iterdir()) == []
        line = _one_line(run_cli("view", take, "--save", tiny / "t.rrd"), "no space left on device")
        assert list(tiny.iterdir()) == []
        # process checks it can write before the IK, not after: fill the disk first
        with contextlib.suppress(OSError), open(tiny / "filler", "wb", buffering=0) as f:
            while True:
                f.write(b"\0" * 4096)
        _one_line(run_cli("process", take, "-o", tiny), "no space left on device")
        assert [p.name for p in tiny.iterdir()] == ["filler"]


@pytest.mark.slow
def test_a_read_only_folder_is_one_line(take, tmp_path):
    with _tmpfs(tmp_path / "ro", "1m", read_only=True) as ro:
        _one_line(run_cli("process", take, "-o", ro), "read-only file system")
        _one_line(run_cli("synth", "pour", "-o", ro / "t.mcap"), "read-only file system")


def test_a_temporary_file_left_by_a_killed_run_is_removed_by_the_next(tmp_path):
    out = tmp_path / "t.mcap"
    stale = out.with_name(f".{out.name}.tmp-999999999")
    stale.write_bytes(b"half a take")
    live_one = temp_path_for(out).with_name(f".{out.name}.tmp-1")  # pid 1 is alive: left alone
    live_one.write_bytes(b"another run's")
    with McapWriter(out) as w:
        w.add_metadata("x", {"a": "b"})
    assert not stale.exists() and live_one.exists() and out.exists()


# --- options and derived files of other takes -----------------------------------------------


@pytest.mark.parametrize(
    "args, what",
    [
        (["synth", "pour", "-o", "x.mcap", "--duration", "inf"], "not a finite number"),
        (["synth", "pour", "-o", "x.mcap", "--duration", "nan"], "not a finite number"),
        (["synth", "pour", "-o", "x.mcap", "--duration", "1e9"], "is not in"),
        (["stream-synth", "127.0.0.1:0"], "port 1-65535"),
        (["stream-synth", "127.0.0.1:5005", "--speed", "0"], "is not in"),
        (["stream-synth", "no-such-host.invalid:5005", "--speed", "1000"], "cannot send there"),
        (["info", "x.mcap", "--gap", "-1"], "is not in"),
        (["view", "x.mcap", "--person-offset", "0", "nan", "0"], "not a finite number"),
        (["record", "--listen", "127.0.0.1:0", "-o", "x.mcap", "--max-jump", "0"], "is not in"),
    ],
)
def test_numeric_and_network_options_are_checked(tmp_path, args, what):
    _one_line(run_cli(*args, cwd=tmp_path), what)
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_a_derived_file_of_another_take_is_refused(tmp_path):
    a = make_take(tmp_path, "a", seconds=3.0)
    b = write_synthetic(tmp_path / "b.mcap", "pour", seed=2, duration_s=3)
    run_cli("process", b, "--config", _no_ik(tmp_path), check=True)
    _one_line(run_cli("inspect", a, "--at", "1", "--derived", tmp_path / "b.derived.mcap"), "made from b.mcap")
    os.replace(tmp_path / "b.derived.mcap", tmp_path / "a.derived.mcap")  # found beside the take
    _one_line(run_cli("inspect", a, "--at", "1"), "made from b.mcap")
    _one_line(run_cli("view", a, "--save", tmp_path / "a.rrd"), "made from b.mcap")
    assert not (tmp_path / "a.rrd").exists()


def _no_ik(folder: Path) -> Path:
    cfg = folder / "no-ik.toml"
    cfg.write_text("[ik]\nenabled = false\n")
    return cfg


# --- issue 18: races and rewrites under a lock ------------------------------------------------


def test_synth_is_refused_while_a_recording_writes_its_part(tmp_path):
    out = tmp_path / "live.mcap"
    (tmp_path / "live.mcap.part").write_bytes(b"a recording in progress")
    _one_line(run_cli("synth", "pour", "-o", out), "live.mcap.part is there", "demoreel recover")
    assert not out.exists()


def test_a_plan_is_refused_while_another_rewrites_the_file_and_names_who(processed, tmp_path):
    from demoreel.schemas.outputs import locked

    derived = tmp_path / "pick.derived.mcap"
    derived.write_bytes(processed[1].read_bytes())
    before = _sha(derived)
    with locked(derived):  # another `plan` (or `process`) between its read and its write
        line = _one_line(run_cli("plan", derived, "--name", "g2", "--goal-offset", "0,0.05,0"), "is being rewritten by")
    assert f"PID {os.getpid()} on " in line and "since " in line and _sha(derived) == before


@pytest.mark.slow
def test_two_plans_at_once_lose_neither(processed, tmp_path):
    from demoreel.pipeline.derived.file import read_plan_status

    derived = tmp_path / "pick.derived.mcap"
    derived.write_bytes(processed[1].read_bytes())
    cmd = [sys.executable, "-m", "demoreel.cli", "plan", str(derived), "--goal-offset", "0,0.05,0", "--name"]
    procs = {n: subprocess.Popen([*cmd, n], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for n in "ab"}
    done = {n: (p.wait(timeout=300), p.communicate()[1]) for n, p in procs.items()}
    planned = set(read_plan_status(derived))
    for name, (code, err) in done.items():
        # each one either is in the file, or was refused saying who held the file
        assert (code == 0 and name in planned) or (code == 2 and "is being rewritten by" in err), (name, code, err)
    assert any(code == 0 for code, _ in done.values())


def test_a_second_reprocess_of_one_archive_is_refused(processed, tmp_path):
    from demoreel.schemas.outputs import locked

    archive = tmp_path / "archive"
    archive.mkdir()
    (archive / "pick.mcap").write_bytes(processed[0].read_bytes())
    with locked(archive / "summary.parquet", "being reprocessed"):
        _one_line(run_cli("reprocess", archive), "summary.parquet", "is being reprocessed by PID")
    assert sorted(p.name for p in archive.iterdir()) == ["pick.mcap"]


def test_process_never_replaces_the_derived_file_of_another_take(tmp_path):
    # process -o DIR replaced a same-named derived file of another take and carried its plans over
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = write_synthetic(tmp_path / "a" / "x.mcap", "pick-place", seed=1, duration_s=3)
    b = write_synthetic(tmp_path / "b" / "x.mcap", "pour", seed=1, duration_s=3)
    out = tmp_path / "out"
    run_cli("process", a, "-o", out, "--config", _no_ik(tmp_path), check=True)
    before = _sha(out / "x.derived.mcap")
    _one_line(run_cli("process", b, "-o", out, "--config", _no_ik(tmp_path)), "derived file of another take (x.mcap")
    assert _sha(out / "x.derived.mcap") == before


def test_demo_checks_every_output_before_any_work(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "report.html").write_text("<html>my own notes</html>")
    _one_line(run_cli("demo", "--out", out), "report.html", "never overwritten")
    assert sorted(p.name for p in out.iterdir()) == ["report.html"]  # nothing written first (it was 35 MB)
    _one_line(run_cli("demo", "--out", tmp_path / "no" / "such"), "does not exist")
    assert not (tmp_path / "no").exists()


# --- issue 18: files that are not files ---------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    "args",
    [
        ["synth", "pour", "-o", "{fifo}"],
        ["import", "{fifo}", "-o", "x.mcap"],
        ["import", "/dev/zero", "-o", "x.mcap"],
        ["record", "--listen", "127.0.0.1:0", "-o", "{fifo}"],
        ["recover", "{fifo}", "-o", "x.mcap"],
        ["process", "{fifo}"],
        ["process", "{take}", "--config", "{fifo}"],
        ["plan", "{fifo}", "--name", "x"],
        ["report", "{fifo}", "-o", "r.html"],
        ["report", "{take}", "-o", "{fifo}"],
        ["export", "baxter-csv", "{fifo}", "--plan", "p", "-o", "x.csv"],
        ["view", "{take}", "--save", "{fifo}"],
        ["stream-synth", "127.0.0.1:9", "--log", "{fifo}"],
        ["info", "{fifo}"],
        ["inspect", "{fifo}", "--at", "1"],
    ],
)
def test_a_fifo_or_a_device_is_refused_up_front(take, tmp_path, args):
    # every command hung on a FIFO, and `import /dev/zero` never ended
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    argv = [a.format(fifo=fifo, take=take) for a in args]
    proc = run_cli(*argv, cwd=tmp_path, timeout=120)
    _one_line(proc, "FIFO" if "{fifo}" in " ".join(args) else "character device")


@pytest.mark.slow
def test_a_summary_path_that_is_a_fifo_is_refused(take, tmp_path):
    archive = tmp_path / "archive"
    archive.mkdir()
    (archive / "t.mcap").write_bytes(take.read_bytes())
    os.mkfifo(archive / "summary.parquet")
    _one_line(run_cli("reprocess", archive, timeout=120), "summary.parquet", "FIFO")
