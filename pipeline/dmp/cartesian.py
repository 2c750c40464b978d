"""The ``cartesian`` planning mode: new end poses on the demonstration's own schedule.

Every goal-change DMP applies a goal change on the spring's schedule (with K = 100, D = 20,
39% of it by 0.3 tau, 80% by 0.6 tau) whatever the demonstration did: asked for a new end
orientation, the wrist turns while the hand still travels (the thesis's Figure 5.17). This
mode plans the endpoint instead, and changes it when the demonstration does:

1. A Cartesian DMP (:mod:`demoreel.pipeline.dmp.primitive`, the joint model's gains and basis) is
   learned on the cleaned endpoint poses of the same span: position ``x y z`` in ``base`` and
   the rotation vector ``rx ry rz`` of R(0)^T R(t), the orientation relative to the first
   pose in its own hand frame. Its reproduction is the demonstration's endpoint, smoothed.
2. Two schedules are read off the reproduction (:func:`schedules`): the translation's
   progress (how close the hand has come to its final position, never going back), and the
   turn's progress *after the translation is done*: 0 until the reproduction's t_T (the
   early-turn measure's, :mod:`demoreel.pipeline.dmp.early_turn`), then the fraction of the turn
   still left at t_T that the demonstration has made since.
3. A query's position change (start and goal offsets) is blended in along the translation's
   progress, its end-orientation change along the turn's: ``p(t) = p_r(t) + (1 - P(t)) ds +
   P(t) dg`` and ``R(t) = R_r(t) exp(T(t) log C)`` with C the goal's turn in the hand frame.
   Both schedules reach 1 at tau, so the plan ends on the goal pose exactly, and the turn
   starts only when the hand has arrived, as in the demonstration.
4. The poses every ``ik_step_s`` are solved by the IK stage's solver as one chain from the
   query's start joints (all plans' chains in one batch, :mod:`demoreel.pipeline.dmp.plan`), and
   a cubic spline clamped to rest at both ends gives joints and velocities on the plan's grid
   (:func:`spline_joints`); the planner checks limits as for any plan.

A demonstration with almost no turn (below :data:`MIN_TURN_DEG`), or whose turn is over when
its translation is, gets the requested turn on a minimum-jerk ramp from t_T to tau instead;
likewise a hand that hardly moves gets its position change on a ramp over the whole plan.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.config import DmpConfig
from demoreel.pipeline.contents import DmpModel, WindowStats
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.dmp.early_turn import translation_done_index
from demoreel.pipeline.dmp.learn import Demonstration, learn, on_window_grid
from demoreel.pipeline.robot.rotations import (
    rotation_angle_deg,
    rotation_from_quat_xyzw,
    rotation_from_rotvec,
    rotvec_from_rotation,
)
from demoreel.schemas.arrays import PoseSeries

CARTESIAN_NAMES = ("x", "y", "z", "rx", "ry", "rz")
# A turn smaller than this (degrees), or a remaining turn smaller than this fraction of it, is
# no schedule to follow: the requested turn then gets a minimum-jerk ramp after t_T.
MIN_TURN_DEG = 5.0
MIN_REMAINING = 0.05
# A hand moving less than this (metres) has no translation schedule.
MIN_TRAVEL_M = 0.01
# The turn gets at least this fraction of tau, even when the translation ends at the very end.
MIN_TURN_TIME = 0.1


def pose_demonstration(pose: PoseSeries, windows: WindowStats, first_ns: int, last_ns: int) -> Demonstration:
    """The endpoint demonstration over [``first_ns``, ``last_ns``]: positions and the rotation
    vector from the first pose (hand frame), on the window grid, gaps interpolated."""
    sel = (pose.stamp_ns >= first_ns) & (pose.stamp_ns <= last_ns)
    R = rotation_from_quat_xyzw(pose.quat_xyzw[sel])
    rv = rotvec_from_rotation(R[0].T @ R)
    return on_window_grid(pose.stamp_ns[sel], np.hstack([pose.position[sel], rv]), windows, CARTESIAN_NAMES)


def learn_cartesian(
    pose: PoseSeries,
    windows: WindowStats,
    joint_model: DmpModel,
    config: DmpConfig,
    basis_functions: int,
    basis: dmp.Responses | None = None,
) -> tuple[DmpModel, dmp.Responses]:
    """The Cartesian DMP over the joint model's span, with its basis count (its rotation
    vectors are relative to the first pose's hand rotation, which the planner reads from the
    pose itself), and its responses. ``basis``: the joint model's basis responses (the same
    span and count: not propagated again)."""
    last = joint_model.stamp_ns + round(joint_model.tau_s * 1e9)
    demo = pose_demonstration(pose, windows, joint_model.stamp_ns, last)
    config = dataclasses.replace(config, basis_functions=basis_functions)
    model, _, used = learn(demo, config, label=joint_model.label, basis=basis)
    return model, dmp.weighted(used, model.weights)


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """10u^3 - 15u^4 + 6u^5 of u clipped to [0, 1]: 0 -> 1 with zero velocity and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _progress(distance_to_end: np.ndarray) -> np.ndarray:
    """Monotone progress 0 -> 1 from a distance to the final state: 1 - d / max d, never going back."""
    top = distance_to_end.max()
    return (
        np.maximum.accumulate(np.clip(1.0 - distance_to_end / top, 0.0, 1.0))
        if top > 0
        else np.ones_like(distance_to_end)
    )


