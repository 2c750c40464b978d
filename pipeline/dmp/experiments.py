"""The thesis's experiments (sections 4-5), the early-turn study and the reachability boundary.

For a take's demonstration label (``/dmp/model``'s):

- ``pick-place``: end 17 cm left and 13 cm up; then the start 20 cm left and 10 cm up as well.
- ``pour``: end 23 cm left and 23 cm lower; then the start 15 cm right and 10 cm up as well;
  then the end turn at 45 deg instead of the demonstrated one (the thesis's Figure 5.17).
  And the early-turn study: the end turn set to 15, 30, ..., 135 deg, alone and with the
  thesis's position offsets.
- any label: the reproduction, and the reachability boundary: the start moved right, left,
  up and down in 1 cm steps until the IK or a limit fails (the thesis: "IK fails beyond
  21 cm right").

Every query is planned in ``joint`` mode (the thesis's) and ``cartesian`` mode side by side
(the boundary in joint mode, as the thesis searched it), all in one batched IK solve per
round. "The end turn at T" turns the goal about the hand's approach axis ``a`` so that the
rotation about ``a`` from the first pose to the goal is T (signed like the demonstration's).

The early-turn goals (docs/stages/dmp.md): rho <= rho_demo + 0.10 with rho_demo the
``reproduce`` plan's; when rho_demo >= 0.3 the measure is not measuring the early turn on the
take (orientation noise) and ``rho_relative`` <= 0.10 is used instead, and the report says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoreel.pipeline.config import REPRODUCE, PipelineConfig, PlanQuery
from demoreel.pipeline.contents import PLAN_OK, SOURCE_CONFIG, Derived, PlanStatus
from demoreel.pipeline.dmp.learn import joint_demonstration
from demoreel.pipeline.dmp.plan import AXES, Planner, plan_batch, planner_of

# The thesis's position offsets, metres in base (+y the robot's left, +z up).
PICK_END = (0.0, 0.17, 0.13)
PICK_START = (0.0, 0.20, 0.10)
POUR_END = (0.0, 0.23, -0.23)
POUR_START = (0.0, -0.15, 0.10)
END_TURNS_DEG = tuple(range(15, 136, 15))
THESIS_END_TURN_DEG = 45.0
# Boundary search: 1 cm steps, at most this far.
BOUNDARY_STEP_M = 0.01
BOUNDARY_MAX_M = 0.50
DIRECTIONS = {"right": (0.0, -1.0, 0.0), "left": (0.0, 1.0, 0.0), "up": (0.0, 0.0, 1.0), "down": (0.0, 0.0, -1.0)}
# The early-turn goals.
RHO_MARGIN = 0.10
RHO_VALID_BELOW = 0.30
FINAL_POSITION_M = 0.01
FINAL_ORIENTATION_DEG = 2.0
VELOCITY_JUMP_FRACTION = 0.05


@dataclass(frozen=True)
class Experiment:
    """One query of the report: ``group`` (``thesis``, ``end turn``), what it asks in words,
    its offsets and goal turn, the end turn it sets (degrees, None for position-only) and its
    plan in each mode."""

    group: str
    description: str
    start_offset_m: tuple[float, float, float]
    goal_offset_m: tuple[float, float, float]
    goal_rotate_deg: float
    end_turn_deg: float | None
    joint: PlanStatus
    cartesian: PlanStatus

    def to_json(self) -> dict:
        return {
            "group": self.group,
            "description": self.description,
            "start_offset_m": list(self.start_offset_m),
            "goal_offset_m": list(self.goal_offset_m),
            "goal_rotate_deg": self.goal_rotate_deg,
            "end_turn_deg": self.end_turn_deg,
            "joint": status_json(self.joint),
            "cartesian": status_json(self.cartesian),
        }


@dataclass(frozen=True)
class Boundary:
    """The boundary in one direction: the largest start offset planned ``ok`` before the first
    failure (metres; 0 when the first step fails), and that failure (None when every step
    up to ``searched_m`` was ok)."""

    direction: str
    last_ok_m: float
    searched_m: float
    first_failure: PlanStatus | None

    def to_json(self) -> dict:
        f = self.first_failure
        return {
            "direction": self.direction,
            "last_ok_m": self.last_ok_m,
            "searched_m": self.searched_m,
            "first_failure": None if f is None else status_json(f),
        }


@dataclass(frozen=True)
class Goals:
    """The early-turn study's goals for the cartesian mode, as counts of the study's queries
    meeting each: rho (by ``measure``), final error, limits (status ok), velocity continuity."""

    queries: int
    measure: str
    rho: int
    final_error: int
    limits: int
    continuity: int

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ExperimentsReport:
    """Everything ``demoreel experiments`` prints.

    Attributes
    ----------
    label : the demonstration label the queries were chosen by
    demo_turn_deg : the demonstration's turn about the hand's ``a`` axis, first to last pose (signed)
    rho_demo, rho_demo_cartesian : rho of the joint ``reproduce`` plan and of the cartesian one
    measure_valid : rho_demo < 0.3 (else the goals use rho_relative)
    reproduce : the ``reproduce`` plan's status, joint and cartesian
    experiments : the thesis's queries and the early-turn study
    boundary : per direction
    goals : the early-turn study's goals (None without the study)
    """

    label: str
    demo_turn_deg: float
    rho_demo: float
    rho_demo_cartesian: float
    measure_valid: bool
    reproduce: tuple[PlanStatus, PlanStatus]
    experiments: tuple[Experiment, ...]
    boundary: tuple[Boundary, ...]
    goals: Goals | None

    def to_json(self) -> dict:
        return {
            "label": self.label,
            "demo_turn_deg": self.demo_turn_deg,
            "rho_demo": _num(self.rho_demo),
            "rho_demo_cartesian": _num(self.rho_demo_cartesian),
            "measure_valid": self.measure_valid,
            "reproduce": {"joint": status_json(self.reproduce[0]), "cartesian": status_json(self.reproduce[1])},
            "experiments": [e.to_json() for e in self.experiments],
            "boundary": [b.to_json() for b in self.boundary],
            "goals": None if self.goals is None else self.goals.to_json(),
        }


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def status_json(st: PlanStatus) -> dict:
    """A plan status as JSON (NaN as null)."""
    out = {}
    for k, v in st.__dict__.items():
        out[k] = list(v) if isinstance(v, tuple) else _num(v) if isinstance(v, float) else v
    return out


def demo_turn_deg(planner: Planner) -> float:
    """The demonstration's turn about the hand's ``a`` axis from its first pose to its last, degrees."""
    rel = Rotation.from_matrix(planner.start_rotation.T @ planner.goal_rotation)
    return float(np.degrees(rel.as_rotvec()[AXES["a"]]))


def end_turn_rotation(demo_turn: float, end_turn: float) -> float:
    """The goal turn about ``a`` (degrees) that makes the end turn ``end_turn``, signed like the demonstration's."""
    return math.copysign(end_turn, demo_turn) - demo_turn


