"""The output policy under concurrency and on paths that are not files: final renames that
refuse an existing file, locks with their holder named, FIFOs and devices refused before
anything opens them, a take's ``.part``, and a derived file of another take. Each case lost
data, or hung, before its fix."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from helpers.takes import make_frames

from demoreel.schemas import atomic
from demoreel.schemas.errors import InputError, check_input_file, read_text_input
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.outputs import (
    DERIVED,
    TAKE,
    check_output,
    file_kind,
    lock_path_for,
    locked,
    part_path_for,
)
from demoreel.schemas.reader import check_magic, read_mcap
from demoreel.schemas.take import TakeMeta, read_take, sha256_file, write_take
from demoreel.schemas.writer import McapWriter


def _returns(fn, *args, seconds: float = 20.0):
    """``fn(*args)``'s outcome, (result, exception), failing the test when it does not return
    within ``seconds`` (opening a FIFO blocks forever)."""
    out: dict = {}

    def run() -> None:
        try:
            out["value"] = fn(*args)
        except BaseException as err:  # the test looks at it
            out["error"] = err

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{fn.__name__} did not return (it opened a FIFO?)"
    return out.get("value"), out.get("error")


def _take(path: Path, seed: int = 0) -> Path:
    return write_take(path, make_frames(30, seed=seed), KINECT_V2_JOINTS, TakeMeta(subject=f"s{seed}"))


# --- final renames that refuse an existing file ----------------------------------------------


def test_the_second_writer_of_a_take_is_refused_at_its_rename_and_leaves_nothing(tmp_path):
    out = tmp_path / "t.mcap"
    # both passed their checks before either wrote: the race two `synth`s lost the first's take in
    check_output(out, TAKE)
    late = McapWriter(out)
    late.add_metadata("x", {"a": "b"})
    other = _take(tmp_path / "other.mcap")
    os.replace(other, out)  # the other command's rename, while this one wrote
    before = out.read_bytes()
    with pytest.raises(InputError, match="appeared while this command ran"):
        late.close()
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.mcap"]


def test_rename_exclusive_refuses_an_existing_file_and_keeps_both(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_text("new")
    b.write_text("old")
    with pytest.raises(FileExistsError):
        atomic.rename_exclusive(a, b)
    assert (a.read_text(), b.read_text()) == ("new", "old")
    atomic.rename_exclusive(a, tmp_path / "c")
    assert not a.exists() and (tmp_path / "c").read_text() == "new"


def test_written_atomically_replaces_only_when_asked(tmp_path):
    out = tmp_path / "r.txt"
    out.write_text("theirs")
    with pytest.raises(InputError, match="never overwritten"), atomic.written_atomically(out) as tmp:
        tmp.write_text("mine")
    assert out.read_text() == "theirs" and sorted(p.name for p in tmp_path.iterdir()) == ["r.txt"]
    with atomic.written_atomically(out, replace=True) as tmp:
        tmp.write_text("mine")
    assert out.read_text() == "mine"


@pytest.mark.parametrize("where", ["fsync", "rename"])
def test_an_interrupt_while_closing_leaves_no_temporary_file(tmp_path, monkeypatch, where):
    # a reprocess worker's SIGTERM (raised as an exception) arriving during the close's fsync
    # or rename left `.NAME.tmp-PID` behind: the SIGINT test's flake
    out = tmp_path / "d.derived.mcap"
    w = McapWriter(out, replace=True)
    w.add_metadata("x", {"a": "b"})

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync" if where == "fsync" else "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        w.close()
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_two_synths_at_once_onto_one_path_one_wins(tmp_path):
    out = tmp_path / "same.mcap"
    cmd = [sys.executable, "-m", "demoreel.cli", "synth", "pour", "--duration", "30", "-o", str(out)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    (line,) = next(err for code, err in results if code == 2).strip().splitlines()
    assert line.startswith(f"demoreel: {out}") and "never overwritten" in line
    assert len(read_take(out).skeleton) > 800 and sorted(p.name for p in tmp_path.iterdir()) == ["same.mcap"]


# --- a take's .part --------------------------------------------------------------------------


def test_no_take_is_written_where_a_recording_writes_its_part(tmp_path):
    out = tmp_path / "live.mcap"
    part_path_for(out).write_bytes(b"a recording in progress")
    with pytest.raises(InputError, match=r"live\.mcap\.part is there"):
        check_output(out, TAKE)
    check_output(out, TAKE, inputs=[part_path_for(out)])  # recover of that .part into its take


# --- locks -----------------------------------------------------------------------------------


def test_a_lock_names_its_holder_and_goes_with_it(tmp_path):
    target = tmp_path / "x.derived.mcap"
    with locked(target):
        assert lock_path_for(target).exists()
        code = f"import sys; from demoreel.schemas.outputs import locked\nwith locked({str(target)!r}): pass\n"
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert proc.returncode != 0
        assert f"is being rewritten by PID {os.getpid()} on " in proc.stderr and "since 20" in proc.stderr
    assert not lock_path_for(target).exists()
    with locked(target):  # free again
        pass


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path):
    target = tmp_path / "summary.parquet"
    code = (
        "import os, signal; from demoreel.schemas.outputs import locked\n"
        f"with locked({str(target)!r}): os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    subprocess.run([sys.executable, "-c", code], timeout=120)
    assert lock_path_for(target).exists()  # the file stays, the flock went with the process
    with locked(target):
        pass
    assert not lock_path_for(target).exists()


# --- paths that are not files ----------------------------------------------------------------


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "pipe.mcap"
    os.mkfifo(path)
    return path


def test_a_fifo_is_refused_as_an_input_without_being_opened(fifo):
    for read in (check_magic, read_mcap, read_take, read_text_input, sha256_file, check_input_file):
        _, err = _returns(read, fifo)
        assert isinstance(err, InputError) and "FIFO" in str(err), (read.__name__, err)
    _, err = _returns(check_input_file, Path("/dev/zero"))
    assert isinstance(err, InputError) and "character device" in str(err)


@pytest.mark.parametrize("kind", [TAKE, DERIVED, "report", "other"])
def test_a_fifo_is_never_an_output(fifo, kind):
    _, err = _returns(lambda: check_output(fifo, kind, replace=True))
    assert isinstance(err, InputError) and "FIFO" in str(err) and "never written over" in str(err)
    assert _returns(file_kind, fifo)[0] == "other"


# --- a derived file of another take ----------------------------------------------------------


def test_a_derived_file_made_from_another_take_is_never_replaced(tmp_path):
    a, b = _take(tmp_path / "a.mcap", 1), _take(tmp_path / "b.mcap", 2)
    out = tmp_path / "x.derived.mcap"
    with McapWriter(out) as w:
        w.add_metadata("provenance", {"input": "a.mcap", "input_sha256": sha256_file(a)})
    assert file_kind(out) == DERIVED
    check_output(out, DERIVED, replace=True, made_from=sha256_file(a))
    with pytest.raises(InputError, match=r"derived file of another take \(a\.mcap"):
        check_output(out, DERIVED, replace=True, made_from=sha256_file(b))


# --- reading maps the file -------------------------------------------------------------------


def test_a_huge_sparse_file_costs_no_memory(tmp_path):
    # `info` read whole files into memory: a sparse 6 GB file was a MemoryError
    big = tmp_path / "sparse.mcap"
    with open(big, "wb") as f:
        f.write(b"\x89MCAP0\r\n")
        f.truncate(2 << 30)
    import tracemalloc

    tracemalloc.start()
    with pytest.raises(InputError, match="ends without a footer"):
        read_mcap(big)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 50 << 20 and big.stat().st_size == 2 << 30
