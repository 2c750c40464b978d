"""The ``[dmp]`` stage (docs/method.md, steps 8-9): learn a take's DMPs, plan its queries, add them.

:func:`learn_take` learns the joint DMP from ``/ik/joint_states`` (and the endpoint DMP of the
``cartesian`` mode from ``/clean/pose``); :func:`add_plans` plans queries for any number of
derived files in one batched IK solve and returns them with the plans added. One code path
serves the stage (``reproduce`` and the config's ``[[dmp.plan]]``), the runner (queries a
``demoreel plan`` recorded in the file, planned again after a config change) and
``demoreel plan`` itself.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from demoreel.pipeline.config import REPRODUCE, PipelineConfig, PlanQuery, config_from_dict, section_from_dict
from demoreel.pipeline.contents import SOURCE_BUILTIN, SOURCE_COMMAND, SOURCE_CONFIG, Derived, PlanStatus
from demoreel.pipeline.derived.provenance import provenance_config
from demoreel.pipeline.derived.topics import CARTESIAN_MODEL_TOPIC, PLAN_PREFIX, STATUS_SUFFIX
from demoreel.pipeline.dmp.cartesian import learn_cartesian
from demoreel.pipeline.dmp.learn import DemonstrationError, DmpStats, joint_demonstration, learn_joints
from demoreel.pipeline.dmp.plan import PlanOutcome, plan_batch, planner_of
from demoreel.pipeline.robot import kinematics
from demoreel.schemas.errors import InputError


@dataclass(frozen=True)
class DmpStageStats:
    """The ``[dmp]`` stage's statistics for one take: ``learn`` (the joint model's
    :class:`~demoreel.pipeline.dmp.learn.DmpStats`, None when nothing could be learned, ``message``
    saying why), and each plan's status by name, in order."""

    learn: DmpStats | None
    plans: tuple[tuple[str, str], ...]
    message: str | None = None


def reproduce_query() -> PlanQuery:
    return PlanQuery(REPRODUCE)


def learn_take(derived: Derived, config: PipelineConfig, label: str) -> tuple[Derived, DmpStats]:
    """``derived`` with its joint and endpoint DMPs; ``DemonstrationError`` without two solved poses."""
    if derived.ik_joint_states is None:
        raise DemonstrationError("no IK joints: a DMP needs at least two solved poses")
    chain = kinematics.baxter_right_arm(config.ik.tip)
    model, _, stats = learn_joints(
        derived.ik_joint_states, derived.ik_status, derived.windows, config.dmp, chain.limits_rad, label
    )
    model = dataclasses.replace(model, basis_reason=stats.basis_reason)
    cart = learn_cartesian(derived.pose, derived.windows, model, config.dmp, stats.basis_functions)
    return dataclasses.replace(derived, dmp_model=model, dmp_cartesian=cart), stats


def add_plans(
    items: Sequence[tuple[Derived, Sequence[tuple[PlanQuery, str]]]], config: PipelineConfig
) -> list[Derived]:
    """Each ``(derived, [(query, source), ...])`` with the queries planned and added (a plan of
    the same name is replaced), all IK in one batch. ``derived`` must have its DMP models."""
    jobs = []
    for derived, queries in items:
        model, joints = derived.dmp_model, derived.ik_joint_states
        if model is None or joints is None:
            raise ValueError("no DMP model in the derived data (require_models)")
        demo = joint_demonstration(joints, derived.ik_status, derived.windows)
        planner = planner_of(model, derived.dmp_cartesian, demo, derived.pose, config.ik, config.dmp)
        jobs += [(planner, q, source) for q, source in queries]
    outcomes = iter(plan_batch(jobs))
    return [_with(derived, [next(outcomes) for _ in queries]) for derived, queries in items]


def _with(derived: Derived, outcomes: list[PlanOutcome]) -> Derived:
    plans, paths, status = (
        dict(derived.dmp_plans or {}),
        dict(derived.dmp_plan_paths or {}),
        dict(derived.dmp_plan_status or {}),
    )
    for o in outcomes:
        name = o.status.name
        status[name] = o.status
        plans.pop(name, None)
        paths.pop(name, None)
        if o.plan is not None:
            plans[name] = o.plan
        if o.path is not None:
            paths[name] = o.path
    return dataclasses.replace(derived, dmp_plans=plans or None, dmp_plan_paths=paths or None, dmp_plan_status=status)


def stage_queries(config: PipelineConfig) -> list[tuple[PlanQuery, str]]:
    """The queries ``process`` always plans: ``reproduce``, then the config's ``[[dmp.plan]]``."""
    return [(reproduce_query(), SOURCE_BUILTIN)] + [(q, SOURCE_CONFIG) for q in config.dmp.plan]


def run_dmp(
    labels: Sequence[str], deriveds: Sequence[Derived], config: PipelineConfig
) -> list[tuple[Derived, DmpStageStats]]:
    """The stage over a batch of takes: learn each, plan the stage's queries for all at once.

    A take whose IK solved fewer than two poses gets no model; its statistics say so.
    """
    learned: list[tuple[Derived, DmpStats | None, str | None]] = []
    for d, label in zip(deriveds, labels, strict=True):
        try:
            learned.append((*learn_take(d, config, label), None))
        except DemonstrationError as err:
            learned.append((d, None, f"no DMP learned: {err}"))
    ready = [i for i, (_, stats, _) in enumerate(learned) if stats is not None]
    planned = add_plans([(learned[i][0], stage_queries(config)) for i in ready], config)
    out = [d for d, _, _ in learned]
    for i, d in zip(ready, planned, strict=True):
        out[i] = d
    return [
        (d, DmpStageStats(stats, tuple((n, s.status) for n, s in (d.dmp_plan_status or {}).items()), message))
        for d, (_, stats, message) in zip(out, learned, strict=True)
    ]


def recorded_queries(status: dict[str, PlanStatus] | None, where: str = "<derived file>") -> list[PlanQuery]:
    """The queries ``demoreel plan`` recorded (source ``command``), to plan again, checked like a
    ``[[dmp.plan]]`` table: ``InputError`` at ``where`` naming the status channel of one that is
    not a query (a file written by others)."""
    return [
        section_from_dict(
            PlanQuery,
            {
                "name": s.name,
                "start_offset_m": s.start_offset_m,
                "goal_offset_m": s.goal_offset_m,
                "goal_rotate_axis": s.goal_rotate_axis,
                "goal_rotate_deg": s.goal_rotate_deg,
                "mode": s.mode,
            },
            where,
            PLAN_PREFIX + name + STATUS_SUFFIX,
        )
        for name, s in (status or {}).items()
        if s.source == SOURCE_COMMAND
    ]


def derived_config(derived: Derived) -> PipelineConfig:
    """The config a derived file was made with (its provenance), ``InputError`` if unreadable."""
    return config_from_dict(provenance_config(derived), f"{derived.path}:provenance")


def require_models(derived: Derived, *, cartesian: bool = False) -> None:
    """``InputError`` unless the derived file has the DMP stage's output (and, for ``cartesian``
    plans, its endpoint DMP)."""
    if derived.dmp_model is None or derived.ik_joint_states is None:
        raise InputError(derived.path or "", "/dmp/model", "no DMP model: process the take with the [dmp] stage on")
    if cartesian and derived.dmp_cartesian is None:
        raise InputError(derived.path or "", CARTESIAN_MODEL_TOPIC, "no endpoint DMP: a cartesian plan needs it")