def _queries(label: str, turn: float) -> list[tuple[str, str, tuple, tuple, float, float | None]]:
    """(group, description, start offset, goal offset, goal rotation, end turn) of a label's queries."""
    out: list[tuple[str, str, tuple, tuple, float, float | None]] = []
    if label == "pick-place":
        out += [
            ("thesis", "end 17 cm left, 13 cm up", (0.0, 0.0, 0.0), PICK_END, 0.0, None),
            ("thesis", "start 20 cm left, 10 cm up as well", PICK_START, PICK_END, 0.0, None),
        ]
    if label == "pour":
        t45 = end_turn_rotation(turn, THESIS_END_TURN_DEG)
        out += [
            ("thesis", "end 23 cm left, 23 cm lower", (0.0, 0.0, 0.0), POUR_END, 0.0, None),
            ("thesis", "start 15 cm right, 10 cm up as well", POUR_START, POUR_END, 0.0, None),
            ("thesis", f"end turn 45 deg instead of {abs(turn):.0f} as well", POUR_START, POUR_END, t45, 45.0),
        ]
        for t in END_TURNS_DEG:
            rot = end_turn_rotation(turn, t)
            out.append(("end turn", f"end turn {t} deg", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), rot, float(t)))
            out.append(("end turn", f"end turn {t} deg, thesis offsets", POUR_START, POUR_END, rot, float(t)))
    return out


