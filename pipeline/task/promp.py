"""Probabilistic Movement Primitives (Paraschos et al. 2013) over joint trajectories.

A trajectory of J joints over the phase z in [0, 1] is ``q_j(z) = phi(z) . w_j`` with B
normalised Gaussian basis functions

    phi_b(z) = g_b(z) / sum_c g_c(z),   g_b(z) = exp(-(z - c_b)^2 / (2 h)),
    c_b = b / (B - 1),   h = -1 / (8 B^2 ln(overlap))

(the basis of movement_primitives' ``ProMP``, so the two can be compared number for number:
``bench/bench_promp.py``). The weights of all joints, ``w = [w_1 ... w_J]`` (J B,), joint
after joint, are Gaussian: mean ``mu`` (J B,) and a *full* covariance ``Sigma`` (J B, J B), so
joints co-vary. Observed joints carry white noise of variance ``noise_var_j`` per joint.

**Learning** (:func:`learn`): each take's weights by ridge regression of its samples on the
basis at their phases (every take keeps its own samples: no resampling), ``mu`` their mean,
``Sigma`` their sample covariance plus ``covariance_ridge`` times its mean diagonal (so it is
positive definite with fewer takes than weights), the noise the pooled residual variance of
the fits. The basis count is chosen from the data by the rule the DMP stage uses
(:func:`choose_basis_count`).

**Conditioning** (:func:`condition`) on joints observed at some phases is exact Gaussian
conditioning of the weights (Paraschos et al. 2013, eq. 5-6). The gain depends only on the
phases and the observation noise, never on the joints, so any number of queries at the same
phases are conditioned by one matrix product: the cost of 2,000 plans is one solve.

**Sampling** (:func:`sample`) draws weights from the Cholesky factor of the covariance and
maps them through the basis in one product.

Units: joints in rad, the phase dimensionless; rates per unit of phase (divide by the
duration for rad/s).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.dmp.primitive import BasisChoice, smallest_within
from demoreel.pipeline.taskfile.contents import ProMP

# Basis count from the data: K-fold cross-validation over every take's samples (the DMP stage's).
_CV_FOLDS = 5
_CV_MAX_BASIS = 40


def width(count: int, overlap: float) -> float:
    """The basis functions' variance h: neighbouring functions overlap by ``overlap``."""
    return -1.0 / (8.0 * count**2 * math.log(overlap))


def centres(count: int) -> np.ndarray:
    """(B,) centres, evenly spaced over [0, 1]."""
    return np.linspace(0.0, 1.0, count)


def features(phase: np.ndarray, count: int, overlap: float) -> np.ndarray:
    """(N, B) normalised basis functions at phases (N,)."""
    z = np.asarray(phase, np.float64)[:, None]
    g = np.exp(-((z - centres(count)) ** 2) / (2.0 * width(count, overlap)))
    return g / g.sum(axis=1, keepdims=True)


def feature_rates(phase: np.ndarray, count: int, overlap: float) -> np.ndarray:
    """(N, B) derivatives of :func:`features` with respect to the phase."""
    z = np.asarray(phase, np.float64)[:, None]
    h = width(count, overlap)
    g = np.exp(-((z - centres(count)) ** 2) / (2.0 * h))
    dg = g * (centres(count) - z) / h
    total, dtotal = g.sum(axis=1, keepdims=True), dg.sum(axis=1, keepdims=True)
    return (dg * total - g * dtotal) / total**2


@dataclass(frozen=True)
class Fits:
    """Every take's ridge fit: weights (M, J B), and the squared residuals summed per joint
    (M, J) with their degrees of freedom (M,) (samples less basis functions)."""

    weights: np.ndarray
    residual_sq: np.ndarray
    dof: np.ndarray


def fit_takes(phases: list[np.ndarray], values: list[np.ndarray], count: int, overlap: float, ridge: float) -> Fits:
    """Ridge weights of each take's samples ``values[i]`` (N_i, J) at ``phases[i]`` (N_i,).

    ``ridge`` is lambda of ``(Phi^T Phi + lambda I) w = Phi^T y``, as in movement_primitives'
    ``ProMP.weights``; the joints of one take share its basis matrix, so they are one solve.
    """
    weights, residual, dof = [], [], []
    for z, y in zip(phases, values, strict=True):
        phi = features(z, count, overlap)
        w = np.linalg.solve(phi.T @ phi + ridge * np.eye(count), phi.T @ y)  # (B, J)
        weights.append(w.T.ravel())
        residual.append(((phi @ w - y) ** 2).sum(axis=0))
        dof.append(max(len(z) - count, 1))
    return Fits(np.array(weights), np.array(residual), np.array(dof, np.float64))


