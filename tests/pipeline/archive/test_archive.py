"""``demoreel reprocess``: a folder of takes with broken ones, locally and on a Dask cluster,
interrupted, killed, and with workers killed under it."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import html
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest
from helpers.cli import ROOT
from helpers.takes import rosbags_messages
from helpers.wait import wait_for

from demoreel.pipeline import archive
from demoreel.pipeline.archive.table import (
    ERROR,
    FAILED,
    KEPT,
    PROCESSED,
    ROW_COLUMNS,
    UP_TO_DATE,
    TakeRow,
    Timing,
    read_summary,
    write_summary,
)
from demoreel.pipeline.config import ConfigRequest, load_config
from demoreel.pipeline.derived import read_provenance
from demoreel.pipeline.runner import process_take
from demoreel.pipeline.summary import COLUMNS
from demoreel.recorder.synthetic import synthesize
from demoreel.replay.report import archive_report
from demoreel.schemas import codec, registry
from demoreel.schemas.atomic import remove_stale_temps
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import REPORT, SUMMARY, file_kind
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import write_take
from demoreel.schemas.writer import McapWriter

PRESET = "pick-place"
GOOD = ("s1/a.mcap", "s1/b.mcap", "s2/c.mcap", "s2/deep/d.mcap")
# name -> (what is wrong, where the error points)
BROKEN = {
    "s1/empty.mcap": "byte 0: empty file",
    "s1/truncated.mcap": "truncated or corrupt MCAP",
    "s1/corrupt.mcap": "truncated or corrupt MCAP",
    "s2/foreign.mcap": "not a take: no /skeleton channel",
    "s2/short.mcap": "/skeleton: the take spans",
    "s2/no_thumb.mcap": "lacks the joint(s) ThumbRight",
    "s2/giant.mcap": "/ik/status: IK solved none of the",
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def messages(path: Path) -> dict[str, list[bytes]]:
    return {t: ch.payloads for t, ch in read_mcap(path).channels.items()}


def write_archive(root: Path, good: tuple[str, ...] = GOOD, broken: bool = True, seconds: float = 5.0) -> Path:
    """Good synthetic takes in sub-folders and, with ``broken``, one of each kind of bad file."""
    for i, name in enumerate(good):
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        synthesize("pick-place" if i % 2 == 0 else "pour", seed=10 + i, duration_s=seconds).write(path)
    if not broken:
        return root
    st = synthesize("pick-place", seed=3, duration_s=seconds)
    f = st.frames
    (root / "s1").mkdir(exist_ok=True)
    (root / "s2").mkdir(exist_ok=True)
    (root / "s1/empty.mcap").write_bytes(b"")
    whole = (root / good[0]).read_bytes()
    (root / "s1/truncated.mcap").write_bytes(whole[: len(whole) // 2])
    spoilt = bytearray(whole)
    spoilt[len(whole) // 2 : len(whole) // 2 + 4000] = bytes(4000)
    (root / "s1/corrupt.mcap").write_bytes(bytes(spoilt))
    with McapWriter(root / "s2/foreign.mcap") as w:  # an MCAP file, but not a take
        w.add_channel("/chatter", registry.POSE_STAMPED)
        w.write_many("/chatter", codec.encode_pose_series(st.ground_truth)[:5], st.ground_truth.stamp_ns[:5])
    first = slice(0, 3)
    short = dataclasses.replace(
        f,
        stamp_ns=f.stamp_ns[first],
        body_id=f.body_id[first],
        positions=f.positions[first],
        tracking_state=f.tracking_state[first],
    )
    write_take(root / "s2/short.mcap", short, st.joint_names, st.meta)
    keep = [i for i, n in enumerate(st.joint_names) if n != "ThumbRight"]
    no_thumb = dataclasses.replace(
        f, positions=f.positions[:, keep], tracking_state=f.tracking_state[:, keep], layout="no_thumb"
    )
    write_take(root / "s2/no_thumb.mcap", no_thumb, tuple(st.joint_names[i] for i in keep), st.meta)
    spine = f.positions[:, :1]  # a giant: every joint five times as far from SpineBase, out of reach
    write_take(
        root / "s2/giant.mcap",
        dataclasses.replace(f, positions=spine + 5 * (f.positions - spine)),
        st.joint_names,
        st.meta,
    )
    # not takes: a derived-looking file, a hidden folder, a killed run's temporary file
    (root / "s1/notes.txt").write_text("not a take")
    (root / ".hidden").mkdir()
    (root / ".hidden/x.mcap").write_bytes(b"")
    return root


def reprocess_cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "demoreel.cli", "reprocess", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=kw.pop("timeout", 300),
        cwd=ROOT,
        **kw,
    )


def spawn_cli(*args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "demoreel.cli", "reprocess", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def rows_by_name(rows, root: Path) -> dict[str, dict]:
    return {str(Path(r["take"]).relative_to(root)): r for r in rows}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The archive processed once by the CLI with two local workers, and what it printed."""
    root = write_archive(tmp_path_factory.mktemp("archive"))
    hashes = {p: sha256(p) for p in root.rglob("*.mcap")}
    stale = root / "s1/.a.derived.mcap.tmp-999999999"  # left by a killed run: that PID is long gone
    stale.write_bytes(b"half a file")
    proc = reprocess_cli(root, "--preset", PRESET, "--workers", "2", "--json")
    return root, hashes, proc


