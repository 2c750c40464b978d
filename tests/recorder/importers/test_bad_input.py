"""Bad input through the real CLI: exit 2, one stderr line ``demoreel: FILE:PLACE: what``,
no traceback, and nothing left behind (neither the output nor a temporary file)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from helpers.takes import write_ntu

from demoreel.recorder.importers import formats as importers
from demoreel.schemas.errors import InputError
from demoreel.schemas.writer import McapWriter

HEADER = (
    "timestamp,SpineBase_x,SpineBase_y,SpineBase_z,SpineBase_state,WristRight_x,WristRight_y,"
    "WristRight_z,WristRight_state,HandRight_x,HandRight_y,HandRight_z,HandRight_state,"
    "ThumbRight_x,ThumbRight_y,ThumbRight_z,ThumbRight_state"
)


def _row(t: str, state: str = "2", cell: str = "0.5") -> str:
    return ",".join([t] + [cell, "0.1", "2.0", state] * 4)


def _csv(*rows: str, header: str = HEADER) -> str:
    return "\n".join([header, *rows]) + "\n"


GOOD_ROWS = [_row(f"{k / 30:.6f}") for k in range(6)]


def _ntu_text(tmp_path: Path) -> str:
    write_ntu(tmp_path / "src.skeleton", [[5], [5, 6], [5]], np.random.default_rng(0))
    return (tmp_path / "src.skeleton").read_text()


def _replace_line(text: str, number: int, new: str) -> str:
    lines = text.split("\n")
    lines[number - 1] = new
    return "\n".join(lines)


CSV_CASES = {
    "empty": ("", "line 1", "empty file"),
    "blank": ("\n\n  \n", "line 1", "empty file"),
    "binary": ("\x89PNG\r\n\x1a\n", "line 1", "not a Kinect CSV"),
    "header only": (_csv(), "line 2", "no frames"),
    "missing required joints": (
        _csv("0.0,1,2,3", header="timestamp,SpineBase_x,SpineBase_y,SpineBase_z"),
        "line 1",
        "missing required joints: WristRight, HandRight, ThumbRight",
    ),
    "no time column": (_csv(*GOOD_ROWS, header=HEADER.replace("timestamp", "frame")), "line 1", "not a Kinect CSV"),
    "unknown joint": (
        _csv(*[r + ",1,2,3" for r in GOOD_ROWS], header=HEADER + ",Tail_x,Tail_y,Tail_z"),
        "line 1",
        "'Tail' is not a Kinect v2 joint",
    ),
    "axis missing": (
        _csv(*[r + ",1" for r in GOOD_ROWS], header=HEADER + ",Head_x"),
        "line 1",
        "joint Head has no column Head_y, Head_z",
    ),
    "repeated column": (
        _csv(*[r + ",1" for r in GOOD_ROWS], header=HEADER + ",wristright_X"),
        "line 1",
        "repeats column",
    ),
    "non-monotonic": (_csv(*GOOD_ROWS[:4], _row("0.05"), *GOOD_ROWS[5:]), "line 6", "goes back"),
    "duplicate stamp": (_csv(*GOOD_ROWS[:3], GOOD_ROWS[2], *GOOD_ROWS[4:]), "line 5", "repeats the one on line 4"),
    "text in time": (
        _csv(*GOOD_ROWS[:2], _row("soon"), *GOOD_ROWS[3:]),
        "line 4",
        "column timestamp: 'soon' is not a number",
    ),
    "empty time": (_csv(*GOOD_ROWS[:2], _row(""), *GOOD_ROWS[3:]), "line 4", "no time stamp"),
    "text in position": (
        _csv(*GOOD_ROWS[:4], _row("0.2", cell="x1"), *GOOD_ROWS[5:]),
        "line 6",
        "column SpineBase_x: 'x1' is not a number",
    ),
    "NaN where tracked": (
        _csv(*GOOD_ROWS[:1], _row("0.04", cell="nan"), *GOOD_ROWS[2:]),
        "line 3",
        "column SpineBase_x: no number (empty or NaN) but SpineBase is tracked (state 2)",
    ),
    "NaN where inferred": (
        _csv(*GOOD_ROWS[:1], _row("0.04", state="1", cell="nan"), *GOOD_ROWS[2:]),
        "line 3",
        "inferred",
    ),
    "bad state": (_csv(*GOOD_ROWS[:3], _row("0.1", state="7"), *GOOD_ROWS[4:]), "line 5", "7 is not a tracking state"),
    "too many fields": (
        _csv(*GOOD_ROWS[:2], GOOD_ROWS[2] + ",9", *GOOD_ROWS[3:]),
        "line 4",
        "18 fields, the header has 17",
    ),
    "blank line inside": (_csv(*GOOD_ROWS[:2], "", *GOOD_ROWS[2:]), "line 4", "empty line"),
    "row cut short": (
        _csv(*GOOD_ROWS[:2], GOOD_ROWS[2].rsplit(",", 3)[0], *GOOD_ROWS[3:]),
        "line 4",
        "column ThumbRight_state: no tracking state",
    ),
    "negative time": (_csv(_row("-0.5"), *GOOD_ROWS[1:]), "line 2", "outside the 0 to"),
    "a jump to the epoch": (
        _csv(*GOOD_ROWS[:5], _row("1700000000.0")),
        "line 7",
        "more than --max-jump 60 s: not one take",
    ),
    "body id past 64 bits": (
        _csv(*[r + (",2e64" if k == 3 else ",5") for k, r in enumerate(GOOD_ROWS)], header=HEADER + ",body_id"),
        "line 5",
        "column body_id: '2e64' is not a body id",
    ),
    "body id text": (
        _csv(*[r + (",x" if k == 3 else ",5") for k, r in enumerate(GOOD_ROWS)], header=HEADER + ",body_id"),
        "line 5",
        "column body_id: 'x' is not a body id",
    ),
}


def _assert_rejected(proc, path: Path, place: str, what: str, out_dir: Path) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    prefix = f"demoreel: {path}:{place}: " if place else f"demoreel: {path}: "
    assert lines[0].startswith(prefix), (lines[0], prefix)
    assert what in lines[0], lines[0]
    assert list(out_dir.iterdir()) == [], "output or temporary file left behind"


@pytest.fixture
def out_dir(tmp_path):
    """An empty folder for outputs: a rejected input must leave it empty."""
    d = tmp_path / "out"
    d.mkdir()
    return d


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CSV_CASES))
def test_bad_kinect_csv(tmp_path, out_dir, cli, case):
    text, place, what = CSV_CASES[case]
    src = tmp_path / "in.csv"
    src.write_text(text)
    _assert_rejected(cli("import", src, "-o", out_dir / "take.mcap"), src, place, what, out_dir)


def test_the_good_rows_are_good(tmp_path, cli):
    """The cases above fail for their one defect: the rows they start from import fine."""
    src = tmp_path / "in.csv"
    src.write_text(_csv(*GOOD_ROWS))
    assert cli("import", src, "-o", tmp_path / "t.mcap").returncode == 0


NTU_CASES = {
    # the source file: 3 frames, body 5 in all, body 6 in frame 1; 27 lines per body
    "truncated in a joint list": (
        lambda t: "\n".join(t.split("\n")[:40]),
        "line 41",
        "frame 1: body 0: file ends after",
    ),
    "truncated before a frame": (
        lambda t: "\n".join(t.split("\n")[:84]),
        "line 85",
        "frame 2: file ends where the body count should be",
    ),
    "text in a joint": (
        lambda t: _replace_line(t, 11, "0.1 abc 2.0 1 2 3 4 0.5 0.5 0.5 0.5 2"),
        "line 11",
        "frame 0: joint WristLeft: 'abc' is not a number",
    ),
    "short joint line": (
        lambda t: _replace_line(t, 12, "0.1 0.2"),
        "line 12",
        "frame 0: joint HandLeft: 2 fields, expected 12",
    ),
    "bad joint count": (lambda t: _replace_line(t, 4, "20"), "line 4", "20 joints, Kinect v2 has 25"),
    "bad frame count": (lambda t: _replace_line(t, 1, "three"), "line 1", "frame count 'three'"),
    "trailing text": (lambda t: t + "\n1\n", "line 114", "text after the last of 3 frames"),
    "body id past 64 bits": (
        lambda t: _replace_line(t, 3, "18446744073709551616 0 1 2 1 2 0 0.01 -0.02 2"),
        "line 3",
        "the bodyID (an unsigned 64-bit integer)",
    ),
    "body id in other digits": (
        lambda t: _replace_line(t, 3, "\uff15 0 1 2 1 2 0 0.01 -0.02 2"),
        "line 3",
        "the bodyID (an unsigned 64-bit integer)",
    ),
}


@pytest.mark.parametrize("case", list(NTU_CASES))
def test_bad_ntu(tmp_path, out_dir, cli, case):
    edit, place, what = NTU_CASES[case]
    src = tmp_path / "in.skeleton"
    src.write_text(edit(_ntu_text(tmp_path)))
    _assert_rejected(cli("import", src, "-o", out_dir / "t.mcap", "--format", "ntu"), src, place, what, out_dir)


def test_ntu_body_that_is_not_there(tmp_path, out_dir, cli):
    src = tmp_path / "in.skeleton"
    src.write_text(_ntu_text(tmp_path))
    _assert_rejected(
        cli("import", src, "-o", out_dir / "t.mcap", "--body", "2"), src, "", "no body 2: the file has 2", out_dir
    )


@pytest.mark.parametrize(
    "content, place, what",
    [
        (b"", "byte 0", "empty file"),
        (b"timestamp,SpineBase_x\n0,1\n", "byte 0", "not an MCAP file"),
        (
            b"\x89MCAP0\r\n\x01\x1a\x00\x00\x00\x00\x00\x00\x00\x04\x00\x00\x00ros2\x0e\x00\x00\x00demoreel 0.1.0",
            "byte 43",
            "nothing to recover",
        ),
    ],
)
def test_bad_recover_input(tmp_path, out_dir, cli, content, place, what):
    src = tmp_path / "in.mcap"
    src.write_bytes(content)
    _assert_rejected(cli("recover", src, "-o", out_dir / "fixed.mcap"), src, place, what, out_dir)


def test_recover_missing_file_names_both_candidates(tmp_path, out_dir, cli):
    _assert_rejected(
        cli("recover", tmp_path / "gone.mcap", "-o", out_dir / "x.mcap"),
        tmp_path / "gone.mcap",
        "",
        "no such file (nor gone.mcap.part)",
        out_dir,
    )


def test_failure_while_writing_leaves_nothing(tmp_path, out_dir, monkeypatch):
    """An error after the writer opened its temporary file removes it."""
    src = tmp_path / "in.csv"
    src.write_text(_csv(*GOOD_ROWS))
    wrote = []
    real_write = McapWriter.write_interleaved

    def failing(self, *args, **kw):
        wrote.append(self.temp_path)
        assert self.temp_path.exists()
        real_write(self, *args, **kw)
        raise OSError("disk full")

    monkeypatch.setattr(McapWriter, "write_interleaved", failing)
    with pytest.raises(OSError, match="disk full"):
        importers.import_take(src, out_dir / "t.mcap")
    assert wrote and list(out_dir.iterdir()) == []


def test_existing_outputs_are_never_overwritten(tmp_path, cli):
    src = tmp_path / "in.csv"
    src.write_text(_csv(*GOOD_ROWS))
    out = tmp_path / "out"
    out.mkdir()
    for name in ("t.mcap", "fixed.mcap"):
        (out / name).write_bytes(b"precious")
    for args, target in (
        (("import", src, "-o", out / "t.mcap"), out / "t.mcap"),
        (("recover", out / "t.mcap", "-o", out / "fixed.mcap"), out / "fixed.mcap"),
    ):
        proc = cli(*args)
        assert proc.returncode == 2 and proc.stderr.startswith(f"demoreel: {target}: exists"), proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["fixed.mcap", "t.mcap"]
    assert {p.read_bytes() for p in out.iterdir()} == {b"precious"}


def test_output_may_not_replace_the_input(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text(_csv(*GOOD_ROWS))
    with pytest.raises(InputError, match="overwrite the input"):
        importers.import_take(src, src)
    assert src.read_text() == _csv(*GOOD_ROWS)
    assert sorted(os.listdir(tmp_path)) == ["in.csv"]
