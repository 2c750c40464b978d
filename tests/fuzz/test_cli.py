"""Fuzzing the CLI: every command that reads a file someone else wrote (info, inspect,
view --save, process, recover, report, plan, experiments, export baxter-csv, reprocess), run
on broken takes and derived files of every kind the library-level fuzz tests make.

Each run exits 0, or 2 with one ``demoreel: FILE:PLACE: what`` line (report and reprocess:
1 with one line per take that could not be read), never with a traceback; the inputs keep
their bytes and nothing is left beside them. Most runs call ``demoreel.cli.main`` in this
process (the exit status and stderr it returns are the command's); one per command is a
real subprocess of the installed entry point."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import pytest
from helpers.cli import run_cli
from helpers.fuzz import fuzz_settings, mutated, rewrite_mcap
from helpers.takes import digests
from hypothesis import given
from hypothesis import strategies as hs

from demoreel.cli import main
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import sha256_file

# command -> its arguments for a folder holding t.mcap and t.derived.mcap; OUT is a new output
COMMANDS = {
    "info take": ["info", "t.mcap"],
    "info derived": ["info", "--json", "t.derived.mcap"],
    "inspect": ["inspect", "t.mcap", "--at", "0.5"],
    "view --save": ["view", "t.mcap", "--save", "OUT.rrd"],
    "process": ["process", "t.mcap", "-o", "OUT"],
    "recover": ["recover", "t.mcap", "-o", "OUT.mcap"],
    "report": ["report", "t.mcap", "-o", "OUT.html"],
    "plan": ["plan", "t.derived.mcap", "--name", "fuzz", "--goal-offset", "0,0.02,0"],
    "experiments": ["experiments", "t.derived.mcap"],
    "export": ["export", "baxter-csv", "t.derived.mcap", "--plan", "reproduce", "-o", "OUT.csv"],
    "reprocess": ["reprocess", ".", "--out", "OUT", "--workers", "1"],
}
# what each command reads of the two: a case that breaks the other file is not its case
READS = dict.fromkeys(COMMANDS, ("take",)) | dict.fromkeys(
    ("info derived", "plan", "experiments", "export"), ("derived",)
)
READS["inspect"] = READS["view --save"] = READS["report"] = ("take", "derived")
# the commands whose status 1 says some take could not be read (its line printed)
PARTIAL = {"report", "reprocess"}


def _cases(take: Path, derived: Path) -> dict[str, tuple[str, bytes]]:
    """Broken files, each (which one it replaces, its bytes): one of each kind of damage."""
    t, d = take.read_bytes(), derived.read_bytes()
    flipped = bytearray(t)
    flipped[len(t) // 3] ^= 0x10
    contents = read_mcap(take)
    deep = {**contents.metadata, "layout.kinect_v2": {"joints": "[" * 5000}}
    with tempfile.TemporaryDirectory() as tmp:
        deep_take = rewrite_mcap(contents, Path(tmp, "a.mcap"), metadata=deep).read_bytes()
        dc = read_mcap(derived)
        meta = {**dc.metadata, "provenance": {**dc.metadata["provenance"], "config": "[1, 2]"}}
        bad_prov = rewrite_mcap(dc, Path(tmp, "b.mcap"), metadata=meta).read_bytes()
        status = dc.channels["/ik/status"].payloads
        pairs = rewrite_mcap(dc, Path(tmp, "c.mcap"), payloads={"/ik/status": status[:-1]}).read_bytes()
    return {
        "take bit flip": ("take", bytes(flipped)),
        "take cut in a chunk": ("take", t[: len(t) * 2 // 3]),
        "take of random bytes": ("take", b"\x89MCAP0\r\n" + bytes(range(256)) * 4),
        "take with a joint list nested too deeply": ("take", deep_take),
        "derived bit flip": ("derived", d[:100] + bytes([d[100] ^ 1]) + d[101:]),
        "derived cut": ("derived", d[: len(d) // 2]),
        "derived provenance config a list": ("derived", bad_prov),
        "derived IK statuses without their pairs": ("derived", pairs),
    }


@pytest.fixture(scope="module")
def pair(processed) -> tuple[Path, Path]:
    return processed


def _folder(pair: tuple[Path, Path], broken: str, data: bytes, into: Path) -> None:
    """``into`` with t.mcap and t.derived.mcap, ``broken`` (``take``/``derived``) replaced by
    ``data``; the intact derived file names the take's bytes in its provenance."""
    take, derived = pair
    shutil.copy(take, into / "t.mcap")
    contents = read_mcap(derived)
    meta = {**contents.metadata, "provenance": {**contents.metadata["provenance"], "input": "t.mcap"}}
    rewrite_mcap(contents, into / "t.derived.mcap", metadata=meta)
    (into / ("t.mcap" if broken == "take" else "t.derived.mcap")).write_bytes(data)
    assert broken == "take" or sha256_file(into / "t.mcap") == meta["provenance"]["input_sha256"]


