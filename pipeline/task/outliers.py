"""Which takes disagree with the others: leave-one-out scores, the flag, and the reason.

A take's **log-likelihood** is that of its samples under the model learned from the other
takes, conditioned on the take's own first and last sample: a take is judged by its movement
between where it starts and where it ends, not by where those are (a take on another branch
of the arm's inverse kinematics starts elsewhere in joint space, and conditioning on its start
lets the model follow it there). It is divided by the number of values (samples x joints),
so takes of different lengths compare.

Its **score** is that number in robust standard deviations from the takes' median
(``1.4826 x`` the median absolute deviation); a take scoring below ``-[task] outlier_z`` is
an **outlier**. The flagged takes are left out of every model and the scores are computed
again, until the set of outliers stops changing: one bad take then cannot hide another by
widening the distribution they are both scored against. Outliers are flagged only from
:data:`MIN_TAKES` takes on, where a median and a spread mean something.

The **reason** says which joints are furthest from the model (in marginal standard
deviations, the joints that make up most of the take's squared deviations) and over which part
of the movement (the run of samples around the worst one where a worst joint stays beyond 2 and a third of its peak).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import ProMP

MIN_TAKES = 5
_MAD_TO_SD = 1.4826
# The reason's joints: the fewest whose squared deviations make up this share (at most three).
_SHARE = 0.6
_MAX_JOINTS = 3
_RUN_Z = 2.0
_ROUNDS = 10


@dataclass(frozen=True)
class Score:
    """One take's leave-one-out verdict: its :class:`~demoreel.pipeline.task.promp.Likelihood`
    (``z`` over its interior samples), the per-value log-likelihood and the robust score."""

    likelihood: pm.Likelihood
    log_likelihood: float
    score: float


def conditional_likelihood(model: ProMP, phase: np.ndarray, values: np.ndarray, std_rad: float) -> pm.Likelihood:
    """The likelihood of a take's interior samples under ``model`` conditioned on its first and
    last sample (see the module docstring)."""
    ends = np.array([phase[0], phase[-1]])
    given = pm.condition(model, ends, np.stack([values[0], values[-1]]), std_rad).promp(model)
    return pm.likelihood(given, phase[1:-1], values[1:-1])


def robust_scores(values: np.ndarray, among: np.ndarray) -> np.ndarray:
    """``values`` (M,) in robust standard deviations from the median of ``values[among]``."""
    ref = values[among]
    med = float(np.median(ref))
    spread = _MAD_TO_SD * float(np.median(np.abs(ref - med)))
    return (values - med) / max(spread, 1e-12)


def leave_one_out(
    learn_from: Callable[[list[int]], ProMP],
    phases: list[np.ndarray],
    values: list[np.ndarray],
    threshold: float,
    std_rad: float,
) -> tuple[list[Score], np.ndarray]:
    """Every take's :class:`Score` and the outliers (M,) bool.

    ``learn_from(indices)`` is the model of those takes. Rounds (at most 10) score every take
    against the others less the outliers so far, until the outliers stop changing.
    """
    m = len(phases)
    outlier = np.zeros(m, bool)
    scores: list[Score] = []
    for _ in range(_ROUNDS):
        lik = []
        for i in range(m):
            model = learn_from([k for k in range(m) if k != i and not outlier[k]])
            lik.append(conditional_likelihood(model, phases[i], values[i], std_rad))
        ll = np.array([x.per_value for x in lik])
        z = robust_scores(ll, ~outlier)
        scores = [Score(x, float(v), float(s)) for x, v, s in zip(lik, ll, z, strict=True)]
        new = (z < -threshold) if m >= MIN_TAKES else np.zeros(m, bool)
        if np.array_equal(new, outlier):
            break
        outlier = new
    return scores, outlier


@dataclass(frozen=True)
class Reason:
    """Why a take is an outlier: its worst joints, the part of the movement (phases), the
    largest deviation (marginal standard deviations) and the reason in words."""

    joints: tuple[str, ...]
    phase_from: float
    phase_to: float
    peak: float
    text: str


def reason(score: Score, names: tuple[str, ...], phase: np.ndarray, time_s: np.ndarray, measured: np.ndarray) -> Reason:
    """The :class:`Reason` of a take's score (its interior samples' deviations)."""
    z = np.abs(score.likelihood.z)  # (N - 2, J)
    if not z.size:
        return Reason((), float("nan"), float("nan"), float("nan"), "too few samples to say where")
    share = (z**2).sum(axis=0)
    order = np.argsort(share)[::-1]
    cum = np.cumsum(share[order]) / max(share.sum(), 1e-300)
    worst = order[: min(int(np.searchsorted(cum, _SHARE)) + 1, _MAX_JOINTS)]
    along = z[:, worst].max(axis=1)
    k = int(np.argmax(along))
    lo, hi = k, k
    edge = max(_RUN_Z, along[k] / 3.0)
    while lo > 0 and along[lo - 1] > edge:
        lo -= 1
    while hi < len(along) - 1 and along[hi + 1] > edge:
        hi += 1
    inner_z, inner_t, inner_m = phase[1:-1], time_s[1:-1], measured[1:-1]
    filled = int((~inner_m[lo : hi + 1]).sum())
    joints = tuple(names[j] for j in worst)
    text = (
        f"{', '.join(joints)} off by up to {along[k]:.1f} sd over {100 * inner_z[lo]:.0f}-{100 * inner_z[hi]:.0f}% "
        f"of the movement ({inner_t[lo]:.1f}-{inner_t[hi]:.1f} s of the take)"
    )
    if filled:
        text += f"; {filled} of its {hi - lo + 1} samples there filled in (no pose, or IK failed)"
    return Reason(joints, float(inner_z[lo]), float(inner_z[hi]), float(along[k]), text)