@pytest.mark.slow
def test_a_folder_with_broken_takes_processes_the_good_ones_and_lists_the_broken(local_run):
    root, hashes, proc = local_run
    assert proc.returncode == 1, proc.stderr  # some takes failed
    doc = json.loads(proc.stdout)
    rows = rows_by_name(doc["takes"], root)
    assert set(rows) == set(GOOD) | set(BROKEN)  # hidden folders, temporary files and *.txt are not takes
    for name in GOOD:
        r = rows[name]
        assert r["status"] == PROCESSED and r["error"] is None, r["error"]
        assert r["derived"] == str(root / name.replace(".mcap", ".derived.mcap"))
        assert r["windows"] >= 9 and r["ik_solved"] == r["ik_poses"] > 0 and r["position_rmse_cm"] < 5
        assert r["input_sha256"] == hashes[root / name] and r["made_at"].endswith("+00:00")
        assert r["batch_takes"] >= 1 and r["batch_wall_s"] > 0 and r["worker"]
    for name, what in BROKEN.items():
        r = rows[name]
        assert r["status"] == FAILED and r["error"].startswith(f"{root / name}:") and what in r["error"], r["error"]
    assert rows["s2/giant.mcap"]["ik_solved"] == 0  # rejected with its statistics: the derived file says why
    assert (root / "s2/giant.derived.mcap").is_file()
    assert not [p for p in root.rglob("*.derived.mcap") if p.name.split(".")[0] in ("empty", "foreign", "short")]
    assert doc["counts"] == {PROCESSED: 4, UP_TO_DATE: 0, FAILED: 7, ERROR: 0, KEPT: 0} and doc["workers"] == 2
    assert {p: sha256(p) for p in hashes} == hashes  # takes are never modified
    assert not list(root.rglob(".*.tmp-*"))  # the killed run's temporary file was removed


def test_the_summary_files_hold_every_row_and_match_the_json(local_run):
    root, _, proc = local_run
    doc = json.loads(proc.stdout)
    table = pq.read_table(root / "summary.parquet")
    assert table.column_names == list(ROW_COLUMNS) and table.num_rows == len(GOOD) + len(BROKEN)
    assert table.schema.metadata[b"demoreel.summary"] == b"1"
    assert json.loads(table.schema.metadata[b"config"]) == json.loads(load_config(preset=PRESET).to_json())
    assert table.to_pylist() == doc["takes"]
    with open(root / "summary.csv", newline="") as f:
        lines = list(csv.DictReader(f))
    assert [r["take"] for r in lines] == [r["take"] for r in doc["takes"]]
    for line, row in zip(lines, doc["takes"], strict=True):
        for col in ("status", "error", "label", "ik_poses", "windows"):
            assert line[col] == ("" if row[col] is None else str(row[col]))
        if row["duration_s"] is not None:
            assert float(line["duration_s"]) == row["duration_s"]
    assert file_kind(root / "summary.parquet") == file_kind(root / "summary.csv") == SUMMARY


def test_the_archive_report_has_every_take_and_the_rows_errors(local_run):
    root, _, proc = local_run
    doc = json.loads(proc.stdout)
    report = root / "report.html"
    assert doc["report"] == str(report) and doc["report_up_to_date"] is False
    assert file_kind(report) == REPORT and not list(root.glob(".report.html.tmp-*"))
    text = report.read_text()
    sections = re.findall(r'<section class="take" id="take-\d+"><h2>([^ <]+)', text)
    assert sorted(sections) == sorted(Path(n).name.removesuffix(".mcap") for n in (*GOOD, *BROKEN))
    assert set(sections[: len(BROKEN)]) == {Path(n).name.removesuffix(".mcap") for n in BROKEN}  # failed first
    rows = rows_by_name(doc["takes"], root)
    for name in BROKEN:  # each failed take's section and table row carry the summary's error
        assert html.escape(rows[name]["error"]) in text, name
    # the take IK rejected still shows what its derived file says: its figures and its flags
    giant = text[text.index("<h2>giant ") :]
    giant = giant[: giant.index("</section>")]
    assert "IK poses failed 100.0 % &gt; 0.0 %" in giant and 'data-key="ik-joints"' in giant
    assert "summary" in giant and html.escape(rows["s2/giant.mcap"]["error"]) in giant


