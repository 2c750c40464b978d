"""The ProMP's numbers against what they must equal: exact Gaussian conditioning against the
joint Gaussian of the trajectory, the likelihood against scipy, sampling against its
distribution, learning against weights drawn from a known one; and the alignment's DTW."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
from demoreel.pipeline.task import align
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import ProMP


def random_promp(b: int = 6, j: int = 3, seed: int = 0) -> ProMP:
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 0.3, (j * b, j * b))
    return ProMP(
        tuple(RIGHT_ARM_JOINTS[:j]),
        b,
        0.7,
        rng.normal(0, 1, j * b),
        a @ a.T + 1e-3 * np.eye(j * b),
        np.full(j, 1e-4),
        10.0,
    )


def test_features_are_normalised_and_their_rates_are_their_derivatives():
    z = np.linspace(0, 1, 101)
    phi = pm.features(z, 8, 0.7)
    assert np.allclose(phi.sum(axis=1), 1.0)
    h = 1e-6
    numeric = (pm.features(z + h, 8, 0.7) - pm.features(z - h, 8, 0.7)) / (2 * h)
    assert np.allclose(pm.feature_rates(z, 8, 0.7), numeric, atol=1e-5)


def test_conditioning_is_exact_gaussian_conditioning_of_the_trajectory():
    m = random_promp()
    obs_z = np.array([0.0, 0.4, 1.0])
    rng = np.random.default_rng(1)
    q = rng.normal(0, 1, (3, 3))
    std = 0.01
    c = pm.condition(m, obs_z, q, std)
    grid = np.linspace(0, 1, 7)
    # brute force: the joint Gaussian of the observed values and the grid's values
    H_o = pm.design(m, obs_z).reshape(-1, len(m.mean))
    H_g = pm.design(m, grid).reshape(-1, len(m.mean))
    S_oo = H_o @ m.cov @ H_o.T + std**2 * np.eye(len(H_o))
    S_go = H_g @ m.cov @ H_o.T
    expect = H_g @ m.mean + S_go @ np.linalg.solve(S_oo, q.ravel() - H_o @ m.mean)
    expect_cov = H_g @ m.cov @ H_g.T - S_go @ np.linalg.solve(S_oo, S_go.T)
    got = pm.trajectories(m, c.mean, grid)[0]
    assert np.allclose(got.ravel(), expect, atol=1e-9)
    given = c.promp(m)
    assert np.allclose(pm.std_trajectory(given, grid).ravel() ** 2, np.diag(expect_cov), atol=1e-9)
    # the conditioned mean passes through the observations (to within their spread)
    assert np.abs(pm.trajectories(m, c.mean, obs_z)[0] - q).max() < 5 * std


def test_many_queries_at_once_equal_one_at_a_time():
    m = random_promp(seed=2)
    q = np.random.default_rng(3).normal(0, 1, (50, 2, 3))
    batch = pm.condition(m, np.array([0.0, 1.0]), q, 1e-3)
    for i in (0, 17, 49):
        one = pm.condition(m, np.array([0.0, 1.0]), q[i], 1e-3)
        assert np.allclose(batch.mean[i], one.mean[0], atol=1e-10)
        assert np.allclose(batch.cov, one.cov, atol=1e-12)


def test_likelihood_is_the_multivariate_normal_density():
    m = random_promp(seed=4)
    z = np.sort(np.random.default_rng(5).uniform(0, 1, 9))
    y = pm.sample(m, z, 1, np.random.default_rng(6))[0]
    H = pm.design(m, z).reshape(-1, len(m.mean))
    cov = H @ m.cov @ H.T + np.diag(np.tile(m.noise_var, len(z)))
    lik = pm.likelihood(m, z, y)
    assert lik.log_likelihood == pytest.approx(multivariate_normal(H @ m.mean, cov).logpdf(y.ravel()), rel=1e-9)
    assert lik.per_value == pytest.approx(lik.log_likelihood / y.size)


def test_samples_follow_the_distribution():
    m = random_promp(seed=7)
    z = np.linspace(0, 1, 5)
    s = pm.sample(m, z, 40_000, np.random.default_rng(8))
    assert s.shape == (40_000, 5, 3)
    sd = pm.std_trajectory(m, z)
    assert np.abs(s.mean(axis=0) - pm.mean_trajectory(m, z)).max() < 5 * sd.max() / np.sqrt(40_000)
    assert np.allclose(s.std(axis=0), sd, rtol=0.03)


def test_learning_recovers_the_weights_distribution_and_the_noise():
    truth = random_promp(b=5, j=2, seed=9)
    rng = np.random.default_rng(10)
    w = rng.multivariate_normal(truth.mean, truth.cov, 4000)
    phases = [np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 28)])) for _ in w]
    values = [
        pm.trajectories(truth, wi[None], z)[0] + rng.normal(0, 0.01, (len(z), 2))
        for wi, z in zip(w, phases, strict=True)
    ]
    got = pm.learn(phases, values, truth.names, 5, overlap=0.7, ridge=1e-9, covariance_ridge=0.0, duration_s=1.0)
    assert np.abs(got.mean - truth.mean).max() < 0.05
    assert np.abs(got.cov - truth.cov).max() < 0.1 * np.abs(truth.cov).max()
    assert np.allclose(np.sqrt(got.noise_var), 0.01, rtol=0.1)


def test_the_basis_count_is_chosen_from_the_data():
    rng = np.random.default_rng(11)
    phases = [np.linspace(0, 1, 40) for _ in range(5)]
    values = [np.stack([np.sin(2 * np.pi * z), np.cos(np.pi * z)], 1) + rng.normal(0, 1e-3, (40, 2)) for z in phases]
    choice = pm.choose_basis_count(phases, values, 0.7, 1e-9)
    assert choice.source == "data" and 4 <= choice.count <= 20
    assert choice.count in dict(choice.cv_mse) and "within 10% of the best" in choice.reason


def test_dtw_moves_a_late_turn_onto_the_others():
    grid = np.linspace(0, 1, 60)
    early = [np.stack([np.tanh((grid - 0.4) * 20)], 1) for _ in range(3)]
    late = np.stack([np.tanh((grid - 0.6) * 20)], 1)
    phases = align.dtw_phases([grid] * 4, [*early, late])
    i = int(np.argmin(np.abs(late[:, 0])))  # the late take's turn, at phase 0.6
    mean = (3 * early[0][:, 0] + late[:, 0]) / 4
    assert phases[3][i] == pytest.approx(grid[np.argmin(np.abs(mean))], abs=0.03)  # to the mean's turn, near 0.42
    assert all(np.all(np.diff(z) >= 0) and z[0] == 0 and z[-1] == 1 for z in phases)
