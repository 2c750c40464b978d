"""Dynamic Movement Primitives in the Pastor et al. 2009 form (docs/method.md step 8, thesis eq. 3.20-3.25).

One DMP per dimension (a joint, or a Cartesian coordinate), all driven by one phase:

    tau v' = K (g - x) - D v - K (g - x0) s + K f(s),   tau x' = v,   tau s' = -alpha s
    f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s),      psi_i(s) = exp(-h_i (s - c_i)^2)

``f`` is not scaled by ``g - x0`` (the Pastor form), so a dimension whose goal equals its
start does not blow up when the goal moves.

**Integration.** With K, D and tau fixed the system is linear with constant coefficients in
the state (x, v), driven by the goal, the start and f(s(t)), and s(t) = exp(-alpha t / tau)
is known exactly. One step of length h is therefore exact: z <- e^{Ah} z + the convolution
of the drive over the step, computed by Gauss-Legendre quadrature on the step (4 nodes:
exact for polynomials of degree 7; f varies on the scale of a basis function, far slower than
a step). Because the system is linear, a rollout from start x0 with velocity xd0 to goal g is

    x(t_k) = a_k x0 + b_k g + c_k xd0 + F_k

with a, b, c the responses to a unit start, goal and start velocity and F the response to the
learned forcing term, each computed once per model. :func:`rollout` plans any number of
start/goal variations from these four sequences: the same numbers a step-by-step
integration of each variation gives (to rounding), without a Python loop per variation.

**Learning.** The thesis fits the weights to eq. 3.24's target, which needs the second
derivative of a demonstration sampled every 0.5 s. demoreel fits them by least squares on the
rollout itself: x(t) is affine in the weights (x(t) = a x0 + b g + sum_i w_i phi_i(t), phi_i
the response to basis function i alone), so minimising the squared joint error between the
reproduction and the demonstration samples is a linear least-squares problem, solved with
the reproduction's end constrained to the goal (x(tau) = g exactly). On the demo's takes it
leaves about half the error of the eq. 3.24 fit (docs/stages/dmp.md).

Units: time in seconds, positions in the dimension's unit (rad for joints), velocities in
that unit per second (``xd``, not the DMP's internal v = tau xd).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from demoreel.pipeline.contents import DmpModel

# Gauss-Legendre nodes per integration step (see the module docstring).
_QUADRATURE_NODES = 4
# Ridge on the weights, relative to the mean diagonal of the normal equations: only keeps
# the fit defined when two basis functions' responses are nearly collinear.
_RIDGE = 1e-9
# Automatic basis count: K-fold cross-validation, candidates up to this many functions, and
# the tolerance of "no longer improving" (the smallest count within it of the best error).
_CV_FOLDS = 5
_CV_MAX_BASIS = 40
_CV_TOLERANCE = 0.10


@dataclass(frozen=True)
class Rollout:
    """Planned trajectories of G start/goal variations over M samples of J dimensions.

    ``time_s`` (M,), ``position`` (G, M, J), ``velocity`` (G, M, J) per second.
    """

    time_s: np.ndarray
    position: np.ndarray
    velocity: np.ndarray


def phase_constant(phase_at_tau: float) -> float:
    """alpha such that s(tau) = ``phase_at_tau`` (0.01 -> 4.605)."""
    return -math.log(phase_at_tau)


def critical_damping(k_gain: float) -> float:
    """D = 2 sqrt(K): the spring's fastest approach without overshoot."""
    return 2.0 * math.sqrt(k_gain)


def basis(count: int, alpha: float, overlap: float) -> tuple[np.ndarray, np.ndarray]:
    """Basis centres and widths, (B,) each.

    Centres are the phase at ``count`` evenly spaced times over [0, tau], so every part of
    the movement gets the same number of functions; the width ``h_i`` makes psi_i fall to
    ``overlap`` halfway to the next centre (the last one copies its neighbour's width).
    """
    centres = np.exp(-alpha * np.linspace(0.0, 1.0, count))
    if count == 1:
        return centres, np.ones(1)
    gap = -np.diff(centres)
    gap = np.append(gap, gap[-1])
    return centres, -4.0 * math.log(overlap) / gap**2


