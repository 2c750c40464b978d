"""The [dmp] stage in files: the model, plans and statuses `process` writes, `demoreel plan`, and
the queries it records being planned again by a later `process`."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.takes import rosbags_messages

from demoreel.pipeline import derived as dv
from demoreel.pipeline.config import load_config
from demoreel.pipeline.contents import JointPlan
from demoreel.pipeline.derived.codec import decode_plan
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.dmp.plan import first_violation, velocity_jump
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.runner import process_take
from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import sha256_file

ARM = kinematics.baxter_right_arm()


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict[str, Path]:
    """Noise-free takes of both demonstrations, processed with their presets."""
    d = tmp_path_factory.mktemp("clean")
    out = {}
    for demo in ("pick-place", "pour"):
        take = write_synthetic(d / f"{demo}.mcap", demo, seed=1, noise="none")
        out[demo] = process_take(take, load_config(preset=demo)).derived
    return out


def _messages(path: Path) -> dict[str, list[bytes]]:
    return {t: ch.payloads for t, ch in read_mcap(path).channels.items()}


@pytest.mark.parametrize("demo, basis", [("pick-place", 7), ("pour", 13)])
def test_process_learns_the_thesis_model_and_reproduces_noise_free_takes_within_the_goals(clean, demo, basis):
    d = dv.read_derived(clean[demo])
    m = d.dmp_model
    assert m.names == tuple(d.ik_joint_states.name) and len(m.centres) == basis and m.label == demo
    assert m.k_gain == 100 and m.d_gain == 20 and m.alpha == pytest.approx(-math.log(0.01))
    assert m.stamp_ns == d.ik_joint_states.stamp_ns[0] and "from the config" in m.basis_reason
    assert d.dmp_cartesian.names == ("x", "y", "z", "rx", "ry", "rz") and d.dmp_cartesian.tau_s == m.tau_s
    rep = d.dmp_plan_status["reproduce"]
    assert rep.status == "ok" and rep.source == "builtin" and rep.joint_mse_rad2 <= 0.001
    plan = d.dmp_plans["reproduce"]
    span = ARM.limits_rad[:, 1] - ARM.limits_rad[:, 0]
    assert (np.abs(plan.positions[-1] - m.goal) <= 0.01 * span).all()  # on the goal at t = tau
    assert plan.stamp_ns == m.stamp_ns and plan.time_from_start_s[-1] == pytest.approx(m.tau_s)
    # every plan of the preset is there, with its endpoint path at the waypoints' times
    cfg = load_config(preset=demo)
    assert set(d.dmp_plan_status) == {"reproduce", *(q.name for q in cfg.dmp.plan)}
    for name, p in d.dmp_plans.items():
        path = d.dmp_plan_paths[name]
        assert len(path) == len(p.time_from_start_s) and path.frame_id == "base"
        np.testing.assert_array_equal(path.stamp_ns, p.stamp_ns + np.round(p.time_from_start_s * 1e9).astype(np.int64))
        xyz, _ = kinematics.forward_kinematics(ARM, p.positions[[0, -1]])
        np.testing.assert_allclose(path.position[[0, -1]], xyz, atol=1e-9)


def test_the_model_message_is_enough_to_plan_again_and_rosbags_reads_every_new_channel(clean):
    path = clean["pour"]
    d = dv.read_derived(path)
    again = dmp.rollout(d.dmp_model)  # the model as decoded from /dmp/model alone
    np.testing.assert_allclose(again.position[0], d.dmp_plans["reproduce"].positions, atol=1e-12)
    got = rosbags_messages(path)  # only the definitions stored in the file
    (model,) = got["/dmp/model"]
    b = len(d.dmp_model.centres)
    assert list(model.names) == list(d.dmp_model.names) and len(model.weights) == 7 * b
    np.testing.assert_array_equal(np.asarray(model.weights).reshape(7, b), d.dmp_model.weights)
    (st,) = got["/dmp/plan/end-turn-45/status"]
    assert st.status == d.dmp_plan_status["end-turn-45"].status and st.goal_rotate_axis == "a"
    assert st.goal_rotate_deg == 45.0 and st.goal_offset_m.y == 0.23
    (p,) = got["/dmp/plan/end-turn-45/path"]
    assert len(p.poses) == len(d.dmp_plans["end-turn-45"].time_from_start_s)


def test_the_thesis_early_wrist_turn_and_the_cartesian_mode_that_avoids_it(clean):
    st = dv.read_derived(clean["pour"]).dmp_plan_status
    joint, cart = st["end-turn-45"], st["end-turn-45-cartesian"]
    assert joint.status == cart.status == "ok" and cart.mode == "cartesian"
    assert joint.rho_relative > 0.5  # the joint DMP applies the new end orientation on the way
    rho_demo = st["reproduce"].rho
    assert rho_demo < 0.3 and cart.rho <= rho_demo + 0.10 and cart.rho_relative <= 0.10
    assert cart.final_position_error_m <= 0.01 and cart.final_orientation_error_deg <= 2.0
    assert cart.max_velocity_jump_fraction <= 0.05


@pytest.mark.slow
def test_plan_adds_a_plan_rewrites_the_file_atomically_and_records_the_query(clean, tmp_path, cli):
    take = tmp_path / "pick.mcap"
    write_synthetic(take, "pick-place", seed=3, noise="none", duration_s=8)
    cfg = ["--preset", "pick-place"]
    cli("process", take, *cfg, check=True)
    derived = dv.derived_path_for(take)
    before, take_sha = _messages(derived), sha256_file(take)
    proc = cli("plan", derived, "--name", "left10", "--goal-offset", "0,0.10,0", "--json", check=True)
    doc = json.loads(proc.stdout)
    assert doc["status"] == "ok" and doc["source"] == "command" and doc["goal_offset_m"] == [0, 0.1, 0]
    for key in ("joint_mse_rad2", "final_position_error_m", "final_orientation_error_deg", "max_joint_speed_rad_s"):
        assert isinstance(doc[key], float)
    assert doc["violated_joint"] == "" and doc["final_position_error_m"] < 0.02
    after = _messages(derived)
    assert {t: after[t] for t in before} == before  # everything it had, byte for byte
    assert {"/dmp/plan/left10", "/dmp/plan/left10/path", "/dmp/plan/left10/status"} <= set(after)
    assert sha256_file(take) == take_sha and not list(tmp_path.glob(".*tmp*"))
    # the same config: up to date, skipped, the plan stays
    again = cli("process", take, *cfg, check=True)
    assert "up to date" in again.stderr and "/dmp/plan/left10" in _messages(derived)
    # a config change reprocesses the take and plans the recorded query again on the new model
    toml = tmp_path / "c.toml"
    toml.write_text('preset = "pick-place"\n[dmp]\nk_gain = 150.0\n')
    cli("process", take, "--config", toml, check=True)
    d = dv.read_derived(derived)
    st = d.dmp_plan_status["left10"]
    assert st.source == "command" and st.goal_offset_m == (0.0, 0.1, 0.0) and d.dmp_model.k_gain == 150
    assert d.dmp_plans["left10"].positions.tolist() != decode_plan(after["/dmp/plan/left10"][0]).positions.tolist()


@pytest.mark.slow
def test_a_goal_out_of_reach_is_an_ik_failed_status_not_a_plan(clean, tmp_path, cli):
    derived = tmp_path / "pour.derived.mcap"
    derived.write_bytes(clean["pour"].read_bytes())
    proc = cli("plan", derived, "--name", "far", "--goal-offset", "0,2.5,0", "--mode", "cartesian", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["status"] == "ik-failed" and doc["ik_failed_end"] == "goal" and doc["ik_reason"] == "unreachable"
    d = dv.read_derived(derived)
    assert "far" not in d.dmp_plans and d.dmp_plan_status["far"].status == "ik-failed"
    text = cli("plan", derived, "--name", "near", "--goal-rotate", "a:30", check=True).stdout
    assert text.startswith("plan near (joint): ok; joint MSE") and "rho" in text


@pytest.mark.parametrize(
    "args, what",
    [
        (["--name", "x", "--goal-rotate", "z:10"], "--goal-rotate"),
        (["--name", "x", "--goal-rotate", "a"], "--goal-rotate"),
        (["--name", "x", "--start-offset", "1,2"], "--start-offset"),
        (["--name", "x", "--goal-offset", "0,9,0"], "--goal-offset"),
        (["--name", "a/b"], "--name"),
        (["--name", "reproduce"], "--name"),
        (["--name", "end-turn-45"], "--name"),
        (["--name", "x", "--mode", "chained"], "--mode"),
    ],
)
def test_bad_plan_options_are_one_line_errors_and_change_nothing(clean, cli, args, what):
    before = sha256_file(clean["pour"])
    proc = cli("plan", clean["pour"], *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and what in proc.stderr, proc.stderr
    assert sha256_file(clean["pour"]) == before


@pytest.mark.slow
def test_plan_refuses_a_take_and_a_derived_file_without_a_model(tmp_path, cli):
    take = write_synthetic(tmp_path / "t.mcap", "pour", seed=5, noise="none", duration_s=6)
    before = sha256_file(take)
    proc = cli("plan", take, "--name", "x")
    assert proc.returncode == 2 and "take is never overwritten" in proc.stderr and sha256_file(take) == before
    toml = tmp_path / "c.toml"
    toml.write_text("[dmp]\nenabled = false\n")
    cli("process", take, "--config", toml, check=True)
    proc = cli("plan", dv.derived_path_for(take), "--name", "x")
    assert proc.returncode == 2 and "/dmp/model: no DMP model" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_the_first_limit_violation_is_named_with_joint_time_and_kind():
    t = np.linspace(0, 2, 201)
    q = np.tile([0.0, -0.5, 0.0, 1.0, 0.0, 1.0, 0.0], (201, 1))
    q[:, 5] = 1.0 + 1.2 * t / 2  # w1 crosses 2.094 at t = 1.82 s
    qd = np.zeros_like(q)
    qd[:, 5] = 0.6
    qd[150:, 0] = 2.0  # s0 too fast from t = 1.5 s: earlier
    v = first_violation(JointPlan(0, ARM.joint_names, t, q, qd), ARM)
    assert (v["violated_joint"], v["violated_kind"], v["violated_limit"]) == ("right_s0", "velocity", 1.5)
    assert v["violated_time_s"] == pytest.approx(1.5) and "right_s0 velocity 2.000 rad/s at 1.50 s" in v["detail"]
    qd[150:, 0] = 0.0
    v = first_violation(JointPlan(0, ARM.joint_names, t, q, qd), ARM)
    assert v["violated_joint"] == "right_w1" and v["violated_kind"] == "position" and v["violated_time_s"] > 1.8
    q[:, 5] = 1.0
    assert first_violation(JointPlan(0, ARM.joint_names, t, q, qd), ARM) is None


def test_a_velocity_jump_shows_at_its_size_and_a_smooth_velocity_does_not():
    t = np.linspace(0, 3, 301)[:, None]
    smooth = np.sin(t) * np.ones((1, 7))
    assert velocity_jump(smooth) < 1e-4
    jumped = smooth.copy()
    jumped[150:, 2] += 0.3  # a hand-off whose velocities do not match
    assert velocity_jump(jumped) == pytest.approx(0.3, abs=1e-3)


def test_a_model_whose_arrays_do_not_fit_together_is_an_input_error(clean, tmp_path, cli):
    import dataclasses

    d = dv.read_derived(clean["pick-place"])
    broken = dataclasses.replace(d.dmp_model, weights=d.dmp_model.weights[:, :-1])  # one weight short per joint
    path = dv.write_derived(tmp_path / "broken.derived.mcap", dataclasses.replace(d, dmp_model=broken))
    proc = cli("plan", path, "--name", "x")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{path}:/dmp/model: inconsistent DMP model" in proc.stderr


@pytest.mark.slow
def test_cartesian_plans_need_the_endpoint_dmp_and_say_so(clean, tmp_path, cli):
    import dataclasses

    d = dv.read_derived(clean["pour"])
    path = dv.write_derived(tmp_path / "joint-only.derived.mcap", dataclasses.replace(d, dmp_cartesian=None))
    before = sha256_file(path)
    for args in (["plan", path, "--name", "x", "--mode", "cartesian"], ["experiments", path]):
        proc = cli(*args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert (
            proc.stderr.strip() == f"demoreel: {path}:/dmp/model/cartesian: no endpoint DMP: a cartesian plan needs it"
        )
    assert sha256_file(path) == before
    cli("plan", path, "--name", "x", check=True)  # a joint plan needs only the joint model


@pytest.mark.slow
def test_a_recorded_query_a_file_gets_wrong_is_not_planned_again(clean, tmp_path):
    import dataclasses
    import shutil

    from demoreel.pipeline.dmp.stage import recorded_queries
    from demoreel.schemas.errors import InputError

    take = shutil.copy(clean["pour"].with_name("pour.mcap"), tmp_path / "pour.mcap")
    d = dv.read_derived(clean["pour"])
    ok = dataclasses.replace(d.dmp_plan_status["reproduce"], name="again", source="command")
    odd = dataclasses.replace(ok, name="odd", goal_rotate_axis="x", mode="sideways")  # no axis x, no such mode
    path = dv.write_derived(
        dv.derived_path_for(take), dataclasses.replace(d, dmp_plan_status={**d.dmp_plan_status, "odd": odd})
    )
    with pytest.raises(InputError, match=r"/dmp/plan/odd/status\.goal_rotate_axis: must be one of 'n', 'o', 'a'"):
        recorded_queries(dv.read_plan_status(path), str(path))
    assert [q.name for q in recorded_queries({"again": ok})] == ["again"]
    # process replaces the file as it would an unreadable one: the stage's plans, not the odd query
    result = process_take(take, load_config(preset="pour"), force=True)
    assert "odd" not in dv.read_derived(result.derived).dmp_plan_status


def test_the_recording_summary_lists_every_plan_with_its_status(clean):
    from demoreel.replay.rerun.panel import summary_markdown
    from demoreel.replay.take_view import load_view

    text = summary_markdown(load_view(clean["pour"].with_name("pour.mcap")))
    assert "## DMP plans" in text and "- `reproduce`: " in text and "joint, **ok**" in text
    assert "- `end-turn-45-cartesian`: " in text and "cartesian, **ok**" in text
