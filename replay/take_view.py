"""One take and its derived file as arrays on one time axis: what every replay reads.

:func:`load_view` is what the Rerun recording, the reports and ``demoreel inspect`` read: the take,
its derived file (``NAME.derived.mcap`` beside it, when there), and the cleaning stage's own
functions re-run on the raw frames, so each record's cosine-filter verdict is known. This
module imports neither torch nor rerun: ``inspect`` stays a fast terminal command.

Times: ``time`` is seconds since the take's first frame (device time); every derived stamp is
in the take's time base, so ``(stamp_ns - t0_ns) / 1e9`` puts it on the same axis.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demoreel.pipeline.clean import frames
from demoreel.pipeline.clean import windows as clean
from demoreel.pipeline.config import CleanConfig, PipelineConfig, config_from_dict, config_of_provenance
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.checks import check_derived_of
from demoreel.pipeline.derived.file import derived_path_for, read_derived
from demoreel.pipeline.derived.provenance import provenance_config
from demoreel.pipeline.robot import baxter
from demoreel.schemas.arrays import PoseSeries, first_body
from demoreel.schemas.errors import InputError, untrusted_json
from demoreel.schemas.layouts import REQUIRED_JOINTS
from demoreel.schemas.take import Take, read_take


@dataclass(frozen=True)
class TakeView:
    """A take with everything derived from it, as arrays.

    Attributes
    ----------
    take : the take
    derived : its derived file, or None
    clean : the cleaning config the derived file was made with (defaults without one)
    skeleton_robot_m : (N, J, 3) float64, every joint in the robot frame (origin SpineBase,
        eq. 3.6), before the per-demonstration offsets
    cosine : (N,) float64, cos(WT, WH) of each record, NaN where undefined
    verdict : (N,) uint8, why each record was discarded or kept: the cleaning stage's codes
        ``KEPT``, ``COSINE``, ``UNDEFINED``, ``TRACKING_STATE`` or ``OTHER_BODY`` (a frame of
        another body than the take's, :mod:`demoreel.pipeline.clean.windows`)
    window : (N,) int64, each record's window index
    plan_paths : NAME -> the plan's endpoint path (frame ``base``), when the file has one
    """

    take: Take
    derived: Derived | None
    clean: CleanConfig
    skeleton_robot_m: np.ndarray
    cosine: np.ndarray
    verdict: np.ndarray
    window: np.ndarray
    plan_paths: dict[str, PoseSeries] = field(default_factory=dict)

    @property
    def t0_ns(self) -> int:
        return int(self.take.skeleton.stamp_ns[0])

    @property
    def time_s(self) -> np.ndarray:
        """(N,) seconds since the first frame."""
        return self.take.time_s

    def seconds(self, stamp_ns: np.ndarray | int) -> np.ndarray:
        """Seconds since the take's first frame of stamps in its time base."""
        return (np.asarray(stamp_ns, np.int64) - self.t0_ns) / 1e9

    @property
    def name(self) -> str:
        return self.take.path.name.removesuffix(".mcap")


def derived_config(derived: Derived | None) -> PipelineConfig:
    """The config a derived file was made with (its provenance), defaults without one; a
    config from another code version keeps the cleaning keys this version knows."""
    if derived is None or "config" not in derived.provenance:
        return PipelineConfig()
    config = _config_of_json(derived.provenance["config"])
    if config is None:
        provenance_config(derived)  # raises the InputError that names the file
    assert config is not None  # provenance_config refuses exactly the text _config_of_json does
    return config


@functools.lru_cache(maxsize=64)
def _config_of_json(text: str) -> PipelineConfig | None:
    """The config of a provenance's JSON text; None when it is not a JSON object."""
    # an archive's takes share a handful of configs: parse each once (the config is frozen)
    try:
        data = untrusted_json(text)
    except ValueError:
        return None
    if not isinstance(data, dict):
        return None
    try:
        return config_of_provenance(data, "provenance")
    except (ValueError, InputError):
        # a config from another code version: keep the cleaning keys this version knows
        known = {f.name for f in dataclasses.fields(CleanConfig)}
        clean = data.get("clean")
        clean = {k: v for k, v in clean.items() if k in known} if isinstance(clean, dict) else {}
        try:
            return config_from_dict({"clean": clean}, "provenance")
        except (ValueError, InputError):
            return PipelineConfig()


def arm_order(names: Sequence[str], q: np.ndarray, path: str | Path | None, topic: str) -> np.ndarray:
    """Columns of ``q`` (M, J) in ``baxter.RIGHT_ARM_JOINTS`` order; ``InputError`` naming
    ``path`` and ``topic`` if one is missing."""
    missing = [n for n in baxter.RIGHT_ARM_JOINTS if n not in names]
    if missing:
        raise InputError(path or "", topic, f"lacks the joint(s) {', '.join(missing)}")
    return q[:, [list(names).index(n) for n in baxter.RIGHT_ARM_JOINTS]]


def load_view(take_path: str | Path, derived_path: str | Path | None = None, *, find_derived: bool = True) -> TakeView:
    """Load a take and its derived file.

    Parameters
    ----------
    take_path : ``NAME.mcap``
    derived_path : the derived file; None looks for ``NAME.derived.mcap`` beside the take
        (when ``find_derived``)
    """
    take = read_take(take_path)
    missing = [j for j in REQUIRED_JOINTS if j not in take.joint_names]
    if missing:
        raise InputError(take.path, "metadata", f"layout lacks the joint(s) {', '.join(missing)}")
    if derived_path is None and find_derived:
        beside = derived_path_for(take.path)
        derived_path = beside if beside.exists() else None
    derived = read_derived(derived_path) if derived_path is not None else None
    if derived is not None:
        check_derived_of(derived, take)
    cfg = derived_config(derived).clean
    sk = take.skeleton
    sb = take.joint_index("SpineBase")
    origin = frames.origin_of(sk.positions[:, sb], cfg.origin)
    robot = frames.camera_to_robot(sk.positions, origin[:, None, :])
    arm, _ = frames.arm_in_robot_frame(sk, take.joint_names, cfg.origin)
    verdict, cosine = clean.record_verdicts(arm, cfg)  # the cleaning stage's own rules
    verdict[~first_body(sk.body_id)] = clean.OTHER_BODY  # the cleaning drops them first
    window = clean.window_index(sk.stamp_ns, cfg.window_s)
    return TakeView(
        take=take,
        derived=derived,
        clean=cfg,
        skeleton_robot_m=robot,
        cosine=cosine,
        verdict=verdict,
        window=window,
        plan_paths=dict(derived.dmp_plan_paths or {}) if derived is not None else {},
    )


def frame_index(view: TakeView, at_s: float) -> int:
    """The frame shown at ``at_s`` seconds: the last one at or before it (the first before
    the take starts)."""
    return max(int(np.searchsorted(view.time_s, at_s + 1e-9, side="right")) - 1, 0)
