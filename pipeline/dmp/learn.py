"""The ``[dmp]`` stage's learning: a demonstration from the IK stage's output, and its DMPs.

The demonstration is the take's IK joints (or the cleaned endpoint poses, for the Cartesian
model) on the window grid, from the first window with a solved pose to the last: windows
without a pose, and poses whose IK failed, are filled by interpolating the joints linearly
over time, and the statistics count them. tau is the demonstration's length, the phase and
the basis follow :class:`~demoreel.pipeline.config.DmpConfig`, and the weights are fitted by
:func:`~demoreel.pipeline.dmp.primitive.fit_weights`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import DmpConfig
from demoreel.pipeline.contents import MAX_PLAN_STEPS, DmpModel, IkStatus, JointStates, WindowStats
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.schemas.arrays import NS


class DemonstrationError(ValueError):
    """The IK output has too little to learn from (fewer than two solved poses), or a
    demonstration too long for its plans' sample time (``MAX_PLAN_STEPS``)."""


@dataclass(frozen=True)
class Demonstration:
    """N samples of J dimensions on the window grid.

    Attributes
    ----------
    stamp_ns : (N,) int64, the samples' stamps in the take's time base
    time_s : (N,) seconds since the first sample
    values : (N, J) the samples (rad for joints), interpolated where ``measured`` is false
    measured : (N,) bool, false where the sample was filled in
    names : (J,) dimension names
    """

    stamp_ns: np.ndarray
    time_s: np.ndarray
    values: np.ndarray
    measured: np.ndarray
    names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.stamp_ns)


def joint_demonstration(joints: JointStates, status: IkStatus | None, windows: WindowStats) -> Demonstration:
    """The joint-space demonstration: solved IK poses on the window grid, gaps interpolated.

    A pose whose IK failed counts as missing (its joints are only the closest attempt).
    ``DemonstrationError`` when fewer than two poses were solved.
    """
    ok = np.ones(len(joints), bool) if status is None else np.asarray(status.success, bool)
    if ok.sum() < 2:
        raise DemonstrationError(f"IK solved {int(ok.sum())} of {len(ok)} poses, and a DMP needs at least two")
    return on_window_grid(joints.stamp_ns[ok], joints.position[ok], windows, joints.name)


def on_window_grid(
    stamp_ns: np.ndarray, values: np.ndarray, windows: WindowStats, names: tuple[str, ...]
) -> Demonstration:
    """Samples ``values`` (N, J) at ``stamp_ns`` (N,) put on every window centre from the
    first sample to the last, linearly interpolated in time where a window has none."""
    grid = windows.stamp_ns[(windows.stamp_ns >= stamp_ns[0]) & (windows.stamp_ns <= stamp_ns[-1])]
    grid = np.union1d(grid, stamp_ns)  # a sample off the grid (another window length) is kept
    measured = np.isin(grid, stamp_ns)
    t = (grid - grid[0]) / NS
    ts = (stamp_ns - grid[0]) / NS
    filled = np.stack([np.interp(t, ts, values[:, j]) for j in range(values.shape[1])], axis=1)
    return Demonstration(grid.astype(np.int64), t, filled, measured, tuple(names))


@dataclass(frozen=True)
class DmpStats:
    """The ``[dmp]`` stage's learning statistics for one take.

    Attributes
    ----------
    samples : demonstration samples (windows from the first solved pose to the last)
    interpolated : of them, filled in by interpolation (no pose, or IK failed)
    tau_s : the demonstration's length, seconds
    basis_functions : the count used
    basis_source : ``config`` (the config's ``basis_functions``) or ``data`` (chosen by
        cross-validation because the config left it at 0)
    basis_reason : why that count, in words
    reproduction_mse_rad2 : squared joint error of the reproduction at the measured samples,
        mean over samples and joints, rad^2
    goal_error_fraction : largest |x(tau) - goal| of a joint as a fraction of its range
    """

    samples: int
    interpolated: int
    tau_s: float
    basis_functions: int
    basis_source: str
    basis_reason: str
    reproduction_mse_rad2: float
    goal_error_fraction: float


def gains(config: DmpConfig) -> tuple[float, float, float]:
    """(K, D, alpha) of the config: D = 2 sqrt(K) for ``"critical"``."""
    d = dmp.critical_damping(config.k_gain) if config.d_gain == "critical" else float(config.d_gain)
    return float(config.k_gain), d, dmp.phase_constant(config.phase_at_tau)