def test_derived_files_equal_process_and_read_by_rosbags(local_run, tmp_path):
    root, _, _ = local_run
    take = root / "s2/deep/d.mcap"
    alone = process_take(take, load_config(preset=PRESET), out_dir=tmp_path)
    ours = root / "s2/deep/d.derived.mcap"
    assert messages(ours) == messages(alone.derived)
    decoded = rosbags_messages(ours)
    assert len(decoded["/ik/joint_states"]) == len(decoded["/clean/pose"]) > 0


def test_a_rerun_with_nothing_changed_processes_nothing_and_carries_the_rows_over(local_run):
    root, hashes, first = local_run
    derived = {p: p.stat().st_mtime_ns for p in root.rglob("*.derived.mcap")}
    t0 = time.perf_counter()
    report = root / "report.html"
    made = report.stat().st_mtime_ns
    proc = reprocess_cli(root, "--preset", PRESET, "--json")
    wall = time.perf_counter() - t0
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert doc["workers"] == 0  # no pool started
    assert doc["report"] == str(report) and doc["report_up_to_date"] is True  # nothing it shows changed
    assert report.stat().st_mtime_ns == made
    before, after = rows_by_name(json.loads(first.stdout)["takes"], root), rows_by_name(doc["takes"], root)
    for name, r in after.items():
        assert r["status"] == (UP_TO_DATE if name in GOOD else FAILED)
        assert r["batch"] is None  # no work on it this run
        for c in COLUMNS + ("error", "input_sha256", "made_at"):
            assert r[c] == before[name][c], (name, c)
    assert {p: p.stat().st_mtime_ns for p in derived} == derived
    assert {p: sha256(p) for p in hashes} == hashes
    assert wall < 60  # generous: the bench measures it


def test_text_output_lists_the_failures(local_run):
    root, _, _ = local_run
    reprocess_cli(root, "--preset", PRESET)  # a rerun: its rows are now the summary's
    summary = {p: p.stat().st_mtime_ns for p in (root / "summary.parquet", root / "summary.csv")}
    proc = reprocess_cli(root, "--preset", PRESET)
    assert proc.returncode == 1
    lines = proc.stdout.splitlines()
    assert lines[0].startswith(f"reprocess: {len(GOOD) + len(BROKEN)} takes: 0 processed, 4 up-to-date, 7 failed")
    assert sum(line.startswith(f"failed: {root}") for line in lines) == len(BROKEN)
    assert lines[-2] == f"{root / 'summary.parquet'} and {root / 'summary.csv'} are up to date (these rows)"
    assert lines[-1] == f"{root / 'report.html'} is up to date (made from these files)"
    assert {p: p.stat().st_mtime_ns for p in summary} == summary  # nothing rewritten


def _reprocessed(root, cfg, **kw):
    """An archive run and its report, as ``demoreel reprocess`` makes them one after the other."""
    run = archive.reprocess([root], cfg, **kw)
    return run, archive_report(run, cfg.report)


@pytest.mark.slow
def test_a_changed_take_or_config_is_processed_again_and_force_does_all(tmp_path):
    root = write_archive(tmp_path / "arch", good=("a.mcap", "b.mcap"), broken=False, seconds=3)
    cfg = load_config(preset=PRESET)
    run, report = _reprocessed(root, cfg, workers=1)
    assert [r.status for r in run.rows] == [PROCESSED, PROCESSED] and run.ok
    assert report.path == root / "report.html" and not report.up_to_date
    assert report.path.read_text().count('<section class="take"') == 2
    synthesize("pour", seed=77, duration_s=3).write(root / "c.mcap")
    (root / "b.mcap").unlink()
    synthesize("pour", seed=78, duration_s=3).write(root / "b.mcap")  # same name, other bytes
    run, report = _reprocessed(root, cfg, workers=1)
    assert [r.status for r in run.rows] == [UP_TO_DATE, PROCESSED, PROCESSED]
    assert not report.up_to_date and report.path.read_text().count('<section class="take"') == 3
    # only the [report] thresholds change: no take is processed, the report is written again
    strict = dataclasses.replace(cfg, report=dataclasses.replace(cfg.report, max_discarded_fraction=0.0))
    made = report.path.stat().st_mtime_ns
    run, report = _reprocessed(root, strict, workers=1)
    assert [r.status for r in run.rows] == [UP_TO_DATE] * 3 and run.workers == 0
    assert not report.up_to_date and report.path.stat().st_mtime_ns != made
    assert report.path.read_text().count("max_discarded_fraction") >= 3  # every take crosses it now
    assert _reprocessed(root, strict, workers=1)[1].up_to_date
    other = dataclasses.replace(cfg, clean=dataclasses.replace(cfg.clean, gaussian_sigma=2.0))
    run = archive.reprocess([root], other, workers=1, batch=2)
    assert [r.status for r in run.rows] == [PROCESSED] * 3
    assert sorted(r.timing.batch_takes for r in run.rows) == [1, 2, 2]
    run = archive.reprocess([root], other, workers=1, force=True)
    assert [r.status for r in run.rows] == [PROCESSED] * 3


