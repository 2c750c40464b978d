"""`demoreel experiments`: the thesis's queries, the early-turn study and the boundary search."""

import json

import pytest

from demoreel.cli.demo import DEMO_TAKES
from demoreel.pipeline import derived as dv
from demoreel.pipeline.config import load_config
from demoreel.pipeline.dmp.experiments import END_TURNS_DEG, _queries, end_turn_rotation, run_experiments
from demoreel.pipeline.runner import process_take
from demoreel.recorder.synthetic import write_synthetic


@pytest.fixture(scope="module")
def pours(tmp_path_factory):
    """The demo's pour take (Kinect noise, its seed) and a noise-free one, processed with the preset."""
    d = tmp_path_factory.mktemp("pours")
    seed = dict(DEMO_TAKES)["pour"]
    noisy = write_synthetic(d / "pour.mcap", "pour", seed=seed, noise="kinect")
    clean = write_synthetic(d / "clean.mcap", "pour", seed=seed, noise="none")
    cfg = load_config(preset="pour")
    return {k: process_take(p, cfg).derived for k, p in (("noisy", noisy), ("clean", clean))}


def _report(path):
    d = dv.read_derived(path)
    return run_experiments(d, load_config(preset="pour"))


@pytest.mark.slow
def test_on_a_noise_free_pour_the_cartesian_mode_meets_every_early_turn_goal(pours):
    r = _report(pours["clean"])
    assert r.label == "pour" and -95 < r.demo_turn_deg < -85
    assert r.measure_valid and r.rho_demo < 0.3  # the measure measures the early turn here
    study = [e for e in r.experiments if e.group == "end turn"]
    assert [e.end_turn_deg for e in study] == [float(t) for t in END_TURNS_DEG for _ in range(2)]
    g = r.goals
    assert (g.queries, g.measure) == (18, "rho")
    assert g.rho == g.final_error == g.limits == g.continuity == 18
    # the thesis's failure is there in joint space: at 45 deg, most of the turn is done on the way
    (t45,) = [e for e in study if e.end_turn_deg == 45.0 and e.start_offset_m == (0.0, 0.0, 0.0)]
    assert t45.joint.rho > 0.5 and t45.cartesian.rho <= r.rho_demo + 0.10
    thesis = [e for e in r.experiments if e.group == "thesis"]
    assert len(thesis) == 3 and all(e.cartesian.status == "ok" for e in thesis)


@pytest.mark.slow
def test_on_the_demo_pour_the_measure_is_flagged_and_the_relative_one_is_met(pours, cli):
    proc = cli("experiments", pours["noisy"], "--json", check=True)
    r = json.loads(proc.stdout)
    # Kinect orientation noise: the reproduction wanders before the turn, rho_demo >= 0.3
    assert r["measure_valid"] is False and r["rho_demo"] >= 0.3
    g = r["goals"]
    assert g["measure"] == "rho_relative" and g["rho"] == g["final_error"] == g["limits"] == g["queries"] == 18
    joint = [
        e["joint"]["rho_relative"] for e in r["experiments"] if e["group"] == "end turn" and e["joint"]["rho_relative"]
    ]
    assert min(joint) > 0.5  # the joint DMP turns early whatever the noise
    dirs = {b["direction"]: b for b in r["boundary"]}
    assert set(dirs) == {"right", "left", "up", "down"}
    for b in dirs.values():
        assert 0 <= b["last_ok_m"] <= b["searched_m"] == 0.5
        f = b["first_failure"]
        assert f is None or (f["status"] in ("ik-failed", "limits-violated") and f["detail"])
    text = cli("experiments", pours["noisy"], check=True).stdout
    assert "rho_demo >= 0.3" in text and "reachability boundary" in text and "early-turn goals" in text
    tables = [line for line in text.splitlines() if line[:1] in "┏┃┡│└"]
    assert tables and max(map(len, tables)) <= 80  # the tables fit an 80-column terminal (issue 19)


def test_queries_per_label():
    pick = _queries("pick-place", 0.0)
    assert [(q[2], q[3]) for q in pick] == [((0, 0, 0), (0, 0.17, 0.13)), ((0, 0.2, 0.1), (0, 0.17, 0.13))]
    pour = _queries("pour", -90.0)
    assert len(pour) == 3 + 18 and pour[2][4] == pytest.approx(45.0)  # turn back 45 of the 90
    assert _queries("wave", 12.0) == []  # another label: reproduction and boundary only
    assert end_turn_rotation(-88.0, 135.0) == pytest.approx(-47.0) and end_turn_rotation(30.0, 15.0) == -15.0


@pytest.mark.slow
def test_experiments_needs_a_model(tmp_path, cli):
    take = write_synthetic(tmp_path / "t.mcap", "pour", seed=1, noise="none", duration_s=6)
    toml = tmp_path / "c.toml"
    toml.write_text("[ik]\nenabled = false\n")
    cli("process", take, "--config", toml, check=True)
    proc = cli("experiments", dv.derived_path_for(take))
    assert proc.returncode == 2 and "no DMP model" in proc.stderr and "Traceback" not in proc.stderr
