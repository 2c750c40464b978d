"""The stages as the runner's steps: plain functions over arrays, in order, without I/O.

:data:`STEPS` is the runner's list of :class:`Step`; each takes a batch of takes, the
:class:`~demoreel.pipeline.contents.Derived` of each so far (None before the first step) and the
config, and returns each take's extended ``Derived`` with its statistics. One code path serves
one take and many: a step without a batched form maps its single-take function
(:meth:`Step.each`); the IK step solves a whole batch at once with the same results as take
by take. A later stage is one function and one entry in :data:`STEPS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from demoreel.pipeline.clean.frames import TakeError
from demoreel.pipeline.clean.stage import CleanTakeStats, clean_take
from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.dmp.stage import run_dmp
from demoreel.pipeline.ik.stage import run_ik
from demoreel.schemas.errors import InputError
from demoreel.schemas.take import Take

# A step's batched form: (takes, derived so far per take, config) -> (derived, stats) per take.
StepRun = Callable[[list[Take], list[Derived | None], PipelineConfig], list[tuple[Derived, Any]]]


@dataclass(frozen=True)
class Step:
    """One stage of the runner; skipped when ``enabled(config)`` is false."""

    name: str
    run: StepRun
    enabled: Callable[[PipelineConfig], bool] = lambda config: True

    @classmethod
    def each(
        cls,
        name: str,
        run_one: Callable[[Take, Derived | None, PipelineConfig], tuple[Derived, Any]],
        enabled: Callable[[PipelineConfig], bool] = lambda config: True,
    ) -> Step:
        """A step from its single-take form ``run_one(take, derived_so_far, config)``; a stage's
        ``TakeError`` becomes an ``InputError`` naming the take."""

        def run(takes: list[Take], deriveds: list[Derived | None], config: PipelineConfig) -> list[tuple[Derived, Any]]:
            out = []
            for take, derived in zip(takes, deriveds, strict=True):
                try:
                    out.append(run_one(take, derived, config))
                except TakeError as err:
                    raise InputError(take.path, err.where, err.what) from None
            return out

        return cls(name, run, enabled)


def _clean_one(take: Take, _: Derived | None, config: PipelineConfig) -> tuple[Derived, CleanTakeStats]:
    out, stats = clean_take(take.skeleton, take.joint_names, config.clean)
    return Derived(windows=out.windows, pose=out.pose, histograms=out.histograms), stats


def _made(deriveds: list[Derived | None]) -> list[Derived]:
    """``deriveds`` once made: every step after the first extends what the first made."""
    made = [d for d in deriveds if d is not None]
    assert len(made) == len(deriveds), "the first step makes the derived data"
    return made


def _ik_batch(takes: list[Take], deriveds: list[Derived | None], config: PipelineConfig) -> list[tuple[Derived, Any]]:
    return run_ik(_made(deriveds), config.ik)


def _dmp_batch(takes: list[Take], deriveds: list[Derived | None], config: PipelineConfig) -> list[tuple[Derived, Any]]:
    return run_dmp([t.meta.label for t in takes], _made(deriveds), config)


STEPS: list[Step] = [
    Step.each("clean", _clean_one),
    Step("ik", _ik_batch, lambda config: config.ik.enabled),
    Step("dmp", _dmp_batch, lambda config: config.ik.enabled and config.dmp.enabled),
]


def run_steps(
    takes: list[Take], config: PipelineConfig, steps: list[Step] | None = None
) -> list[tuple[Derived, dict[str, Any]]]:
    """Every enabled step on loaded takes (no I/O): each take's ``Derived`` and its statistics
    by step name."""
    deriveds: list[Derived | None] = [None] * len(takes)
    stats: list[dict[str, Any]] = [{} for _ in takes]
    for step in STEPS if steps is None else steps:
        if not step.enabled(config):
            continue
        for i, (derived, st) in enumerate(step.run(takes, deriveds, config)):
            deriveds[i] = derived
            stats[i][step.name] = st
    return list(zip(_made(deriveds), stats, strict=True))