@pytest.mark.slow
def test_out_mirrors_the_sub_folders_and_holds_the_summary(tmp_path):
    root = write_archive(tmp_path / "arch", good=("x/t.mcap", "y/t.mcap"), broken=False, seconds=3)
    out = tmp_path / "out"
    proc = reprocess_cli(root, "--preset", PRESET, "--out", out, "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert (out / "x/t.derived.mcap").is_file() and (out / "y/t.derived.mcap").is_file()
    assert (out / "summary.parquet").is_file() and not (root / "summary.parquet").exists()
    assert (out / "report.html").is_file() and not (root / "report.html").exists()
    assert not list(root.rglob("*.derived.mcap"))
    assert [r.status for r in read_summary(out / "summary.parquet")] == [PROCESSED, PROCESSED]


def test_finding_takes(tmp_path):
    for name in ("a/1.mcap", "a/b/2.mcap", "a/b/2.derived.mcap", "a/.h/3.mcap", "a/.4.mcap", "c/5.mcap", "c/6.txt"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"")
    names = lambda takes: [str(t.take.relative_to(tmp_path)) for t in takes]
    assert names(archive.find_takes([tmp_path])) == ["a/1.mcap", "a/b/2.mcap", "c/5.mcap"]
    assert names(archive.find_takes([f"{tmp_path}/**/*.mcap"])) == ["a/1.mcap", "a/b/2.mcap", "c/5.mcap"]
    assert names(archive.find_takes([f"{tmp_path}/a/*", tmp_path / "a/1.mcap"])) == ["a/1.mcap", "a/b/2.mcap"]
    takes = archive.find_takes([tmp_path / "a", f"{tmp_path}/c/*.mcap"], out_dir=tmp_path / "o")
    assert [t.derived.relative_to(tmp_path) for t in takes] == [
        Path("o/1.derived.mcap"),
        Path("o/b/2.derived.mcap"),
        Path("o/5.derived.mcap"),
    ]
    assert archive.summary_folder([tmp_path / "a", tmp_path / "c"], None) == tmp_path.resolve()
    assert names(archive.find_takes([tmp_path / "a/.h"])) == ["a/.h/3.mcap"]  # named, a hidden folder is searched
    (tmp_path / "empty").mkdir()
    (tmp_path / "c/1.mcap").write_bytes(b"")
    with pytest.raises(InputError, match="two outputs of this run would share"):
        archive.find_takes([tmp_path / "a", tmp_path / "c"], out_dir=tmp_path / "o")
    for bad, what in (
        (tmp_path / "nope", "no such file or folder"),
        (f"{tmp_path}/*.csv", "matches no take"),
        (tmp_path / "a/b/2.derived.mcap", "not a take"),  # named like a derived file, empty: not demoreel's
        (tmp_path / "c/6.txt", "not a take"),
        (tmp_path / "empty", "holds no take"),
    ):
        with pytest.raises(InputError, match=what):
            archive.find_takes([bad])


def test_only_temporary_files_of_dead_processes_are_removed(tmp_path):
    dead, alive = 999999999, os.getpid()
    names = [f".a.derived.mcap.tmp-{dead}", f".summary.csv.tmp-{dead}", f".b.derived.mcap.tmp-{alive}"]
    names += [f".notes.csv.tmp-{dead}", f"a.derived.mcap.tmp-{dead}"]  # not ours
    for name in names:
        (tmp_path / name).write_bytes(b"x")
    ours = [tmp_path / n for n in ("a.derived.mcap", "b.derived.mcap", "summary.csv", "summary.parquet")]
    removed = remove_stale_temps(*ours)
    assert sorted(p.name for p in removed) == sorted(names[:2])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:])


def test_batches_keep_every_worker_busy_and_respect_the_limits():
    sizes = lambda batches: [len(b) for b in batches]
    assert sizes(archive.plan_batches([1] * 200, 2, 50)) == [50] * 4
    assert sizes(archive.plan_batches([1] * 200, 1, 50)) == [50] * 4
    assert sizes(archive.plan_batches([1] * 7, 2, 50)) == [4, 3]
    assert sizes(archive.plan_batches([1] * 3, 8, 50)) == [1, 1, 1]
    assert sizes(archive.plan_batches([5, 1, 1, 1, 1, 1], 2, 50)) == [1, 5]  # by bytes, not by count
    assert sizes(archive.plan_batches([100] * 10, 2, 50, max_bytes=250)) == [2] * 5
    assert sizes(archive.plan_batches([1000, 1, 1, 1], 2, 50, max_bytes=500)) == [1, 2, 1]
    batches = archive.plan_batches(list(range(1, 30)), 3, 10)
    assert [i for b in batches for i in b] == list(range(29)) and len(batches) % 3 == 0


