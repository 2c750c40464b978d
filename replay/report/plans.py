"""A take's DMP plans as the report shows them: each plan's trajectory in the demonstration's
joint order and time base (:class:`PlanTrack`) and its status (:class:`PlanInfo`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.contents import PLAN_OK, PlanStatus
from demoreel.pipeline.robot import baxter
from demoreel.replay.take_view import TakeView, arm_order, derived_config


@dataclass(frozen=True)
class PlanTrack:
    """One DMP plan on the take's timeline, in Baxter's joint order.

    ``time_s`` (M,) seconds since the take's first frame (a plan stamped before the take starts
    with it, as in the viewer), ``q_rad`` (M, 7), ``endpoint_m`` (M', 3) the planned endpoint
    path in ``base`` (the stored ``/dmp/plan/NAME/path``, else forward kinematics of ``q_rad``
    for the IK's tip), ``endpoint_from`` ``"path"`` or ``"forward kinematics"``.
    """

    name: str
    time_s: np.ndarray
    q_rad: np.ndarray
    endpoint_m: np.ndarray
    endpoint_from: str


def plan_tracks(view: TakeView) -> dict[str, PlanTrack]:
    """Every plan of the take's derived file as a :class:`PlanTrack`, by name."""
    d = view.derived
    if d is None or not d.dmp_plans:
        return {}
    out = {}
    chain = None
    for name, plan in sorted(d.dmp_plans.items()):
        q = arm_order(plan.joint_names, plan.positions, d.path, f"/dmp/plan/{name}")
        t = max(float(view.seconds(plan.stamp_ns)), 0.0) + plan.time_from_start_s
        path = view.plan_paths.get(name)
        if path is not None and len(path):
            xyz, source = path.position, "path"
        else:
            from demoreel.pipeline.robot import kinematics

            tip = d.ik_status.tip if d.ik_status is not None and d.ik_status.tip in baxter.TIP_LINKS else None
            chain = chain or kinematics.baxter_right_arm(tip or derived_config(d).ik.tip)
            xyz, source = (
                (kinematics.forward_kinematics(chain, q)[0] if len(q) else np.zeros((0, 3))),
                "forward kinematics",
            )
        out[name] = PlanTrack(name, t, q, xyz, source)
    return out


@dataclass(frozen=True)
class PlanInfo:
    """A plan against the demonstration it came from: its status (``/dmp/plan/NAME/status``:
    the query, ok or why not, and its measures), its size, and how far its start and goal are
    from the demonstration's (joint space: the first and last IK solutions; endpoint: the
    first and last ``/clean/pose``), which is what a generalisation asks for. A plan whose IK
    failed has a status and no trajectory: ``waypoints`` 0 and the rest None."""

    name: str
    status: PlanStatus | None
    waypoints: int
    duration_s: float | None
    start_s: float | None
    start_change_rad: float | None
    goal_change_rad: float | None
    start_shift_m: tuple[float, float, float] | None
    goal_shift_m: tuple[float, float, float] | None
    endpoint_from: str

    @property
    def ok(self) -> bool | None:
        """Whether its status is ``ok`` (None without a status)."""
        return None if self.status is None else self.status.status == PLAN_OK


def plan_info(view: TakeView, name: str, track: PlanTrack | None) -> PlanInfo:
    d = view.derived
    status = None if d is None else (d.dmp_plan_status or {}).get(name)
    if d is None or track is None or not len(track.q_rad):
        return PlanInfo(name, status, 0, None, None, None, None, None, None, "")
    q, xyz = track.q_rad, track.endpoint_m
    src_q = None
    if d.ik_joint_states is not None and len(d.ik_joint_states):
        src_q = arm_order(d.ik_joint_states.name, d.ik_joint_states.position, d.path, "/ik/joint_states")
    src_p = d.pose.position if len(d.pose) else None
    change = lambda i: None if src_q is None else float(np.abs(q[i] - src_q[i]).max())

    def shift(i: int) -> tuple[float, float, float] | None:
        if src_p is None or not len(xyz):
            return None
        x, y, z = (float(v) for v in xyz[i] - src_p[i])
        return x, y, z

    return PlanInfo(
        name=name,
        status=status,
        waypoints=len(q),
        duration_s=float(track.time_s[-1] - track.time_s[0]),
        start_s=float(track.time_s[0]),
        start_change_rad=change(0),
        goal_change_rad=change(-1),
        start_shift_m=shift(0),
        goal_shift_m=shift(-1),
        endpoint_from=track.endpoint_from,
    )


def plan_infos(view: TakeView, tracks: Mapping[str, PlanTrack]) -> tuple[PlanInfo, ...]:
    """Every plan of the take, by name: those with a trajectory and those with only a status."""
    names = sorted(set(tracks) | set((view.derived.dmp_plan_status if view.derived is not None else None) or {}))
    return tuple(plan_info(view, n, tracks.get(n)) for n in names)
