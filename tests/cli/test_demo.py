"""``demoreel demo``: end to end as a subprocess, and the library function it wraps."""

import hashlib
from pathlib import Path

import pytest
from helpers.cli import run_cli

from demoreel.cli.demo import DEMO_TAKES, run_demo
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import read_take


@pytest.mark.slow
def test_demo_cli_makes_both_thesis_demonstrations(tmp_path):
    out = tmp_path / "demo-out"
    proc = run_cli("demo", "--out", out, check=True)
    for demo, seed in DEMO_TAKES:
        path = out / f"{demo}.mcap"
        take = read_take(path)
        assert take.meta.label == demo and take.generator["seed"] == seed and take.generator["noise"] == "kinect"
        assert take.ground_truth is not None and len(take.ground_truth) == len(take.skeleton)
        assert 8 < take.time_s[-1] < 15
        assert f"wrote {path}: {demo}, {len(take.skeleton)} frames, {take.time_s[-1]:.2f} s" in proc.stdout
        assert f"{path.name}: hand tracked" in proc.stdout
    assert "done in" in proc.stdout and proc.stderr == ""
    assert f"report {out / 'report.html'}: 2 takes" in proc.stdout
    # running it again keeps the identical takes untouched
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.glob("*.mcap")}
    again = run_cli("demo", "--out", out, check=True)
    assert again.stdout.count("kept ") == 2
    assert before == {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.glob("*.mcap")}


@pytest.mark.slow
def test_run_demo_summary_and_a_foreign_take_is_never_overwritten(tmp_path):
    lines = []
    summary = run_demo(tmp_path, echo=lines.append)
    steps = ["takes", "info", "process", "ik", "dmp", "experiments", "recordings", "report"]
    assert [s["name"] for s in summary["steps"]] == steps
    assert [t["demo"] for t in summary["takes"]] == ["pick-place", "pour"]
    for t in summary["takes"]:
        take = read_take(t["path"])
        assert t["frames"] == len(take.skeleton) and t["status"] == "wrote"
        assert t["info"]["channels"] == {"/ground_truth/pose": t["frames"], "/skeleton": t["frames"]}
        assert 0.5 < t["info"]["hand_tracked"] < 1.0  # the kinect noise's bad-hand bursts show
    # the report step: one HTML report of both demonstrations, and how to open it
    report = Path(summary["report"])
    assert report == tmp_path / "report.html" and lines[-1].startswith(f"report {report}: 2 takes, flagged: ")
    assert lines[-1].endswith(f"open it in a browser: {report.resolve().as_uri()}")
    text = report.read_text()
    assert all(f"<h2>{t['demo']} <small>" in text for t in summary["takes"]) and "(Figure 5.1)" in text
    # the experiments the demo ran are in its report (an archive's report would not run them)
    assert text.count("Experiments: the thesis's generalisation queries") == 2 and "experiments_max_takes" not in text
    for t, line in zip(summary["takes"], lines[-3:-1], strict=True):  # the recordings step: an .rrd per demo
        assert line.startswith(f"recording {t['rrd']}: open it with") and Path(t["rrd"]).stat().st_size > 0
    # the pour with its 5 plans and the ghost arm: at most 3 MB (2.91 MB: meshes 1.25 MB, plans at 30 Hz)
    assert Path(summary["takes"][1]["rrd"]).stat().st_size <= 3_000_000
    ik_lines = [line for line in lines if line.startswith("  ik ")]
    for t, line in zip(summary["takes"], ik_lines, strict=True):  # the ik step: every pose of both demos solved
        ik = t["derived"]["ik"]
        assert ik["solved"] == ik["poses"] > 10 and ik["max_position_residual_mm"] <= 1.0
        assert line.startswith(f"  ik {t['demo']}.mcap: {ik['poses']}/{ik['poses']} poses solved")
    dmp_lines = [line for line in lines if line.startswith("  dmp ")]
    for t, line, basis in zip(summary["takes"], dmp_lines, (7, 13), strict=True):  # the dmp step: the thesis's model
        dmp = t["derived"]["dmp"]
        assert dmp["basis_functions"] == basis and line.startswith(f"  dmp {t['demo']}.mcap: {basis} basis functions")
        # at least 5x below the thesis's reproduction MSE (0.08 and 0.075 rad^2), on the goal at tau
        assert dmp["reproduction_mse_rad2"] < 0.016 and dmp["goal_error_fraction"] < 0.01
        assert dmp["plans"]["reproduce"]["status"] == "ok"
    for t in summary["takes"]:  # the experiments step: the thesis's queries, the table printed
        ex = t["experiments"]
        assert ex["label"] == t["demo"] and len(ex["boundary"]) == 4
        assert f"experiments for {t['demo']}:" in "\n".join(lines)
    goals = summary["takes"][1]["experiments"]["goals"]  # the pour's early-turn study, cartesian mode
    assert goals["rho"] == goals["final_error"] == goals["limits"] == goals["queries"] == 18
    for t in summary["takes"]:  # the process step: cleaning statistics and accuracy per take
        d = t["derived"]
        assert d["path"].endswith(".derived.mcap") and not d["skipped"]
        assert 0 < d["records_discarded"] < d["records_in"] == t["frames"]
        assert d["accuracy"]["position_rmse_cm"] < 3 and d["accuracy"]["orientation_rmse_deg"] < 30
    # a different take under the demo's name: refused, not replaced
    other = tmp_path / "other"
    other.mkdir()  # an output folder must exist: synth never makes one
    run_cli("synth", "pour", "-o", other / "pour.mcap", "--seed", "99", check=True)
    sha = hashlib.sha256((other / "pour.mcap").read_bytes()).hexdigest()
    with pytest.raises(InputError, match="not this demo's take"):
        run_demo(other)
    proc = run_cli("demo", "--out", other)
    assert proc.returncode == 2 and "not this demo's take" in proc.stderr and "Traceback" not in proc.stderr
    assert hashlib.sha256((other / "pour.mcap").read_bytes()).hexdigest() == sha
