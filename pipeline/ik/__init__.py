"""Stage 7: Baxter right-arm inverse kinematics for the cleaned endpoint poses.

Two modes (``IkConfig.mode``):

``sequential``
    The thesis's: pose i is seeded with the solution of pose i-1, pose 0 with ``first_seed``.
    A failed solve is never used as a seed: the chain goes on from its last good solution (or
    ``first_seed`` again), and a failed first solve is reported in the stats.
``tracks`` (default)
    K seeded tracks solved together in one batch, each started from a different solution of
    the first solvable pose; a track that fails is re-seeded near its last state (and when
    the best path still jumps or is too fast, tracks also run backward from the last pose).
    Dynamic programming over all track states then picks, per pose, the state that minimises
    the summed joint speeds (motion over the time between the poses' stamps, when given),
    penalised above the URDF's velocity limits and closer than ``limit_margin_rad`` to a limit.

Solving is damped least squares in float32 on the geometric Jacobian of a fused kernel,
every step projected onto the joint limits. Every solution is checked by the independent
float64 forward kinematics of :mod:`demoreel.pipeline.robot.kinematics`: success means position and
orientation residuals within tolerance and every joint within its limits. Failures are
reported per pose with a reason (``unreachable``, ``joint_limits``, ``not_converged``), never
dropped.

The modules, along the solver's seams:

- :mod:`~demoreel.pipeline.ik.targets` targets, :class:`IkResult` and the float64 check
- :mod:`~demoreel.pipeline.ik.kernel` the fused float32 FK and Jacobian
- :mod:`~demoreel.pipeline.ik.pool` the row pool: requests of all takes descending together
- :mod:`~demoreel.pipeline.ik.tracks` one take's solver, a generator of requests
- :mod:`~demoreel.pipeline.ik.path` the path choice over track states (no torch)
- :mod:`~demoreel.pipeline.ik.speed` joint speeds against the velocity limits (no torch)
- :mod:`~demoreel.pipeline.ik.summary` :func:`ik_summary`, the one IK summary of a take
- :mod:`~demoreel.pipeline.ik.solve` :func:`solve_ik`, :func:`solve_ik_batch` and the stats
- :mod:`~demoreel.pipeline.ik.incremental` one pose at a time, seeded by the last (the live view)

torch and pytorch-kinematics are imported when solving starts, never with this package.
"""

from demoreel.pipeline.ik.path import max_joint_jump_rad
from demoreel.pipeline.ik.solve import IkRunStats, IkStats, solve_ik, solve_ik_batch
from demoreel.pipeline.ik.speed import SpeedCheck, speed_check
from demoreel.pipeline.ik.summary import IkSummary, ik_summary
from demoreel.pipeline.ik.targets import (
    REASON_JOINT_LIMITS,
    REASON_NOT_CONVERGED,
    REASON_OK,
    REASON_UNREACHABLE,
    IkResult,
    tool_target_rotation,
    verify,
)

__all__ = [
    "REASON_JOINT_LIMITS",
    "REASON_NOT_CONVERGED",
    "REASON_OK",
    "REASON_UNREACHABLE",
    "IkResult",
    "IkRunStats",
    "IkStats",
    "IkSummary",
    "SpeedCheck",
    "ik_summary",
    "max_joint_jump_rad",
    "solve_ik",
    "solve_ik_batch",
    "speed_check",
    "tool_target_rotation",
    "verify",
]