def _args(name: str, folder: Path, out: Path) -> list[str]:
    """The command's arguments with its files in ``folder`` and its outputs in ``out``."""

    def path(a: str) -> str:
        if "OUT" in a:
            return str(out / a.replace("OUT", "out"))
        return str(folder / a) if a in ("t.mcap", "t.derived.mcap", ".") else a

    return [path(a) for a in COMMANDS[name]]


def _check_status(name: str, status: int, err: str) -> None:
    assert "Traceback" not in err, err
    # reprocess's progress and which config its takes got are not errors
    lines = [line for line in err.strip().splitlines() if not line.startswith(("reprocess:", "config:"))]
    if status == 2:
        assert len(lines) == 1 and lines[0].startswith("demoreel: "), (name, err)
    elif status == 1:  # report: a line per take; reprocess: its rows say why (on stdout)
        assert name in PARTIAL and all(line.startswith("demoreel: ") for line in lines), (name, err)
    else:
        assert status == 0, (name, status, err)


def _run_in_process(name: str, folder: Path, out: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    status = main(_args(name, folder, out))
    return status, capsys.readouterr().err


@pytest.mark.parametrize("case", range(8))
def test_every_command_on_each_broken_file_is_one_line_or_reads_it(pair, case, tmp_path, capsys):
    name_of_case, (broken, data) = list(_cases(*pair).items())[case]
    folder, out = tmp_path / "in", tmp_path / "out"
    folder.mkdir(), out.mkdir()
    _folder(pair, broken, data, folder)
    before = digests(folder)
    for name in COMMANDS:
        if broken not in READS[name]:
            continue
        status, err = _run_in_process(name, folder, out, capsys)
        _check_status(name, status, err)
        if any(
            w in name_of_case for w in ("flip", "cut", "random")
        ):  # bytes no CRC vouches for: only recover takes them
            assert status != 0 or name == "recover", (name_of_case, name, err)
        after = digests(folder)
        assert after == before, (name_of_case, name)
        assert not [p for p in out.rglob("*") if ".tmp-" in p.name], (name_of_case, name)


@pytest.mark.slow
@fuzz_settings(25)
@given(data=hs.data())
def test_commands_on_changed_messages_are_one_line_or_read(pair, data, capsys):
    """Messages of one channel changed at random (as ``test_fuzz_contents``), then a command
    that reads that file: the light ones (no IK), so that many cases fit in a CI run."""
    which = data.draw(hs.sampled_from(["take", "derived"]))
    contents = read_mcap(pair[0] if which == "take" else pair[1])
    topic = data.draw(hs.sampled_from(sorted(contents.channels)))
    payloads = list(contents.channels[topic].payloads)
    payloads[data.draw(hs.integers(0, len(payloads) - 1))] = data.draw(mutated(payloads))
    name = data.draw(
        hs.sampled_from(
            [n for n in ("info take", "info derived", "inspect", "report", "export", "recover") if which in READS[n]]
        )
    )
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        folder, out = Path(a), Path(b)
        with tempfile.TemporaryDirectory() as tmp:
            broken = rewrite_mcap(contents, Path(tmp, "x.mcap"), payloads={topic: payloads}).read_bytes()
        _folder(pair, which, broken, folder)
        if which == "take":  # the derived file names the changed take's bytes: the pair belongs together
            d = read_mcap(folder / "t.derived.mcap")
            meta = {
                **d.metadata,
                "provenance": {**d.metadata["provenance"], "input_sha256": sha256_file(folder / "t.mcap")},
            }
            rewrite_mcap(d, folder / "t.derived.mcap.new", metadata=meta).replace(folder / "t.derived.mcap")
        before = digests(folder)
        status, err = _run_in_process(name, folder, out, capsys)
        _check_status(name, status, err)
        assert digests(folder) == before
        assert not [p for p in out.rglob("*") if ".tmp-" in p.name]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_command_as_a_subprocess_on_a_broken_file(pair, name, tmp_path):
    """The real entry point, once per command: what the in-process runs stand for."""
    broken = "take" if "take" in READS[name] else "derived"
    case = "take bit flip" if broken == "take" else "derived IK statuses without their pairs"
    folder, out = tmp_path / "in", tmp_path / "out"
    folder.mkdir(), out.mkdir()
    _folder(pair, broken, _cases(*pair)[case][1], folder)
    before = digests(folder)
    proc = run_cli(*_args(name, folder, out), cwd=folder)
    _check_status(name, proc.returncode, proc.stderr)
    if name == "info derived":  # info reads the MCAP file, not how its channels fit together
        assert proc.returncode == 0 and json.loads(proc.stdout)["kind"] == "derived"
    elif name == "recover":  # it keeps the chunks whose CRC holds, and says the file was damaged
        assert proc.returncode == 0 and "failed their CRC" in proc.stdout, proc.stdout
    else:
        assert proc.returncode in (1, 2), (name, proc.returncode, proc.stderr)
    assert digests(folder) == before and not [p for p in out.rglob("*") if ".tmp-" in p.name]