@dataclass(frozen=True)
class Schedules:
    """When the demonstration translates and turns, on the Cartesian model's grid (M,).

    ``translation`` and ``turn`` rise from 0 to 1; ``translation_done_s`` is the
    reproduction's t_T, where ``turn`` starts; ``turn_source`` says whether the turn follows
    the demonstration (``demonstration``) or a minimum-jerk ramp (``ramp``), and why.
    """

    time_s: np.ndarray
    translation: np.ndarray
    turn: np.ndarray
    translation_done_s: float
    turn_source: str


def reproduction(
    model: DmpModel, first_rotation: np.ndarray, resp: dmp.Responses | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time (M,), position (M, 3), hand rotation (M, 3, 3)) of the Cartesian reproduction;
    ``resp``: the model's responses, when at hand."""
    r = dmp.rollout(model, resp=resp)
    x = r.position[0]
    return r.time_s, x[:, :3], first_rotation @ rotation_from_rotvec(x[:, 3:])


def schedules(time_s: np.ndarray, position_m: np.ndarray, rotation: np.ndarray) -> Schedules:
    """The translation and turn schedules of a reproduced endpoint path (see the module docstring)."""
    tau = time_s[-1]
    travel = np.linalg.norm(position_m - position_m[-1], axis=1)
    translation = _progress(travel) if travel.max() >= MIN_TRAVEL_M else minimum_jerk(time_s / tau)
    i = translation_done_index(position_m)
    t_h = min(float(time_s[i]), (1.0 - MIN_TURN_TIME) * tau)
    to_end = rotation_angle_deg(rotation, rotation[-1])
    progress = _progress(to_end)
    left = 1.0 - progress[np.searchsorted(time_s, t_h)]
    if to_end.max() >= MIN_TURN_DEG and left >= MIN_REMAINING:
        done = progress[np.searchsorted(time_s, t_h)]
        turn = np.where(time_s <= t_h, 0.0, np.clip((progress - done) / left, 0.0, 1.0))
        source = "demonstration"
    else:
        turn = minimum_jerk((time_s - t_h) / (tau - t_h))
        source = "ramp: " + (
            "the demonstration hardly turns" if to_end.max() < MIN_TURN_DEG else "its turn is over by t_T"
        )
    return Schedules(time_s, translation, turn, t_h, source)


def planned_poses(
    position_m: np.ndarray,
    rotation: np.ndarray,
    sched: Schedules,
    start_offset_m: np.ndarray,
    goal_offset_m: np.ndarray,
    goal_turn: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Endpoint poses of Q queries along the reproduction (M samples).

    Parameters
    ----------
    position_m, rotation : (M, 3), (M, 3, 3) the reproduction's hand poses
    sched : its :class:`Schedules`
    start_offset_m, goal_offset_m : (Q, 3) metres, ``base``
    goal_turn : (Q, 3) rotation vectors of the goal's turn in the hand frame, rad

    Returns
    -------
    position (Q, M, 3), hand rotation (Q, M, 3, 3)
    """
    P = sched.translation[None, :, None]
    pos = position_m[None] + (1.0 - P) * start_offset_m[:, None] + P * goal_offset_m[:, None]
    turn = rotation_from_rotvec((sched.turn[None, :, None] * goal_turn[:, None]).reshape(-1, 3))
    rot = rotation[None] @ turn.reshape(len(goal_turn), len(sched.time_s), 3, 3)
    return pos, rot


def spline_joints(knot_s: np.ndarray, q_rad: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joints and velocities (M, J) on ``time_s`` through IK solutions ``q_rad`` (K, J) at
    ``knot_s`` (K,): a cubic spline clamped to rest at both ends, like the DMP's start."""
    from scipy.interpolate import CubicSpline  # here: importing scipy costs a command more than a plan

    spline = CubicSpline(knot_s, q_rad, bc_type="clamped", axis=0)
    return spline(time_s), spline(time_s, 1)


def knot_indices(samples: int, dt_s: float, ik_step_s: float) -> np.ndarray:
    """Indices of the grid samples solved by IK: every ``ik_step_s``, first and last included."""
    every = max(1, round(ik_step_s / dt_s))
    idx = np.arange(0, samples, every)
    return idx if idx[-1] == samples - 1 else np.append(idx, samples - 1)
