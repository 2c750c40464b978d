"""The DMP itself: exact integration, batched rollouts, start velocity, goal == start, learning."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from demoreel.pipeline.config import DmpConfig
from demoreel.pipeline.contents import DmpModel
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.dmp.learn import Demonstration, learn
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
from demoreel.pipeline.robot.reachable import smooth_joint_paths


def _model(j=3, b=9, tau=7.3, dt=0.01, k=100.0, d=20.0, seed=0) -> DmpModel:
    alpha = dmp.phase_constant(0.01)
    c, h = dmp.basis(b, alpha, 0.5)
    rng = np.random.default_rng(seed)
    names = tuple(f"j{i}" for i in range(j))
    return DmpModel(
        names, 0, tau, dt, k, d, alpha, c, h, rng.normal(0, 2, (j, b)), rng.normal(0, 1, j), rng.normal(0, 1, j)
    )


def _reference(m: DmpModel, x0, g, v0, t_eval):
    """The Pastor-form ODE integrated by scipy (DOP853, tolerances 1e-13): the fine-step reference."""

    def f(t, z):
        x, v = z[: len(x0)], z[len(x0) :]
        s = np.exp(-m.alpha * t / m.tau_s)
        force = dmp.forcing_features(np.array([s]), m.centres, m.widths)[0] @ m.weights.T
        dv = (m.k_gain * (g - x) - m.d_gain * v - m.k_gain * (g - x0) * s + m.k_gain * force) / m.tau_s
        return np.concatenate([v / m.tau_s, dv])

    z0 = np.concatenate([x0, v0 * m.tau_s])
    sol = solve_ivp(f, (0, m.tau_s), z0, method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t_eval)
    n = len(x0)
    return sol.y[:n].T, sol.y[n:].T / m.tau_s


@pytest.mark.parametrize("d_gain", [20.0, 10.0])
def test_integration_matches_a_fine_step_reference_to_1e_6(d_gain):
    m = _model(d=d_gain)
    x0, g, v0 = m.start + 0.3, m.goal - 0.5, np.array([0.2, -0.4, 0.0])
    r = dmp.rollout(m, x0, g, v0)
    ref_x, ref_v = _reference(m, x0, g, v0, r.time_s)
    assert np.abs(r.position[0] - ref_x).max() <= 1e-6
    assert np.abs(r.velocity[0] - ref_v).max() <= 1e-6
    assert r.time_s[0] == 0 and r.time_s[-1] == pytest.approx(m.tau_s) and len(r.time_s) == m.steps + 1


def test_a_batch_of_goals_gets_what_each_goal_gets_alone():
    m = _model(j=7)
    rng = np.random.default_rng(1)
    starts, goals = m.start + rng.normal(0, 0.2, (50, 7)), m.goal + rng.normal(0, 0.3, (50, 7))
    batch = dmp.rollout(m, starts, goals)
    assert batch.position.shape == (50, m.steps + 1, 7)
    for i in (0, 17, 49):
        alone = dmp.rollout(m, starts[i], goals[i])
        np.testing.assert_allclose(batch.position[i], alone.position[0], atol=1e-12)
    ref, _ = _reference(m, starts[17], goals[17], np.zeros(7), batch.time_s)
    assert np.abs(batch.position[17] - ref).max() <= 1e-6


@pytest.mark.parametrize("steps", [1, 31, 32, 33, 100, 6001])
def test_propagating_in_blocks_is_the_step_by_step_recursion(steps):
    m = _model(tau=steps * 0.01)
    E = dmp._step(m.k_gain, m.d_gain, m.tau_s, m.tau_s / steps)[0]
    rng = np.random.default_rng(steps)
    drive, z0 = rng.normal(size=(steps, 5, 2)), rng.normal(size=(5, 2))
    want = np.empty((steps + 1, 5, 2))
    want[0] = z = z0
    for k in range(steps):
        want[k + 1] = z = z @ E.T + drive[k]
    got = dmp._propagate(E, drive, z0)
    assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()


@pytest.mark.parametrize("d_gain", [20.0, 10.0, 35.0, 0.0])
def test_the_closed_form_exponential_is_scipys(d_gain):
    from scipy.linalg import expm

    for h in (1e-3, 0.01, 0.5, 3.0):
        A = np.array([[0.0, 1.0 / 7.3], [-100.0 / 7.3, -d_gain / 7.3]]) * h
        np.testing.assert_allclose(dmp.expm2(A), expm(A), rtol=1e-13, atol=1e-15)


def test_a_models_responses_are_its_basis_functions_responses_weighted():
    m = _model(j=7, b=13, tau=12.0)
    setup = dmp.FitSetup(m.k_gain, m.d_gain, m.alpha, m.steps, 0.5)
    basis = dmp.basis_responses(setup, m.tau_s, 13)
    direct, weighted = dmp.responses(m), dmp.weighted(basis, m.weights)
    for field in ("a", "b", "c", "F", "Fd"):
        want = getattr(direct, field)
        np.testing.assert_allclose(getattr(weighted, field), want, atol=1e-12 * max(np.abs(want).max(), 1.0))


def test_a_given_start_velocity_is_honoured():
    m = _model()
    v0 = np.array([0.5, -1.0, 0.25])
    r = dmp.rollout(m, start_velocity=v0)
    np.testing.assert_allclose(r.velocity[0, 0], v0, atol=1e-12)
    # and it is the motion's velocity: the position's slope over the first steps
    slope = (r.position[0, 1] - r.position[0, 0]) / (r.time_s[1] - r.time_s[0])
    np.testing.assert_allclose(slope, v0, atol=0.02)
    at_rest = dmp.rollout(m)
    np.testing.assert_allclose(at_rest.velocity[0, 0], 0.0, atol=1e-12)


def test_a_joint_whose_goal_equals_its_start_does_not_blow_up_when_the_goal_moves():
    # joint 1 ends where it started (a bump out and back), joint 2 never moves
    t = np.linspace(0, 6, 13)
    q = np.stack([np.linspace(0, 1, 13), 0.4 * np.sin(np.pi * t / 6), np.zeros(13)], axis=1)
    demo = Demonstration((t * 1e9).astype(np.int64), t, q, np.ones(13, bool), ("a", "b", "c"))
    model, _, _ = learn(demo, DmpConfig(basis_functions=7))
    assert model.goal[1] == pytest.approx(model.start[1], abs=1e-12)
    moved = dmp.rollout(model, goal=model.goal + [0.0, 0.3, 0.3]).position[0]
    assert np.isfinite(moved).all()
    # the moved joints end near their new goals and stay within the demonstration's scale
    assert abs(moved[-1, 1] - 0.3) < 0.02 and abs(moved[-1, 2] - 0.3) < 0.02
    assert np.abs(moved[:, 1]).max() < 0.4 + 0.3 + 0.05 and np.abs(moved[:, 2]).max() < 0.35


def test_learning_reproduces_a_smooth_demonstration_and_ends_on_the_goal_at_rest():
    q = smooth_joint_paths(1, 25, 0.15, seed=2)[0]
    t = np.linspace(0, 12, 25)
    demo = Demonstration((t * 1e9).astype(np.int64), t, q, np.ones(25, bool), RIGHT_ARM_JOINTS)
    for count in (7, 13):
        model, choice, _ = learn(demo, DmpConfig(basis_functions=count))
        assert len(model.centres) == count and choice.source == "config"
        r = dmp.rollout(model)
        at = dmp.hermite(r.time_s, r.position[0], r.velocity[0], t)
        assert np.mean((at - q) ** 2) < (0.002 if count == 7 else 2e-4)
        np.testing.assert_allclose(r.position[0, -1], q[-1], atol=1e-9)
        np.testing.assert_allclose(r.velocity[0, -1], 0.0, atol=1e-9)
    free, _, _ = learn(demo, DmpConfig(basis_functions=7, end_at_rest=False))
    assert np.abs(dmp.rollout(free).velocity[0, -1]).max() > 1e-3  # the rest constraint did something


def test_the_basis_count_is_chosen_from_the_data_when_the_config_leaves_it_at_0():
    rng = np.random.default_rng(4)
    t = np.linspace(0, 10, 41)
    smooth = np.stack([np.sin(2 * np.pi * t / 10 * f) for f in (0.5, 1.0, 1.5)], axis=1)
    demo = Demonstration(
        (t * 1e9).astype(np.int64), t, smooth + rng.normal(0, 0.02, smooth.shape), np.ones(41, bool), ("a", "b", "c")
    )
    model, choice, _ = learn(demo, DmpConfig())
    counts = [c for c, _ in choice.cv_mse]
    assert choice.source == "data" and counts[0] == 2 and counts[-1] <= len(t) // 2
    assert 4 <= choice.count < len(t) // 2 and len(model.centres) == choice.count
    best = min(e for _, e in choice.cv_mse)
    assert dict(choice.cv_mse)[choice.count] <= 1.1 * best
    assert all(e > 1.1 * best for c, e in choice.cv_mse if c < choice.count)
    assert f"{choice.count} basis functions" in choice.reason and "5-fold" in choice.reason


def test_basis_centres_follow_the_phase_and_widths_overlap_as_configured():
    alpha = dmp.phase_constant(0.01)
    c, h = dmp.basis(7, alpha, 0.5)
    assert c[0] == 1.0 and c[-1] == pytest.approx(0.01)
    mid = (c[0] + c[1]) / 2
    assert np.exp(-h[0] * (mid - c[0]) ** 2) == pytest.approx(0.5)
    f = dmp.forcing_features(np.array([1.0, 0.5, 0.01, 1e-9]), c, h)
    np.testing.assert_allclose(f.sum(axis=1), [1.0, 0.5, 0.01, 1e-9])  # normalised basis times s