def learn(
    demo: Demonstration, config: DmpConfig, *, label: str = "", basis: dmp.Responses | None = None
) -> tuple[DmpModel, dmp.BasisChoice, dmp.Responses]:
    """A DMP per dimension of ``demo`` with the config's gains and basis (chosen from the data
    when ``basis_functions`` is 0), stamped at the first sample; ``label`` is the take's.

    Returns the model, how its basis count was chosen, and the basis functions' responses it
    was fitted with (:func:`~demoreel.pipeline.dmp.primitive.basis_responses`): pass them as
    ``basis`` to learn another demonstration of the same span and count without propagating
    again, and to :func:`~demoreel.pipeline.dmp.primitive.weighted` for the model's own."""
    k, d, alpha = gains(config)
    tau = float(demo.time_s[-1])
    steps = max(1, round(tau / config.dt_s))
    if steps > MAX_PLAN_STEPS:  # what the fit allocates grows with the steps
        raise DemonstrationError(
            f"the demonstration lasts {tau:.1f} s: at [dmp] dt_s = {config.dt_s:g} s its plans would take {steps} "
            f"steps, more than {MAX_PLAN_STEPS}"
        )
    setup = dmp.FitSetup(k, d, alpha, steps, config.basis_overlap, config.end_at_rest)
    if config.basis_functions:
        choice = dmp.BasisChoice(config.basis_functions, "config", f"{config.basis_functions} from the config")
    else:
        choice = dmp.choose_basis_count(demo.time_s, demo.values, setup)
    design = dmp.fit_design(demo.time_s, setup, choice.count, basis)
    fit = dmp.fit_weights(demo.time_s, demo.values, setup, choice.count, design=design)
    centres, widths = dmp.basis(choice.count, alpha, config.basis_overlap)
    model = DmpModel(
        names=demo.names,
        stamp_ns=int(demo.stamp_ns[0]),
        tau_s=tau,
        dt_s=tau / steps,
        k_gain=k,
        d_gain=d,
        alpha=alpha,
        centres=centres,
        widths=widths,
        weights=fit.weights,
        start=demo.values[0].copy(),
        goal=demo.values[-1].copy(),
        label=label,
    )
    return model, choice, design[3]


def measured_mse(time_s: np.ndarray, position: np.ndarray, velocity: np.ndarray, demo: Demonstration) -> float:
    """Squared difference between a trajectory (M, J) on ``time_s`` (M,) and the
    demonstration at its measured samples (not the interpolated ones), mean over samples and
    dimensions; the trajectory between its samples by cubic Hermite interpolation."""
    at = dmp.hermite(time_s, position, velocity, demo.time_s[demo.measured])
    return float(np.mean((at - demo.values[demo.measured]) ** 2))


def reproduction_error(
    model: DmpModel, demo: Demonstration, limits_rad: np.ndarray, resp: dmp.Responses | None = None
) -> tuple[float, float]:
    """(MSE at the measured samples, rad^2; largest end error as a fraction of a joint's range);
    ``resp``: the model's responses, when at hand."""
    r = dmp.rollout(model, resp=resp)
    span = limits_rad[:, 1] - limits_rad[:, 0]
    mse = measured_mse(r.time_s, r.position[0], r.velocity[0], demo)
    return mse, float(np.max(np.abs(r.position[0, -1] - model.goal) / span))


def learn_joints(
    joints: JointStates,
    status: IkStatus | None,
    windows: WindowStats,
    config: DmpConfig,
    limits_rad: np.ndarray,
    label: str = "",
) -> tuple[DmpModel, Demonstration, DmpStats, dmp.Responses]:
    """The stage's learning for one take: the joint demonstration, its model and statistics,
    and the basis functions' responses it was fitted with (see :func:`learn`)."""
    demo = joint_demonstration(joints, status, windows)
    model, choice, basis = learn(demo, config, label=label)
    mse, end = reproduction_error(model, demo, limits_rad, dmp.weighted(basis, model.weights))
    stats = DmpStats(
        samples=len(demo),
        interpolated=int((~demo.measured).sum()),
        tau_s=model.tau_s,
        basis_functions=choice.count,
        basis_source=choice.source,
        basis_reason=choice.reason,
        reproduction_mse_rad2=mse,
        goal_error_fraction=end,
    )
    return model, demo, stats, basis