def weight_distribution(weights: np.ndarray, covariance_ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean (J B,) and covariance (J B, J B) of the takes' weights (M, J B): the sample
    covariance (M - 1 in the denominator; zero for one take) plus ``covariance_ridge`` times
    its mean diagonal on the diagonal (a floor where that is zero)."""
    mu = weights.mean(axis=0)
    centred = weights - mu
    cov = centred.T @ centred / max(len(weights) - 1, 1)
    floor = max(float(np.trace(cov)) / len(mu), 1e-12)
    return mu, cov + covariance_ridge * floor * np.eye(len(mu))


def learn(
    phases: list[np.ndarray],
    values: list[np.ndarray],
    names: tuple[str, ...],
    count: int,
    *,
    overlap: float,
    ridge: float,
    covariance_ridge: float,
    duration_s: float,
) -> ProMP:
    """The ProMP of takes' samples ``values[i]`` (N_i, J) at ``phases[i]`` (N_i,) with
    ``count`` basis functions (see the module docstring); ``duration_s``: the plans' length."""
    fits = fit_takes(phases, values, count, overlap, ridge)
    mu, cov = weight_distribution(fits.weights, covariance_ridge)
    noise = fits.residual_sq.sum(axis=0) / fits.dof.sum()
    return ProMP(
        names=tuple(names),
        basis_functions=count,
        overlap=overlap,
        mean=mu,
        cov=cov,
        noise_var=np.maximum(noise, 1e-12),
        duration_s=float(duration_s),
    )


def choose_basis_count(phases: list[np.ndarray], values: list[np.ndarray], overlap: float, ridge: float) -> BasisChoice:
    """The smallest basis count whose left-out-sample error stops improving, by the DMP stage's
    rule: interleaved 5-fold cross-validation over every take's samples (each take's first and
    last always train), counts 2 to min(40, fewest samples of a take / 2), the smallest within
    10% of the best."""
    top = max(2, min(_CV_MAX_BASIS, min(len(z) for z in phases) // 2))
    scores = []
    for count in range(2, top + 1):
        err, n = 0.0, 0
        for k in range(_CV_FOLDS):
            tr_z, tr_y, te = [], [], []
            for z, y in zip(phases, values, strict=True):
                i = np.arange(len(z))
                test = (i % _CV_FOLDS == k) & (i > 0) & (i < len(z) - 1)
                tr_z.append(z[~test])
                tr_y.append(y[~test])
                te.append((z[test], y[test]))
            fits = fit_takes(tr_z, tr_y, count, overlap, ridge)
            for w, (z, y) in zip(fits.weights, te, strict=True):
                if len(z):
                    pred = features(z, count, overlap) @ w.reshape(-1, count).T
                    err += float(((pred - y) ** 2).sum())
                    n += y.size
        scores.append((count, err / max(n, 1)))
    return smallest_within(scores, _CV_FOLDS)


def design(promp: ProMP, phase: np.ndarray, rates: bool = False) -> np.ndarray:
    """(N, J, J B) maps from the weights to the J joints at phases (N,) (their rates with ``rates``)."""
    b, j = promp.basis_functions, len(promp.names)
    phi = (feature_rates if rates else features)(phase, b, promp.overlap)
    out = np.zeros((len(phi), j, j * b))
    for k in range(j):
        out[:, k, k * b : (k + 1) * b] = phi
    return out


def mean_trajectory(promp: ProMP, phase: np.ndarray, rates: bool = False) -> np.ndarray:
    """(N, J) the mean joints at phases (N,) (per unit of phase with ``rates``)."""
    phi = (feature_rates if rates else features)(phase, promp.basis_functions, promp.overlap)
    return phi @ promp.mean.reshape(len(promp.names), -1).T


def std_trajectory(promp: ProMP, phase: np.ndarray, *, with_noise: bool = False) -> np.ndarray:
    """(N, J) the standard deviation of each joint at phases (N,): of the trajectory, plus the
    observation noise with ``with_noise`` (how far a new take's samples spread)."""
    b, j = promp.basis_functions, len(promp.names)
    phi = features(phase, b, promp.overlap)
    blocks = promp.cov.reshape(j, b, j, b)[np.arange(j), :, np.arange(j), :]  # (J, B, B) each joint's own
    var = np.einsum("nb,jbc,nc->nj", phi, blocks, phi)
    if with_noise:
        var = var + promp.noise_var
    return np.sqrt(np.maximum(var, 0.0))


@dataclass(frozen=True)
class Conditioned:
    """Q queries conditioned at the same phases: weight means (Q, J B) and the one covariance
    (J B, J B) they share (the covariance does not depend on the observed joints)."""

    mean: np.ndarray
    cov: np.ndarray

    def promp(self, prior: ProMP, i: int = 0) -> ProMP:
        """Query ``i`` as a :class:`ProMP` of its own."""
        return dataclasses.replace(prior, mean=self.mean[i], cov=self.cov)


def condition(promp: ProMP, phase: np.ndarray, joints: np.ndarray, std_rad: float | np.ndarray) -> Conditioned:
    """Exact Gaussian conditioning on joints observed at phases.

    Parameters
    ----------
    promp : the prior
    phase : (O,) phases of the observations (0 the start, 1 the goal, between: via-points)
    joints : (O, J) observed joints, rad, or (Q, O, J) for Q queries at the same phases
    std_rad : the observations' standard deviation, rad (scalar, or (O,) per observation)

    Returns
    -------
    :class:`Conditioned` with Q = 1 for (O, J) joints
    """
    q = np.asarray(joints, np.float64)
    q = q[None] if q.ndim == 2 else q
    o, j = q.shape[1:]
    H = design(promp, np.asarray(phase, np.float64)).reshape(o * j, -1)  # (O J, J B)
    r = np.broadcast_to(np.asarray(std_rad, np.float64), (o,))
    R = np.diag(np.repeat(r**2, j))
    SH = promp.cov @ H.T  # (J B, O J)
    S = H @ SH + R
    gain = np.linalg.solve(S, SH.T).T  # Sigma H^T S^-1, S symmetric
    innovation = q.reshape(len(q), o * j) - H @ promp.mean
    mean = promp.mean + innovation @ gain.T
    cov = promp.cov - gain @ SH.T
    return Conditioned(mean, (cov + cov.T) / 2.0)


def trajectories(promp: ProMP, weights: np.ndarray, phase: np.ndarray, rates: bool = False) -> np.ndarray:
    """(S, N, J) the trajectories of S weight vectors (S, J B) at phases (N,)."""
    phi = (feature_rates if rates else features)(phase, promp.basis_functions, promp.overlap)
    w = np.asarray(weights, np.float64).reshape(len(weights), len(promp.names), -1)
    return np.einsum("nb,sjb->snj", phi, w)


def sample(promp: ProMP, phase: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, N, J) trajectories drawn from the distribution at phases (N,), all at once."""
    cov = promp.cov
    jitter = 1e-12 * max(float(np.trace(cov)) / len(cov), 1e-300)
    L = np.linalg.cholesky(cov + jitter * np.eye(len(cov)))
    w = promp.mean + rng.standard_normal((n, len(cov))) @ L.T
    return trajectories(promp, w, phase)


@dataclass(frozen=True)
class Likelihood:
    """How well one take's samples fit a ProMP.

    Attributes
    ----------
    log_likelihood : log p(samples) under the trajectory distribution (observation noise
        included, every sample and joint jointly, with the full covariance)
    per_value : ``log_likelihood`` divided by the number of values (samples x joints), so
        takes of different lengths compare
    z : (N, J) each value's deviation from the mean in marginal standard deviations
    """

    log_likelihood: float
    per_value: float
    z: np.ndarray


def likelihood(promp: ProMP, phase: np.ndarray, values: np.ndarray) -> Likelihood:
    """The :class:`Likelihood` of samples ``values`` (N, J) at ``phase`` (N,)."""
    n, j = values.shape
    H = design(promp, phase)  # (N, J, J B)
    flat = H.reshape(n * j, -1)
    cov = flat @ promp.cov @ flat.T + np.diag(np.tile(promp.noise_var, n))
    resid = values.ravel() - flat @ promp.mean
    L = np.linalg.cholesky(cov)
    white = np.linalg.solve(L, resid)
    logdet = 2.0 * float(np.log(np.diag(L)).sum())
    ll = -0.5 * (float(white @ white) + logdet + n * j * math.log(2.0 * math.pi))
    z = resid.reshape(n, j) / np.sqrt(np.diag(cov)).reshape(n, j)
    return Likelihood(ll, ll / (n * j), z)