@pytest.mark.slow
def test_summary_round_trip_and_output_policy(tmp_path):
    stats = dict.fromkeys(COLUMNS) | {
        "label": "pour",
        "frames": 12,
        "duration_s": 0.1 + 0.2,
        "ik_first_pose_solved": True,
    }
    rows = [
        TakeRow(
            "/a.mcap",
            "/a.derived.mcap",
            PROCESSED,
            None,
            stats,
            {"input_sha256": "ab", "made_at": "t"},
            Timing("h:1", 0, 2, 1.5, 1.25),
        ),
        TakeRow("/b.mcap", "/b.derived.mcap", FAILED, "/b.mcap:byte 0: empty file", None, {"input_sha256": "cd"}),
    ]
    pqt, csv_path = tmp_path / "summary.parquet", tmp_path / "summary.csv"
    write_summary(rows, pqt, csv_path, {"config": "{}"})
    back = read_summary(pqt)
    assert [r.flat() for r in back] == [r.flat() for r in rows]
    assert back[0].stats["duration_s"] == 0.1 + 0.2 and back[0].timing == rows[0].timing
    assert not list(tmp_path.glob(".*"))
    (tmp_path / "other.csv").write_text("take,status\n")
    assert file_kind(tmp_path / "other.csv") == "other"
    # an existing file that is not a summary is never replaced: exit 2, untouched
    root = write_archive(tmp_path / "arch", good=("a.mcap",), broken=False, seconds=2)
    (root / "summary.csv").write_text("my own notes\n")
    proc = reprocess_cli(root, "--preset", PRESET)
    assert proc.returncode == 2 and proc.stderr.startswith(f"demoreel: {root / 'summary.csv'}: exists and is not")
    assert (root / "summary.csv").read_text() == "my own notes\n" and not (root / "a.derived.mcap").exists()
    # nor is an HTML file of one's own where the archive report goes
    (root / "summary.csv").unlink()
    (root / "report.html").write_text("<!DOCTYPE html><p>my own report</p>")
    proc = reprocess_cli(root, "--preset", PRESET)
    assert proc.returncode == 2 and proc.stderr.startswith(f"demoreel: {root / 'report.html'}: exists and is not")
    assert (root / "report.html").read_text() == "<!DOCTYPE html><p>my own report</p>"
    assert not (root / "a.derived.mcap").exists() and not (root / "summary.csv").exists()


