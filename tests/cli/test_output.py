"""Output a person (or a script) can read: ``--json`` for every command that prints results,
never a NaN in it, no library warning beside the one error line, hints that are commands that
work. Each test failed before its fix (issue 19)."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.takes import write_csv

from demoreel.cli import main, warnings_as_debug_lines
from demoreel.cli.options import echo_json
from demoreel.schemas.layouts import KINECT_V2_JOINTS


def test_json_has_null_where_a_number_is_not_finite(capsys):
    echo_json({"a": float("nan"), "b": [1.5, float("inf"), {"c": -float("inf")}], "d": np.float64("nan")})
    assert json.loads(capsys.readouterr().out) == {"a": None, "b": [1.5, None, {"c": None}], "d": None}


def test_a_library_warning_is_a_debug_line_not_printed(capfd, caplog):
    with caplog.at_level("DEBUG", logger="demoreel"), warnings_as_debug_lines():
        np.array([1e39]).astype(np.float32)  # numpy: "overflow encountered in cast"
    assert capfd.readouterr().err == ""
    assert "RuntimeWarning: overflow encountered in cast" in caplog.text
    with pytest.warns(RuntimeWarning):  # outside the command, warnings are as they were
        np.array([1e39]).astype(np.float32)


def test_a_csv_value_float32_cannot_hold_is_one_error_line(tmp_path, capfd):
    rng = np.random.default_rng(0)
    positions = rng.normal(0, 0.3, (5, len(KINECT_V2_JOINTS), 3))
    positions[3, 0, 0] = 1e39
    csv = write_csv(tmp_path / "big.csv", [0.1 * i for i in range(5)], positions, np.full((5, 25), 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning the cause let through fails here, not only in the CLI
        assert main(["import", str(csv), "-o", str(tmp_path / "big.mcap")]) == 2
    err = capfd.readouterr().err
    assert (
        err
        == f"demoreel: {csv}:line 5: column SpineBase_x: 1e+39 is not a position (more than 100 m from the camera)\n"
    )


def test_the_recover_hint_is_a_command_that_works(processed, tmp_path, capfd):
    take, _ = processed
    cut = tmp_path / "cut.mcap.part"
    cut.write_bytes(take.read_bytes()[: take.stat().st_size // 2])
    assert main(["info", str(cut)]) == 2
    err = capfd.readouterr().err
    (hint,) = re.findall(r"try `demoreel (recover [^`]+)`", err)
    assert hint == f"recover {cut} -o {tmp_path / 'cut.mcap'}"
    assert main(hint.split()) == 0 and (tmp_path / "cut.mcap").is_file()


@pytest.mark.slow
def test_every_command_that_prints_results_has_json(processed, tmp_path):
    take, derived = processed

    def doc(*args) -> dict:
        proc = run_cli(*args, "--json", check=True)
        assert "NaN" not in proc.stdout and "Infinity" not in proc.stdout
        return json.loads(proc.stdout)

    synth = doc("synth", "pour", "-o", tmp_path / "pour.mcap", "--seed", "2", "--duration", "3")
    assert synth["take"] == str(tmp_path / "pour.mcap") and synth["frames"] > 60 and synth["noise"] == "kinect"
    assert set(synth["noise_events"]) == {"spikes", "bad_hand_bursts", "thumb_collapse_frames", "dropped_frames"}
    positions = np.random.default_rng(1).normal(0, 0.3, (30, len(KINECT_V2_JOINTS), 3))
    csv = write_csv(tmp_path / "k.csv", [0.033 * i for i in range(30)], positions, np.full((30, 25), 2))
    imported = doc("import", csv, "-o", tmp_path / "k.mcap")
    assert imported == {
        "take": str(tmp_path / "k.mcap"),
        "source": str(csv),
        "format": "kinect-csv",
        "frames": 30,
        "duration_s": pytest.approx(0.957),
        "joints_with_data": 25,
        "other_body_frames": 0,
    }
    exported = doc("export", "baxter-csv", derived, "--plan", "reproduce", "-o", tmp_path / "r.csv")
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert exported["rows"] == len(rows) - 1 and exported["columns"] == rows[0].split(",")
    assert exported["duration_s"] == float(rows[-1].split(",")[0]) > 5
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(take.read_bytes()[: take.stat().st_size // 2])
    recovered = doc("recover", cut, "-o", tmp_path / "fixed.mcap")
    assert recovered["out"] == str(tmp_path / "fixed.mcap") and recovered["complete"] is False
    assert recovered["messages"] == sum(recovered["per_topic"].values()) and recovered["size"] == cut.stat().st_size
    report = doc("report", take, "-o", tmp_path / "r.html")
    assert report["report"] == str(tmp_path / "r.html") and report["unreadable"] == 0
    (row,) = report["takes"]
    assert row["take"] == str(take) and row["derived"] == str(derived) and row["error"] is None
    assert report["flagged"] == (1 if row["flags"] else 0) and all({"key", "text"} <= set(f) for f in row["flags"])
    shown = doc("config", "show", derived)
    assert shown["kind"] == "recorded" and shown["sources"]["clean.offsets"] == f"recorded in {derived}"
    assert shown["config"]["clean"]["offsets"] == [0.35, -0.1, -0.25]
    assert [p["name"] for p in doc("config", "presets")] == ["pick-place", "pour"]


@pytest.mark.slow
def test_long_commands_show_what_they_do_on_a_terminal(processed, tmp_path):
    """`report` and `plan` on a pseudo-terminal: their steps while they run; on a pipe, none."""
    import os
    import pty
    import subprocess
    import sys

    from helpers.cli import ROOT

    take, derived = processed
    copy = tmp_path / derived.name
    copy.write_bytes(derived.read_bytes())
    for args, steps in (
        (("report", take, "-o", tmp_path / "r.html"), ("experiments pick.mcap",)),  # the steps that take seconds
        (("plan", copy, "--name", "up", "--goal-offset", "0,0,0.05"), ("up: planning (joint mode)",)),
    ):
        leader, follower = pty.openpty()
        # a cache of its own: another test's report of this take would have cached its experiments
        env = {**os.environ, "DEMOREEL_CACHE": str(tmp_path / f"cache-{args[0]}")}
        proc = subprocess.Popen(
            [sys.executable, "-m", "demoreel.cli", *map(str, args)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=follower,
            env=env,
        )
        os.close(follower)
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the command ended: the terminal is gone
                break
            if not chunk:
                break
            seen += chunk
        proc.communicate(timeout=300)
        os.close(leader)
        assert proc.returncode == 0
        text = seen.decode(errors="replace")
        for step in steps:
            assert step in text, (step, text[-2000:])
        piped = run_cli(*args if args[0] == "report" else (*args[:3], "up2"), check=True)
        assert piped.stderr == ""  # not a terminal: nothing but the results
