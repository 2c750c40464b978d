"""The held-out evaluation: leave one take out, predict it from the others, compare.

For each take of a task in turn, the others make the prediction of it from its own start and
goal (its demonstration's first and last joints), compared with its measured IK joints as a
joint RMSE over the movement after time normalisation (each sample at its phase):

- **ProMP**: the task learned from the other takes (less the outliers, as ``learn`` leaves
  them out; the task's basis count and alignment), conditioned exactly on the start and goal;
- **DMP**, the thesis's way: each other take's own DMP (its derived file's ``/dmp/model``,
  ``pipeline/dmp``) planned from the start to the goal, its time normalised; the error
  averaged over the other takes;
- **truth** (synthetic takes, when given): both predictions against the take's noise-free
  joints (the generator's exact poses through the same IK) instead of its measured ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.contents import DmpModel
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.task.learn import Learner
from demoreel.pipeline.taskfile.contents import TaskTake


@dataclass(frozen=True)
class HeldOut:
    """One left-out take: its name, the ProMP's and the single-take DMPs' joint RMSE against its
    IK joints (rad), and against its noise-free truth (NaN without one)."""

    take: str
    promp_rmse_rad: float
    dmp_rmse_rad: float
    promp_truth_rmse_rad: float = float("nan")
    dmp_truth_rmse_rad: float = float("nan")

    def to_json(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Evaluation:
    """Every left-out take and the medians over them (rad); ``ratio`` the ProMP's median over
    the DMP's."""

    takes: tuple[HeldOut, ...]

    def median(self, key: str) -> float:
        v = np.array([getattr(h, key) for h in self.takes], np.float64)
        v = v[np.isfinite(v)]
        return float(np.median(v)) if v.size else float("nan")

    @property
    def ratio(self) -> float:
        return self.median("promp_rmse_rad") / self.median("dmp_rmse_rad")

    def to_json(self) -> dict:
        keys = ("promp_rmse_rad", "dmp_rmse_rad", "promp_truth_rmse_rad", "dmp_truth_rmse_rad")
        out: dict = {k: _num(self.median(k)) for k in keys}
        out["ratio"] = _num(self.ratio)
        out["takes"] = [h.to_json() for h in self.takes]
        return out


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def _mean_rmse(predictions: Sequence[np.ndarray], target: np.ndarray, rows: np.ndarray) -> float:
    """The mean over ``predictions`` of each one's RMSE against ``target`` at ``rows``; NaN for none."""
    return float(np.mean([_rmse(p[rows], target[rows]) for p in predictions])) if predictions else math.nan


def dmp_prediction(model: DmpModel, start: np.ndarray, goal: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(N, J) a DMP planned from ``start`` to ``goal`` (J,) at phases (N,) of its own duration."""
    r = dmp.rollout(model, start, goal)
    return dmp.hermite(r.time_s / r.time_s[-1], r.position[0], r.velocity[0] * r.time_s[-1], phase)


def leave_one_out(
    learner: Learner,
    takes: Sequence[TaskTake],
    dmps: Sequence[DmpModel | None],
    std_rad: float,
    truth: Sequence[np.ndarray | None] | None = None,
) -> Evaluation:
    """The held-out evaluation of a task's takes (see the module docstring).

    ``learner`` holds the takes' aligned samples; ``takes`` their verdicts (outliers are left
    out of the models); ``dmps`` each take's own joint DMP (None: none); ``truth`` each take's
    noise-free joints at its samples (N, J), or None.
    """
    rows = []
    m = len(takes)
    for i, t in enumerate(takes):
        others = [k for k in range(m) if k != i and not takes[k].outlier]
        model = learner.model(others)
        y, z = learner.values[i], learner.phases[i]
        ends = np.stack([y[0], y[-1]])
        given = pm.condition(model, np.array([z[0], z[-1]]), ends, std_rad)
        pred = pm.trajectories(model, given.mean, z)[0]
        # the DMP's own time normalised: the left-out take's samples at their time over its length
        z_time = t.time_s / t.time_s[-1]
        dmp_preds = [dmp_prediction(m, y[0], y[-1], z_time) for m in (dmps[k] for k in others) if m is not None]
        meas = t.measured
        gt = None if truth is None else truth[i]
        everywhere = np.ones(len(y), bool)
        rows.append(
            HeldOut(
                take=t.name,
                promp_rmse_rad=_rmse(pred[meas], y[meas]),
                dmp_rmse_rad=_mean_rmse(dmp_preds, y, meas),
                promp_truth_rmse_rad=math.nan if gt is None else _rmse(pred, gt),
                dmp_truth_rmse_rad=math.nan if gt is None else _mean_rmse(dmp_preds, gt, everywhere),
            )
        )
    return Evaluation(tuple(rows))