def _boundary_queries() -> list[tuple[str, float, PlanQuery]]:
    steps = round(BOUNDARY_MAX_M / BOUNDARY_STEP_M)
    out = []
    for direction, unit in DIRECTIONS.items():
        for k in range(1, steps + 1):
            d = k * BOUNDARY_STEP_M
            dx, dy, dz = (round(d * u, 6) + 0.0 for u in unit)
            out.append((direction, d, PlanQuery(f"start-{direction}-{k}cm", (dx, dy, dz))))
    return out


def run_experiments(derived: Derived, config: PipelineConfig) -> ExperimentsReport:
    """Plan every query of the take's label in both modes, and the boundary search."""
    model, joints = derived.dmp_model, derived.ik_joint_states
    if model is None or joints is None:
        raise ValueError("no DMP model in the derived data")
    demo = joint_demonstration(joints, derived.ik_status, derived.windows)
    planner = planner_of(model, derived.dmp_cartesian, demo, derived.pose, config.ik, config.dmp)
    turn = demo_turn_deg(planner)
    specs = _queries(model.label, turn)
    jobs = [
        (planner, PlanQuery(REPRODUCE), SOURCE_CONFIG),
        (planner, PlanQuery(REPRODUCE, mode="cartesian"), SOURCE_CONFIG),
    ]
    for i, (_, _, start, goal, rot, _) in enumerate(specs):
        for mode in ("joint", "cartesian"):
            jobs.append((planner, PlanQuery(f"q{i}-{mode}", start, goal, "a", rot, mode), SOURCE_CONFIG))
    bounds = _boundary_queries()
    jobs += [(planner, q, SOURCE_CONFIG) for _, _, q in bounds]
    statuses = [o.status for o in plan_batch(jobs)]
    rep_joint, rep_cart = statuses[0], statuses[1]
    rows = tuple(
        Experiment(group, desc, start, goal, rot, end, statuses[2 + 2 * i], statuses[3 + 2 * i])
        for i, (group, desc, start, goal, rot, end) in enumerate(specs)
    )
    rest = statuses[2 + 2 * len(specs) :]
    boundary = []
    for direction in DIRECTIONS:
        steps = [(d, st) for (dirn, d, _), st in zip(bounds, rest, strict=True) if dirn == direction]
        failed = next(((d, st) for d, st in steps if st.status != PLAN_OK), None)
        last_ok = (
            0.0 if failed is None and not steps else (steps[-1][0] if failed is None else failed[0] - BOUNDARY_STEP_M)
        )
        boundary.append(Boundary(direction, round(last_ok, 6), BOUNDARY_MAX_M, None if failed is None else failed[1]))
    rho_demo = rep_joint.rho
    valid = math.isfinite(rho_demo) and rho_demo < RHO_VALID_BELOW
    study = [e for e in rows if e.group == "end turn"]
    return ExperimentsReport(
        label=model.label,
        demo_turn_deg=turn,
        rho_demo=rho_demo,
        rho_demo_cartesian=rep_cart.rho,
        measure_valid=valid,
        reproduce=(rep_joint, rep_cart),
        experiments=rows,
        boundary=tuple(boundary),
        goals=_goals([e.cartesian for e in study], rho_demo, valid) if study else None,
    )


def rho_met(st: PlanStatus, rho_demo: float, valid: bool) -> bool:
    """The early-turn goal: rho <= rho_demo + 0.10, or rho_relative <= 0.10 when the plain
    measure is not valid on the take. A plan with a trajectory whose turn (or, relative, whose
    change of turn) is below the measure's 1 deg has nothing to turn early and meets it."""
    value, bound = (st.rho, rho_demo + RHO_MARGIN) if valid else (st.rho_relative, RHO_MARGIN)
    if not math.isfinite(value):
        return math.isfinite(st.joint_mse_rad2)
    return value <= bound


def final_met(st: PlanStatus) -> bool:
    return st.final_position_error_m <= FINAL_POSITION_M and st.final_orientation_error_deg <= FINAL_ORIENTATION_DEG


def _goals(statuses: list[PlanStatus], rho_demo: float, valid: bool) -> Goals:
    return Goals(
        queries=len(statuses),
        measure="rho" if valid else "rho_relative",
        rho=sum(rho_met(s, rho_demo, valid) for s in statuses),
        final_error=sum(final_met(s) for s in statuses),
        limits=sum(s.status == PLAN_OK for s in statuses),
        continuity=sum(s.max_velocity_jump_fraction <= VELOCITY_JUMP_FRACTION for s in statuses),
    )