def forcing_features(s: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """(N, B) features psi_i(s) s / sum_j psi_j(s) of phases ``s`` (N,): f(s) = features @ w."""
    psi = np.exp(-widths * (np.asarray(s, np.float64)[:, None] - centres) ** 2)
    total = psi.sum(axis=1, keepdims=True)
    # Far below the last centre every psi underflows; the normalised weights are then the last one's.
    psi = np.where(total > 1e-300, psi / np.maximum(total, 1e-300), (np.arange(len(centres)) == len(centres) - 1))
    return psi * np.asarray(s, np.float64)[:, None]


@functools.lru_cache(maxsize=64)
def _step(
    k_gain: float, d_gain: float, tau_s: float, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One exact step of the spring over ``h``: E = e^{Ah} (2, 2), the quadrature nodes
    (Q,) within the step with their weights (Q,), and P (Q, 2) = e^{A(h - node)} [0, 1]: the
    effect at the step's end of a unit drive on v' at each node."""
    A = np.array([[0.0, 1.0 / tau_s], [-k_gain / tau_s, -d_gain / tau_s]])
    nodes, weights = np.polynomial.legendre.leggauss(_QUADRATURE_NODES)
    sigma, wq = (nodes + 1.0) * h / 2.0, weights * h / 2.0
    P = np.stack([expm(A * (h - s))[:, 1] for s in sigma])
    return expm(A * h), sigma, wq, P


def _propagate(E: np.ndarray, drive: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """States (M + 1, N, 2) of z_{k+1} = E z_k + drive_k for N systems, drive (M, N, 2), z0 (N, 2)."""
    out = np.empty((len(drive) + 1, *z0.shape))
    out[0] = z = z0
    Et = E.T
    for k in range(len(drive)):
        z = out[k + 1] = z @ Et + drive[k]
    return out


@dataclass(frozen=True)
class Responses:
    """A model's linear responses on its plan grid, (M,) each unless noted: to a unit start
    ``a``, goal ``b`` and start velocity ``c`` (position and velocity parts), and to its
    forcing term, ``F`` (M, J) and ``Fd`` (M, J)."""

    time_s: np.ndarray
    a: np.ndarray
    ad: np.ndarray
    b: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    cd: np.ndarray
    F: np.ndarray
    Fd: np.ndarray


def _drives(
    k_gain: float, d_gain: float, alpha: float, tau_s: float, steps: int, forcing: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """E and the per-step drives of a unit goal (M, 2), a unit start (M, 2) and of ``forcing``,
    a callable's values f at the quadrature times (M, Q, N) -> (M, N, 2)."""
    h = tau_s / steps
    E, sigma, wq, P = _step(k_gain, d_gain, tau_s, h)
    t0 = np.arange(steps) * h
    s = np.exp(-alpha * (t0[:, None] + sigma) / tau_s)  # (M, Q) phase at the quadrature nodes
    unit = (wq[:, None] * P).sum(axis=0) * (k_gain / tau_s)  # drive of K g / tau over one step
    shaped = np.einsum("q,qi,mq->mi", wq, P, s) * (k_gain / tau_s)  # of K s / tau
    goal = unit[None, :] - shaped  # K (g - x) ... - K g s: the goal's part
    start = shaped  # + K x0 s
    f = np.einsum("q,qi,mqn->mni", wq, P, forcing) * (k_gain / tau_s)
    return E, goal, start, f


def _responses(
    k_gain: float,
    d_gain: float,
    alpha: float,
    tau_s: float,
    steps: int,
    centres: np.ndarray,
    widths: np.ndarray,
    weights: np.ndarray,
) -> Responses:
    """The responses of a model (or of unit weights: ``weights`` = identity (B, B)) on its grid."""
    h = tau_s / steps
    _, sigma, _, _ = _step(k_gain, d_gain, tau_s, h)
    t_nodes = np.arange(steps)[:, None] * h + sigma
    s_nodes = np.exp(-alpha * t_nodes / tau_s)
    f_nodes = (forcing_features(s_nodes.ravel(), centres, widths) @ weights.T).reshape(steps, len(sigma), -1)
    E, goal, start, f = _drives(k_gain, d_gain, alpha, tau_s, steps, f_nodes)
    # Three unit systems (start, goal, start velocity) and the forcing of every dimension.
    n = f.shape[1]
    drive = np.zeros((steps, 3 + n, 2))
    drive[:, 0] = start
    drive[:, 1] = goal
    drive[:, 3:] = f
    z0 = np.zeros((3 + n, 2))
    z0[0, 0] = 1.0  # x(0) = x0
    z0[2, 1] = tau_s  # v(0) = tau xd0
    z = _propagate(E, drive, z0)
    x, xd = z[..., 0], z[..., 1] / tau_s
    return Responses(
        time_s=np.linspace(0.0, tau_s, steps + 1),
        a=x[:, 0], ad=xd[:, 0], b=x[:, 1], bd=xd[:, 1], c=x[:, 2], cd=xd[:, 2], F=x[:, 3:], Fd=xd[:, 3:],
    )  # fmt: skip


def responses(model: DmpModel) -> Responses:
    """The model's responses on its plan grid (see :class:`Responses`)."""
    return _responses(
        model.k_gain, model.d_gain, model.alpha, model.tau_s, model.steps, model.centres, model.widths, model.weights
    )


def rollout(
    model: DmpModel,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    start_velocity: np.ndarray | None = None,
    *,
    resp: Responses | None = None,
) -> Rollout:
    """Plans of G start/goal variations from t = 0 to tau, all at once.

    Parameters
    ----------
    model : the DMP
    start, goal : (G, J) or (J,) new start and goal; None: the demonstration's
    start_velocity : (G, J) or (J,) per second at t = 0; None: at rest
    resp : the model's :func:`responses`, when the caller plans with it repeatedly

    Returns
    -------
    :class:`Rollout` with position and velocity (G, M, J); G = 1 for (J,) inputs
    """
    r = responses(model) if resp is None else resp
    shape = (-1, len(model.names))
    x0 = np.asarray(model.start if start is None else start, np.float64).reshape(shape)
    g = np.asarray(model.goal if goal is None else goal, np.float64).reshape(shape)
    v0 = np.zeros_like(x0) if start_velocity is None else np.asarray(start_velocity, np.float64).reshape(shape)
    x0, g, v0 = np.broadcast_arrays(x0, g, v0)
    # (G, J, 3) coefficients times (3, M) responses: one matrix product, laid out (G, J, M) and
    # returned as a (G, M, J) view.
    coef = np.stack([x0, g, v0], axis=-1).reshape(-1, 3)
    n, j = x0.shape
    position = (coef @ np.stack([r.a, r.b, r.c])).reshape(n, j, -1) + r.F.T[None]
    velocity = (coef @ np.stack([r.ad, r.bd, r.cd])).reshape(n, j, -1) + r.Fd.T[None]
    position, velocity = np.swapaxes(position, 1, 2), np.swapaxes(velocity, 1, 2)
    return Rollout(r.time_s, position, velocity)


def hermite(time_s: np.ndarray, x: np.ndarray, xd: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Values at ``at_s`` (N,) of a trajectory known with its derivative on a grid: cubic
    Hermite interpolation (error O(h^4)). ``x``, ``xd`` (M, ...) on ``time_s`` (M,)."""
    at_s = np.clip(np.asarray(at_s, np.float64), time_s[0], time_s[-1])
    i = np.clip(np.searchsorted(time_s, at_s, side="right") - 1, 0, len(time_s) - 2)
    h = time_s[i + 1] - time_s[i]
    u = ((at_s - time_s[i]) / h).reshape(-1, *([1] * (x.ndim - 1)))
    hh = h.reshape(u.shape)
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * x[i] + h10 * hh * xd[i] + h01 * x[i + 1] + h11 * hh * xd[i + 1]


# ---------------------------------------------------------------------------------- learning


@dataclass(frozen=True)
class Fit:
    """A least-squares fit of B basis functions: weights (J, B) and the reproduction's
    squared error at the samples, mean over samples and dimensions."""

    weights: np.ndarray
    mse: float


def _design(
    t_s: np.ndarray, k_gain: float, d_gain: float, alpha: float, tau_s: float, steps: int, count: int, overlap: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Responses]:
    """The fit's linear model at sample times (N,): x(t) = a x0 + b g + Phi w.

    Returns a (N,), b (N,), Phi (N, B), and the unit-weight responses (for the end constraints).
    """
    centres, widths = basis(count, alpha, overlap)
    r = _responses(k_gain, d_gain, alpha, tau_s, steps, centres, widths, np.eye(count))
    at = lambda x, xd: hermite(r.time_s, x, xd, t_s)
    return at(r.a, r.ad), at(r.b, r.bd), at(r.F, r.Fd), r


@dataclass(frozen=True)
class FitSetup:
    """What a fit needs besides the samples: the gains K and D, the phase constant, the
    integration steps over tau, the basis overlap, and whether the reproduction ends at rest."""

    k_gain: float
    d_gain: float
    alpha: float
    steps: int
    overlap: float
    at_rest: bool = False


def fit_design(t_s: np.ndarray, setup: FitSetup, count: int) -> tuple:
    """What a fit of ``count`` basis functions at samples ``t_s`` (N,) solves with, whatever
    the samples' values and the training rows: the reproduction's responses to start, goal and
    each basis function (one propagation of 3 + B systems over tau)."""
    return _design(t_s, setup.k_gain, setup.d_gain, setup.alpha, float(t_s[-1]), setup.steps, count, setup.overlap)


def fit_weights(
    t_s: np.ndarray,
    x: np.ndarray,
    setup: FitSetup,
    count: int,
    train: np.ndarray | None = None,
    design: tuple | None = None,
) -> Fit:
    """Weights (J, B) of ``count`` basis functions whose reproduction best matches samples
    ``x`` (N, J) at ``t_s`` (N,) and ends on the goal, x(tau) = x[-1] exactly; with
    ``setup.at_rest`` also x'(tau) = 0. ``train`` (N,) bool limits the fit to some samples (the
    error is then over the others); ``design``: :func:`fit_design`'s, when already made."""
    a, b, Phi, r = fit_design(t_s, setup, count) if design is None else design
    x0, g = x[0], x[-1]
    target = x - a[:, None] * x0 - b[:, None] * g  # (N, J): what the forcing term must add
    # End constraints C w = e per dimension: position on the goal and, at rest, velocity zero
    # (when there are enough basis functions to meet both).
    C = np.stack([r.F[-1], r.Fd[-1]])[: 2 if setup.at_rest and count > 2 else 1]
    e = np.stack([g - r.a[-1] * x0 - r.b[-1] * g, -(r.ad[-1] * x0 + r.bd[-1] * g)])[: len(C)]
    rows = np.ones(len(t_s), bool) if train is None else train
    A = Phi[rows]
    n = A.T @ A
    n = n + np.eye(count) * (_RIDGE * max(np.trace(n) / count, 1e-300))
    # KKT system of min |A w - y|^2 subject to C w = e.
    c = len(C)
    kkt = np.zeros((count + c, count + c))
    kkt[:count, :count] = 2 * n
    kkt[:count, count:] = C.T
    kkt[count:, :count] = C
    rhs = np.vstack([2 * A.T @ target[rows], e])
    w = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:count].T
    test = ~rows if train is not None else rows
    err = (Phi[test] @ w.T + a[test, None] * x0 + b[test, None] * g) - x[test]
    return Fit(w, float(np.mean(err**2)) if err.size else 0.0)


@dataclass(frozen=True)
class BasisChoice:
    """How the basis count was chosen: ``count``, ``source`` (``config`` or ``data``) and the
    reason in words; for ``data`` the cross-validated error per count tried."""

    count: int
    source: str
    reason: str
    cv_mse: tuple[tuple[int, float], ...] = ()


def choose_basis_count(t_s: np.ndarray, x: np.ndarray, setup: FitSetup) -> BasisChoice:
    """The smallest basis count whose left-out-sample error stops improving.

    Interleaved K-fold cross-validation (the first and last samples, which fix start and goal,
    always train); counts from 2 to min(40, samples / 2), so never one per sample. The count
    chosen is the smallest whose error is within 10% of the best count's.
    """
    n = len(t_s)
    top = max(2, min(_CV_MAX_BASIS, n // 2))
    folds = np.arange(n) % _CV_FOLDS
    interior = np.zeros(n, bool)
    interior[1:-1] = True
    scores = []
    for count in range(2, top + 1):
        design = fit_design(t_s, setup, count)  # the same for every fold
        errs = []
        for k in range(_CV_FOLDS):
            test = interior & (folds == k)
            if test.any():
                errs.append(fit_weights(t_s, x, setup, count, ~test, design).mse)
        scores.append((count, float(np.mean(errs)) if errs else 0.0))
    return smallest_within(scores)


def smallest_within(scores: list[tuple[int, float]], folds: int = _CV_FOLDS) -> BasisChoice:
    """The rule every basis count chosen from the data follows: of the cross-validated
    ``(count, error)`` pairs, in increasing count, the smallest count whose error is within 10%
    of the best's (the DMP stage's and the task's ProMP)."""
    best_count, best = min(scores, key=lambda cs: cs[1])
    count, err = next((c, e) for c, e in scores if e <= best * (1 + _CV_TOLERANCE))
    reason = (
        f"{count} basis functions: the smallest whose left-out error ({err:.2e}, {folds}-fold) is within "
        f"{100 * _CV_TOLERANCE:.0f}% of the best ({best:.2e} at {best_count}); tried {scores[0][0]}-{scores[-1][0]}"
    )
    return BasisChoice(count, "data", reason, tuple(scores))
