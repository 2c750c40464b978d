"""A researcher's first day, as the commands print it: results never silently replaced, the
config in plain sight, folders that glob, output a person can read. Each test failed before
its fix (issue 19)."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
from helpers.cli import run_cli


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    """The issue's take: `synth pick-place --seed 3`, processed with its preset."""
    folder = tmp_path_factory.mktemp("s01")
    run_cli("synth", "pick-place", "-o", folder / "pp.mcap", "--seed", "3", check=True)
    run_cli("process", folder / "pp.mcap", "--preset", "pick-place", check=True)
    return folder


@pytest.mark.slow
def test_a_second_process_keeps_the_recorded_config_and_a_worse_one_keeps_the_old_file(session, tmp_path):
    take, derived = session / "pp.mcap", session / "pp.derived.mcap"
    made = _sha(derived)
    again = run_cli("process", take, cwd=session)
    assert again.returncode == 0, again.stderr
    assert f"config pp.mcap: recorded in {derived}" in again.stderr and "up to date, skipped" in again.stderr
    assert _sha(derived) == made
    # a config that leaves Baxter's reach: the old results stay, said so, and the exit status is 1
    worse = run_cli("process", take, "--set", "clean.offsets=[0,0,0]", "--json")
    assert worse.returncode == 1 and _sha(derived) == made
    (doc,) = json.loads(worse.stdout)
    assert doc["written"] is False and doc["kept"][0].startswith("IK solved 1 of 18 poses, the old file 18 of 18")
    assert doc["config"] == f"recorded in {derived}, with --set clean.offsets" and doc["ik"]["solved"] == 18
    kept = next(line for line in worse.stderr.splitlines() if line.startswith("kept "))
    assert kept == (
        f"kept {derived}: the new results are worse (IK solved 1 of 18 poses, the old file 18 of 18; "
        "no DMP model, the old file has one); --force replaces it"
    )
    # forced: written, and `experiments` says what happened, not "turn the [dmp] stage on"
    copy = tmp_path / "pp.mcap"
    copy.write_bytes(take.read_bytes())
    run_cli("process", copy, "--preset", "pick-place", "--set", "clean.offsets=[0,0,0]", check=True)
    proc = run_cli("experiments", tmp_path / "pp.derived.mcap")
    assert proc.returncode == 2
    assert "no DMP model: its IK solved 1 of 18 poses, and a DMP needs at least two" in proc.stderr


@pytest.mark.slow
def test_the_config_in_plain_sight(session, tmp_path):
    shown = run_cli("config", "show", session / "pp.mcap", check=True).stdout
    assert shown.startswith(f"# the config of {session / 'pp.mcap'}: recorded in {session / 'pp.derived.mcap'}")
    assert re.search(r"^offsets = \[0\.35, -0\.1, -0\.25\] +# recorded in ", shown, re.M)
    fresh = tmp_path / "pour.mcap"
    run_cli("synth", "pour", "-o", fresh, check=True)
    shown = run_cli("config", "show", fresh, "--set", "dmp.d_gain=10", check=True).stdout
    assert "preset pour (the take's label), with --set dmp.d_gain" in shown.splitlines()[0]
    assert re.search(r"^d_gain = 10\.0 +# --set$", shown, re.M) and re.search(r"^tip = .*# default$", shown, re.M)
    f = tmp_path / "mine.toml"
    f.write_text(shown)
    again = run_cli("config", "show", "--config", f, check=True).stdout  # the output reads back
    assert [line.split("#")[0] for line in again.splitlines()[3:]] == [
        line.split("#")[0] for line in shown.splitlines()[3:]
    ]
    presets = run_cli("config", "presets", check=True).stdout.splitlines()
    assert [p.split()[0] for p in presets] == ["pick-place", "pour"] and "pick and place" in presets[0]
    assert "pick-place, pour" in " ".join(run_cli("process", "--help", check=True).stdout.split())
    bad = run_cli("config", "show", "--set", "clean.window_s=1e-9")
    assert bad.returncode == 2 and bad.stderr == "demoreel: --set:clean.window_s: must be in [0.05, 60], not 1e-09\n"


@pytest.mark.slow
def test_a_glob_over_a_session_folder_skips_demoreels_outputs(session):
    (session / "pp.html").write_text('<!DOCTYPE html><html><head><meta name="generator" content="demoreel report">')
    proc = run_cli("process", *sorted(session.iterdir()))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines()[0] == "skipped 1 derived file, 1 report among the arguments (not takes)"
    assert "up to date, skipped" in proc.stderr
    (session / "pp.html").unlink()
    only = run_cli("process", session / "pp.derived.mcap")
    assert only.returncode == 2 and "no take among TAKES" in only.stderr
    missing = run_cli("process", session / "pp.mcap", session / "gone.mcap")
    assert missing.returncode == 2 and "gone.mcap" in missing.stderr  # a take's absence is an error


@pytest.mark.slow
def test_tables_fit_80_columns_and_wide_shows_every_column(session):
    narrow = run_cli("process", session / "pp.mcap", check=True).stdout.splitlines()
    table = [line for line in narrow if line[:1] in "┏┃┡│└"]
    assert table and max(len(line) for line in table) <= 80
    assert any("pp.mcap (up to date)" in line for line in table) and "…" not in "".join(table)  # not folded
    wide = run_cli("process", session / "pp.mcap", "--wide", check=True).stdout
    assert "thumb range" in wide and "max step deg" in wide and max(map(len, wide.splitlines())) > 80


@pytest.mark.slow
def test_a_take_given_for_a_derived_file_says_to_give_the_derived_file(session):
    take = session / "pp.mcap"
    for args in (
        ("plan", take, "--name", "x"),
        ("experiments", take),
        ("export", "baxter-csv", take, "--plan", "reproduce", "-o", session / "x.csv"),
    ):
        proc = run_cli(*args)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr == (
            f"demoreel: {session / 'pp.mcap'}: is a take, not a derived file: give {session / 'pp.derived.mcap'} "
            f"(`demoreel process {session / 'pp.mcap'}` makes it)\n"
        )