@pytest.mark.slow
def test_usage_errors_exit_2(tmp_path):
    root = write_archive(tmp_path / "arch", good=("a.mcap",), broken=False, seconds=2)
    for args, what in (
        ((tmp_path / "nothing",), "no such file or folder"),
        ((tmp_path / "arch/*.csv",), "matches no take"),
        ((root, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "--workers is for the local pool"),
        ((root, "--workers", "0"), "--workers"),
        ((root, "--scheduler", "tcp://127.0.0.1:9"), "no Dask scheduler answers there (connection refused)"),
        ((root, "--scheduler", "localhost:port"), "not a Dask scheduler address"),
        ((root, "--config", tmp_path / "missing.toml"), "missing.toml"),
    ):
        proc = reprocess_cli(*args, timeout=120)
        assert proc.returncode == 2 and what in proc.stderr, (args, proc.stderr)
        assert "Traceback" not in proc.stderr
    assert not (root / "a.derived.mcap").exists()


@pytest.mark.slow
def test_a_derived_path_held_by_a_take_is_an_error_row_and_the_take_is_kept(tmp_path):
    root = write_archive(tmp_path / "arch", good=("a.mcap", "b.mcap"), broken=False, seconds=2)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.derived.mcap").write_bytes((root / "b.mcap").read_bytes())  # someone put a take there
    before = sha256(out / "a.derived.mcap")
    run = archive.reprocess([root], load_config(preset=PRESET), out_dir=out, workers=1)
    a, b = run.rows
    assert a.status == ERROR and "a take is never overwritten" in a.error and b.status == PROCESSED
    assert sha256(out / "a.derived.mcap") == before and not run.ok


def test_a_take_failing_inside_a_batch_leaves_the_others_their_batch(tmp_path):
    root = write_archive(tmp_path / "arch", good=("a.mcap", "c.mcap"), broken=False, seconds=2)
    (root / "b.mcap").write_bytes(b"\x89MCAP0\r\n broken")
    takes = archive.find_takes([root])
    cfg = load_config(preset=PRESET)
    batch = archive.Batch(0, tuple(archive.BatchTake(str(t.take), str(t.derived), "x") for t in takes), cfg, False)
    rows = archive.process_batch(batch)
    assert [r.status for r in rows] == [PROCESSED, FAILED, PROCESSED]
    assert [r.timing.batch_takes for r in rows] == [3, 3, 3]
    assert rows[1].error.startswith(f"{root / 'b.mcap'}:byte") and rows[1].stats is None


# --------------------------------------- a session folder: each take's config, globs, worse results


@pytest.mark.slow
def test_a_session_of_two_demonstrations_gets_each_take_its_config_and_never_worse_results(tmp_path):
    root = write_archive(tmp_path / "s01", good=("a.mcap", "b.mcap"), broken=False, seconds=3)  # pick-place, pour
    run = archive.reprocess([root], ConfigRequest.of(), workers=1)
    assert [r.status for r in run.rows] == [PROCESSED, PROCESSED], [r.error for r in run.rows]
    for r, preset in zip(run.rows, ("pick-place", "pour"), strict=True):
        assert r.config_origin == f"preset {preset} (the take's label)"
        made = json.loads(read_provenance(Path(r.derived))["config"])
        assert made["clean"]["offsets"] == list(load_config(preset=preset).clean.offsets)
    made = {Path(r.derived): sha256(Path(r.derived)) for r in run.rows}
    again = archive.reprocess([root], ConfigRequest.of(), workers=1)  # nothing on the command line: as recorded
    assert [r.status for r in again.rows] == [UP_TO_DATE] * 2 and again.workers == 0
    assert all(r.config_origin == f"recorded in {r.derived}" for r in again.rows)
    worse = archive.reprocess([root], ConfigRequest.of(overrides=["clean.offsets=[2,2,2]"]), workers=1)
    assert [r.status for r in worse.rows] == [KEPT, KEPT] and not worse.ok
    for r in worse.rows:
        assert r.error.startswith(f"{r.derived}: kept: the new results are worse (IK solved 0 of ")
        assert r.stats["ik_solved"] == r.stats["ik_poses"]  # the row is the file that was kept
    assert {p: sha256(p) for p in made} == made
    # a shell glob over the folder: the derived files and the summaries are passed over
    args = sorted(root.iterdir())
    proc = reprocess_cli(*args, "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["counts"]["up-to-date"] == 2 and doc["skipped"] == {"derived": 2, "summary": 2}
    assert "skipped 2 derived files, 2 summaries among the arguments (not takes)" in proc.stderr
    assert "config: 2 takes recorded in the take's derived file" in proc.stderr
    proc = reprocess_cli(*[a for a in args if a.name.startswith(("summary", "a.derived"))])
    assert proc.returncode == 2 and "no take among the arguments" in proc.stderr


def test_demoreels_outputs_named_among_the_arguments_are_passed_over(processed, tmp_path):
    take, derived = processed
    found = archive.find_archive([take, derived])
    assert [t.take for t in found.takes] == [take.resolve()] and found.skipped == {"derived": 1}
    assert found.named == [take]
    with pytest.raises(InputError, match="no take among the arguments, only demoreel's own outputs"):
        archive.find_archive([derived])


def _progress_of_one_batch(root: Path, **where) -> list:
    """What a run of three takes (one batch per worker) tells, in order: ("progress", phase,
    take, step, done) and ("rows", {take: status})."""
    events: list = []
    archive.reprocess(
        [root],
        load_config(preset=PRESET),
        batch=3,
        on_progress=lambda p: events.append(("progress", p.phase, Path(p.take).name, p.step, p.done)),
        on_rows=lambda rows, total: events.append(("rows", {Path(r.take).name: r.status for r in rows})),
        **where,
    )
    return events


def _check_progress_per_take(events: list, steps: tuple[str, ...] = ("clean", "ik", "dmp", "written")) -> None:
    """Every take was checked, and its ``steps`` were told while its batch ran, not at its end;
    the count only grows."""
    takes = ("a.mcap", "b.mcap", "c.mcap")
    checking = [e for e in events if e[:2] == ("progress", archive.CHECKING)]
    assert [e[2] for e in checking] == list(takes)
    rows = {name: (i, status) for i, e in enumerate(events) if e[0] == "rows" for name, status in e[1].items()}
    assert {name: status for name, (_, status) in rows.items()} == dict.fromkeys(takes, PROCESSED)
    for take in takes:
        end = rows[take][0]
        told = {e[3] for e in events[:end] if e[:3] == ("progress", archive.PROCESSING, take)}
        assert told >= set(steps), (take, told)
    done = [e[4] for e in events if e[:2] == ("progress", archive.PROCESSING)]
    assert done == sorted(done) and done[0] == 0.25 and done[-1] == 3.0


@pytest.mark.slow
def test_progress_moves_per_take_on_the_local_pool(tmp_path):
    root = write_archive(tmp_path / "arch", good=("a.mcap", "b.mcap", "c.mcap"), broken=False, seconds=2)
    _check_progress_per_take(_progress_of_one_batch(root, workers=1))


# ------------------------------------------------------------------- interrupted and killed runs


def resumable_archive(root: Path) -> Path:
    return write_archive(root, good=tuple(f"t{i}.mcap" for i in range(8)), broken=False, seconds=10)


def check_resumed(root: Path, finished: dict[Path, int]) -> None:
    """No partial derived file; the next run processes exactly the takes the killed one did not
    finish and leaves the finished ones alone."""
    for p in root.glob("*.derived.mcap"):
        assert len(rosbags_messages(p)["/ik/status"]) > 0  # every derived file there is whole
    run = archive.reprocess([root], load_config(preset=PRESET), workers=1)
    status = {Path(r.derived): r.status for r in run.rows}
    assert {p for p, s in status.items() if s == UP_TO_DATE} == set(finished)
    assert {p for p, s in status.items() if s == PROCESSED} == set(status) - set(finished)
    assert {p: p.stat().st_mtime_ns for p in finished} == finished
    assert not list(root.glob(".*.tmp-*")) and run.ok


def derived_so_far(root: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in root.glob("*.derived.mcap")}


@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigint", "kill9"])
def test_a_killed_run_leaves_no_partial_file_and_the_next_resumes(tmp_path, how):
    root = resumable_archive(tmp_path / "arch")
    proc = spawn_cli(root, "--preset", PRESET, "--workers", "2", "--batch", "1")
    wait_for(lambda: len(derived_so_far(root)) >= 2 or proc.poll() is not None, what="two derived files")
    assert proc.poll() is None, proc.communicate()
    workers = psutil.Process(proc.pid).children()
    if how == "sigint":
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130 and "interrupted after" in err and "Traceback" not in err, err
        assert not list(root.glob(".*.tmp-*"))  # the workers dropped what they were writing
    else:
        proc.kill()
        _, err = proc.communicate(timeout=60)  # the workers share its stderr: they went quietly
        assert "Traceback" not in err, err
    _, alive = psutil.wait_procs(workers, timeout=30)  # no orphan goes on writing
    assert not alive
    finished = derived_so_far(root)
    assert 2 <= len(finished) < 8
    assert not (root / "summary.parquet").exists()
    check_resumed(root, finished)


@pytest.mark.slow
def test_a_killed_local_worker_is_replaced_and_its_batch_retried(tmp_path):
    root = resumable_archive(tmp_path / "arch")
    reference = tmp_path / "ref"
    archive.reprocess([root], load_config(preset=PRESET), out_dir=reference, workers=1, batch=8)
    proc = spawn_cli(root, "--preset", PRESET, "--workers", "2", "--batch", "1", "--json")
    workers = lambda: [p for p in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(p.cmdline())]
    wait_for(lambda: len(derived_so_far(root)) >= 1 and len(workers()) == 2, what="a derived file")
    victim = workers()[0]
    victim.kill()
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    rows = json.loads(out)["takes"]
    assert [r["status"] for r in rows] == [PROCESSED] * 8
    assert not victim.is_running()
    for r in rows:
        assert messages(Path(r["derived"])) == messages(reference / Path(r["derived"]).name)


def die_the_first_time(flag: str) -> str:
    """A task whose worker dies (SIGKILL) the first time it runs it, and the third time too when
    the flag's name says so; the spawned workers import it from this module."""
    path = Path(flag)
    tries = int(path.read_text()) + 1 if path.exists() else 1
    path.write_text(str(tries))
    if tries == 1 or "always" in path.name:
        os.kill(os.getpid(), signal.SIGKILL)
    return f"{path.name} after {tries} tries"


@pytest.mark.slow
def test_the_local_pool_retries_a_task_whose_worker_died_and_gives_up_after_three(tmp_path):
    from demoreel.pipeline.archive.pool import MAX_TRIES, LocalPool

    tasks = [str(tmp_path / name) for name in ("a", "always", "b", "c")]
    done, lost = {}, {}
    LocalPool(2).run(die_the_first_time, tasks, done.__setitem__, lost.__setitem__)
    assert done == {0: "a after 2 tries", 2: "b after 2 tries", 3: "c after 2 tries"}
    assert lost == {1: f"its worker process died {MAX_TRIES} times (last killed by SIGKILL)"}
    assert (tmp_path / "always").read_text() == str(MAX_TRIES)
    assert not [p for p in psutil.Process().children() if "spawn_main" in " ".join(p.cmdline())]


# ------------------------------------------------------------------------------ on a Dask cluster


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as c,
        Client(c) as client,
    ):
        yield c, client


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_run_message_for_message(local_run, cluster, tmp_path):
    root, hashes, first = local_run
    c, _ = cluster
    out = tmp_path / "dask"
    proc = reprocess_cli(root, "--preset", PRESET, "--scheduler", c.scheduler_address, "--out", out, "--json")
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["scheduler"] == c.scheduler_address and doc["workers"] == 2
    local, remote = rows_by_name(json.loads(first.stdout)["takes"], root), rows_by_name(doc["takes"], root)
    assert set(local) == set(remote)
    for name, r in remote.items():
        assert (r["status"], r["error"]) == (local[name]["status"], local[name]["error"])
        for col in COLUMNS:
            assert r[col] == local[name][col], (name, col)
        if r["status"] == PROCESSED:
            assert messages(Path(r["derived"])) == messages(Path(local[name]["derived"]))
            assert Path(r["derived"]).is_relative_to(out)
    assert doc["report"] == str(out / "report.html") and file_kind(out / "report.html") == REPORT
    assert {p: sha256(p) for p in hashes} == hashes


@pytest.mark.slow
def test_a_killed_dask_worker_has_its_tasks_retried_and_the_outputs_are_the_same(cluster, tmp_path):
    c, client = cluster
    root = resumable_archive(tmp_path / "arch")
    cfg = load_config(preset=PRESET)
    reference = tmp_path / "ref"
    archive.reprocess([root], cfg, out_dir=reference, workers=1, batch=8)
    result: dict = {}

    def run() -> None:
        try:
            result["run"] = archive.reprocess([root], cfg, scheduler=c.scheduler_address, batch=1)
        except BaseException as err:  # shown by the assertion below
            result["error"] = err

    thread = threading.Thread(target=run)
    thread.start()
    wait_for(lambda: len(derived_so_far(root)) >= 1 or not thread.is_alive(), what="a derived file")
    pids = client.run(os.getpid)
    busy = {w for w, tasks in client.processing().items() if tasks}
    victim = pids[sorted(busy)[0]] if busy else next(iter(pids.values()))
    psutil.Process(victim).kill()
    thread.join(300)
    assert "error" not in result, result.get("error")
    run = result["run"]
    assert [r.status for r in run.rows] == [PROCESSED] * 8 and run.ok
    assert not psutil.pid_exists(victim) or psutil.Process(victim).status() == psutil.STATUS_ZOMBIE
    for r in run.rows:
        assert messages(Path(r.derived)) == messages(reference / Path(r.derived).name)
    np.testing.assert_equal(len(list(root.glob(".*.tmp-*"))), 0)


@pytest.mark.slow
def test_progress_moves_per_take_on_a_dask_cluster(cluster, tmp_path):
    c, _ = cluster
    root = write_archive(tmp_path / "arch", good=("a.mcap", "b.mcap", "c.mcap"), broken=False, seconds=2)
    events = _progress_of_one_batch(root, scheduler=c.scheduler_address)
    # events come over the scheduler, apart from the result: wait for the last of them
    wait_for(lambda: sum(e[3] == "written" for e in events if e[0] == "progress") == 3, what="every take's news")
    _check_progress_per_take(events, ("clean", "ik"))  # seconds before its end; the last writes may come after


_FAULTS = """
import resource, sys
import numpy as np
from demoreel.pipeline.archive.pool import plain_heap
if sys.argv[1] == "plain":
    plain_heap()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(200):
    np.ones(1 << 17)  # 1 MiB, freed at once
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_dask_workers_heap_does_not_map_every_array_anew():
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536: then each 1 MiB array is mapped and its
    # 256 pages faulted in again; plain_heap (what a task on a Dask worker calls first) keeps
    # such arrays on the heap
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    faults = {
        mode: int(
            subprocess.run(
                [sys.executable, "-c", _FAULTS, mode], env=env, capture_output=True, text=True, check=True
            ).stdout
        )
        for mode in ("dask", "plain")
    }
    assert faults["dask"] > 200 * 200  # every array faulted in anew
    assert faults["plain"] < 5_000, faults


# --- issue 18: schedulers that do not answer --------------------------------------------------


def _serve(reply: bytes | None):
    """A TCP server on a free loopback port that sends ``reply`` to each connection (None:
    nothing, as an HTTP server waits for a request); returns its address and a stop."""
    import socket

    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()
    kept = []

    def accept() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            kept.append(conn)
            if reply is not None:
                conn.sendall(reply)

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()

    def close() -> None:
        stop.set()
        thread.join()
        for c in kept:
            c.close()
        server.close()

    return f"tcp://127.0.0.1:{server.getsockname()[1]}", close


@pytest.mark.parametrize(
    "reply, what",
    [(None, "nothing within 0.5 s of connecting"), (b"HTTP/1.1 400 Bad Request\r\n\r\n", "does not speak Dask")],
)
def test_a_scheduler_address_that_answers_no_dask_is_one_line_at_once(reply, what):
    # a TimeoutError traceback after 20 s, or a hang on an HTTP server
    from demoreel.pipeline.archive.pool import probe_scheduler

    address, close = _serve(reply)
    try:
        with pytest.raises(InputError, match=what) as err:
            probe_scheduler(address, timeout_s=0.5)
        assert err.value.path == address
    finally:
        close()


@pytest.mark.slow
def test_reprocess_on_an_http_server_is_one_line(tmp_path):
    root = write_archive(tmp_path / "arch", good=("t.mcap",), broken=False, seconds=3)
    address, close = _serve(None)
    try:
        proc = reprocess_cli(root, "--scheduler", address)
    finally:
        close()
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        f"demoreel: {address}: no Dask scheduler answers there (nothing within 5 s of connecting)"
    ]
