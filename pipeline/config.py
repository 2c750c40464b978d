"""Stage configs: one dataclass per stage, all loaded from one TOML file.

A TOML file has one table per stage (``[clean]``, ``[ik]``, ...). Unknown keys and wrong types
are ``InputError``s that name the key; missing keys take the documented defaults
(docs/configuration.md). ``preset = "pick-place"`` at the top level starts from a named preset.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, cast

from demoreel.schemas.errors import InputError, read_text_input

PRESET_DIR = Path(__file__).parent / "presets"


@dataclass(frozen=True)
class Range:
    """The closed interval a numeric key must lie in (after a finiteness check), written in its
    annotation: ``window_s: Annotated[float, Range(0.05, 60.0)]``. The bounds also bound the
    work a value asks for (a window of 1e-9 s, a sigma of 1e9 windows, 1e8 histogram bins)."""

    lo: float
    hi: float

    def __str__(self) -> str:
        return f"[{_number(self.lo)}, {_number(self.hi)}]"


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


# Per-axis offset, metres: a demonstrator's wrist moved into a robot's workspace.
_Offset = Annotated[float, Range(-5.0, 5.0)]
# A joint angle seed, rad: Baxter's joints span less than +-3.06 rad.
_Angle = Annotated[float, Range(-3.2, 3.2)]
_Degrees = Annotated[float, Range(-360.0, 360.0)]


@dataclass(frozen=True)
class CleanConfig:
    """Stages 1-6: robot frame, windows, cosine and median filters, orientation, smoothing."""

    window_s: Annotated[float, Range(0.05, 60.0)] = 0.5
    cosine_max: Annotated[float, Range(-1.0, 1.0)] = 0.95
    origin: Literal["frame", "median"] = "frame"
    offsets: tuple[_Offset, _Offset, _Offset] = (0.0, 0.0, 0.0)
    gaussian_sigma: Annotated[float, Range(0.0, 100.0)] = 1.0
    # Beyond the thesis (docs/method.md, step 6b): the thesis's orientation is
    # orientation_source = "medians", orientation_sigma = 0, orientation_outlier_deg = 0.
    orientation_source: Literal["medians", "points", "rotations"] = "points"
    orientation_sigma: Annotated[float, Range(0.0, 20.0)] = 4.0
    orientation_adaptive: bool = True
    orientation_outlier_deg: Annotated[float, Range(0.0, 180.0)] = 45.0
    reject_not_tracked: bool = False
    reject_inferred: bool = False
    histogram_bins: Annotated[int, Range(1, 1000)] = 20

    def thesis_orientation(self) -> CleanConfig:
        """This config with the thesis's orientation (docs/method.md, step 5): R of the window's
        medians, no outliers, no SO(3) filter; the position keys as they are."""
        return dataclasses.replace(
            self, orientation_source="medians", orientation_sigma=0.0, orientation_outlier_deg=0.0
        )


@dataclass(frozen=True)
class IkConfig:
    """Stage 7: Baxter right-arm inverse kinematics."""

    enabled: bool = True
    tip: Literal["right_gripper", "right_hand_link", "right_wrist"] = "right_gripper"
    mode: Literal["tracks", "sequential"] = "tracks"
    tracks: Annotated[int, Range(8, 16)] = 12
    first_seed: tuple[_Angle, _Angle, _Angle, _Angle, _Angle, _Angle, _Angle] = (0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0)
    position_tolerance_m: Annotated[float, Range(1e-6, 0.1)] = 0.001
    orientation_tolerance_deg: Annotated[float, Range(1e-4, 45.0)] = 1.0
    limit_margin_rad: Annotated[float, Range(0.0, 1.0)] = 0.05
    max_iterations: Annotated[int, Range(1, 10_000)] = 100
    # Iterations of a seeded track step; a track that has not converged by then is re-seeded.
    track_iterations: Annotated[int, Range(1, 1000)] = 10
    # Random seeds (plus first_seed) for the first solvable pose; the tracks start from them.
    first_pose_seeds: Annotated[int, Range(1, 4096)] = 64
    retries: Annotated[int, Range(0, 100)] = 10
    reseed_noise_rad: Annotated[float, Range(0.0, 3.2)] = 0.3
    # A best forward path that moves a joint more than this between poses gets backward tracks.
    repair_jump_rad: Annotated[float, Range(0.0, 10.0)] = 0.5
    # Fixed rotation (fixed-axis roll, pitch, yaw in degrees) from the hand frame R = [n o a]
    # of /clean/pose to the tip link's frame: tip target = hand rotation * this rotation.
    tool_rotation_rpy_deg: tuple[_Degrees, _Degrees, _Degrees] = (0.0, 0.0, 0.0)
    seed: Annotated[int, Range(0, 2**32 - 1)] = 0


# A plan's name becomes a channel, /dmp/plan/NAME: letters, digits, "_", "-" and ".".
PLAN_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")
REPRODUCE = "reproduce"
PLAN_MODES = ("joint", "cartesian")


@dataclass(frozen=True)
class PlanQuery:
    """One plan: the demonstration's first and last ``/clean/pose`` moved and turned.

    Offsets are metres in the robot frame ``base`` (+x forward, +y the robot's left, +z up);
    the goal is turned by ``goal_rotate_deg`` about axis ``goal_rotate_axis`` of the hand
    frame R = [n o a] (right-handed, positive anticlockwise looking down the axis).
    """

    name: str
    start_offset_m: tuple[_Offset, _Offset, _Offset] = (0.0, 0.0, 0.0)
    goal_offset_m: tuple[_Offset, _Offset, _Offset] = (0.0, 0.0, 0.0)
    goal_rotate_axis: Literal["n", "o", "a"] = "a"
    goal_rotate_deg: _Degrees = 0.0
    mode: Literal["joint", "cartesian"] = "joint"

    def check(self, where: str) -> None:
        if not self.name or not set(self.name) <= PLAN_NAME_CHARS or self.name.startswith("."):
            raise InputError(where, "name", f"must be letters, digits, '_', '-' or '.', not {self.name!r}")


@dataclass(frozen=True)
class DmpConfig:
    """Stages 8-9: a DMP per joint learned from the IK joints, and the plans made from it."""

    enabled: bool = True
    # 0: chosen from the data (cross-validation); the presets set the thesis's 7 and 13.
    basis_functions: Annotated[int, Range(0, 100)] = 0
    k_gain: Annotated[float, Range(1.0, 10000.0)] = 100.0
    # "critical": D = 2 sqrt(K); the thesis's literal table value is d_gain = 10.
    d_gain: Annotated[float, Range(0.0, 1000.0)] | Literal["critical"] = "critical"
    # The phase at t = tau, s(tau) = exp(-alpha): the phase constant alpha = -ln(this).
    phase_at_tau: Annotated[float, Range(1e-6, 0.5)] = 0.01
    # Each basis function falls to this value halfway to its neighbour's centre.
    basis_overlap: Annotated[float, Range(0.01, 0.99)] = 0.5
    # The reproduction ends on the goal at rest (x'(tau) = 0 as well as x(tau) = g): a plan
    # that ends moving stops the arm abruptly.
    end_at_rest: bool = True
    # Sample time of plans, seconds (rounded so tau is a whole number of them).
    dt_s: Annotated[float, Range(0.001, 0.5)] = 0.01
    # cartesian mode: the planned endpoint poses are solved every this many seconds and the
    # joints splined between them.
    ik_step_s: Annotated[float, Range(0.01, 2.0)] = 0.1
    plan: tuple[PlanQuery, ...] = ()

    def check(self, where: str) -> None:
        names = [q.name for q in self.plan]
        for i, name in enumerate(names):
            if name == REPRODUCE:
                raise InputError(where, f"plan[{i}].name", f"{REPRODUCE!r} is always planned; choose another name")
            if name in names[:i]:
                raise InputError(where, f"plan[{i}].name", f"plan {name!r} is listed twice")


_Fraction = Annotated[float, Range(0.0, 1.0)]


@dataclass(frozen=True)
class ReportConfig:
    """``demoreel report``: thresholds that flag a take or a window, and how much of each
    series a figure shows. Not a stage: it only reads files, so its keys stay out of the
    provenance and changing one never makes a derived file out of date."""

    # A take is flagged when one of its numbers is past one of these.
    max_discarded_fraction: _Fraction = 0.3  # mean discarded fraction over windows with records
    max_windows_without_pose_fraction: _Fraction = 0.2
    min_tracked_fraction: _Fraction = 0.7  # hand and thumb Tracked, fraction of frames
    # Frames of other bodies than the take's (the first frame's): a take follows one person.
    max_other_body_frames: Annotated[int, Range(0, 1_000_000)] = 0
    max_gap_s: Annotated[float, Range(0.0, 3600.0)] = 0.5  # longest time between frames
    max_wrist_std_m: Annotated[float, Range(0.0, 1.0)] = 0.025  # 95th percentile over windows, any axis
    max_ik_failed_fraction: _Fraction = 0.0
    max_joint_step_rad: Annotated[float, Range(0.0, 10.0)] = 1.0  # IK: a branch jump, not motion
    max_position_rmse_cm: Annotated[float, Range(0.0, 1000.0)] = 2.0  # against ground truth
    max_orientation_rmse_deg: Annotated[float, Range(0.0, 180.0)] = 25.0
    # The cleaned orientation turns more between two poses than the truth did (issue 10's goal: 30).
    max_orientation_step_excess_deg: Annotated[float, Range(0.0, 360.0)] = 30.0
    # 95th percentile over windows of the kept records' angular spread: presets 47-63 deg on
    # synthetic takes, Inferred thumbs let through 57-98 deg.
    max_orientation_spread_deg: Annotated[float, Range(0.0, 180.0)] = 75.0
    max_orientation_outlier_fraction: _Fraction = 0.05  # of the windows with a pose
    max_velocity_violations: Annotated[int, Range(0, 1_000_000)] = 0  # IK steps over a URDF velocity limit
    # DMP: the thesis's reproduction error was 0.08 / 0.075 rad^2; the goal 0.008.
    max_reproduction_mse_rad2: Annotated[float, Range(0.0, 100.0)] = 0.008
    max_plans_not_ok: Annotated[int, Range(0, 10_000)] = 0  # plans ik-failed or limits-violated
    # A window is listed among the worst when one of its numbers is past one of these.
    window_max_discarded_fraction: _Fraction = 0.5
    window_max_range_m: Annotated[float, Range(0.0, 1.0)] = 0.06  # wrist max - min, any axis
    window_max_std_m: Annotated[float, Range(0.0, 1.0)] = 0.03  # wrist std, any axis
    window_max_orientation_spread_deg: Annotated[float, Range(0.0, 180.0)] = 90.0
    worst_windows: Annotated[int, Range(0, 1000)] = 10  # runs of bad windows listed per take
    # `demoreel experiments` costs 1-6 s of CPU a take (planning every query, one IK solve): it
    # runs for the takes of a report of at most this many takes (0: never); the others show the
    # plans their derived file records.
    experiments_max_takes: Annotated[int, Range(0, 1_000_000)] = 1
    # Points per series a figure shows (min and max per bin beyond): one take, and each take of
    # a report of several.
    max_points: Annotated[int, Range(100, 100_000)] = 2000
    archive_max_points: Annotated[int, Range(50, 100_000)] = 300


@dataclass(frozen=True)
class TaskConfig:
    """``demoreel learn``: a probabilistic primitive over many takes of one task. Not a stage
    of a take: its keys stay out of a derived file's provenance (a task file records them)."""

    # 0: chosen from the data (cross-validation, as the DMP stage does).
    basis_functions: Annotated[int, Range(0, 60)] = 0
    # Neighbouring basis functions overlap by this much (movement_primitives' ProMP: 0.7).
    basis_overlap: Annotated[float, Range(0.01, 0.99)] = 0.7
    # "time": each take's time over its duration; "dtw": then warped onto the takes' mean.
    alignment: Literal["time", "dtw"] = "time"
    # Ridge lambda of each take's weights' least-squares fit.
    ridge: Annotated[float, Range(0.0, 1000.0)] = 1e-6
    # Added to the weights' covariance diagonal, as a fraction of its mean diagonal.
    covariance_ridge: Annotated[float, Range(0.0, 10.0)] = 0.01
    # Standard deviation of the joints a plan is conditioned on (its start, goal, via-points), rad.
    condition_std_rad: Annotated[float, Range(1e-6, 1.0)] = 1e-3
    # A take is an outlier when its leave-one-out score is below minus this (robust z).
    outlier_z: Annotated[float, Range(0.5, 100.0)] = 6.0
    # Learn the model without the outliers (they stay listed in the task file).
    exclude_outliers: bool = True
    # A take whose IK solved fewer of its poses than this fraction is one whose IK failed.
    min_solved_fraction: _Fraction = 0.9
    # A plan's band: the conditioned mean -/+ this many standard deviations.
    band_sigmas: Annotated[float, Range(0.5, 5.0)] = 2.0


# Sections that are not stages: left out of the provenance (and its sha256).
NOT_STAGES = ("report", "task")

# Keys an earlier version had, and why they went: a TOML that sets one is told so; the config
# recorded in an older derived file's provenance is read without them.
RETIRED_KEYS = {
    ("ik", "torch_threads"): "the IK no longer uses torch: it solves in numpy, on one thread",
}


@dataclass(frozen=True)
class PipelineConfig:
    """Every stage's config, and the report's; the ``provenance`` of a derived file records
    every stage's section (:meth:`to_json`)."""

    clean: CleanConfig = field(default_factory=CleanConfig)
    ik: IkConfig = field(default_factory=IkConfig)
    dmp: DmpConfig = field(default_factory=DmpConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    task: TaskConfig = field(default_factory=TaskConfig)

    def to_json(self) -> str:
        """Canonical JSON (sorted keys) of the stages' sections: the text whose sha256
        identifies the config that made a derived file."""
        stages = {k: v for k, v in dataclasses.asdict(self).items() if k not in NOT_STAGES}
        return json.dumps(stages, sort_keys=True, separators=(",", ":"))

    def sha256(self) -> str:
        """The sha256 of :meth:`to_json`, computed once per config (it is frozen, and an
        archive's rerun asks for it twice a take: 0.4 s of 200 takes' JSON)."""
        digest = self.__dict__.get("_sha256")
        if digest is None:
            digest = hashlib.sha256(self.to_json().encode()).hexdigest()
            object.__setattr__(self, "_sha256", digest)  # not a field: equality, replace() and asdict() ignore it
        return digest


def _coerce(value: Any, tp: Any, where: str, key: str) -> Any:
    """Check ``value`` against the annotation ``tp``; return it converted (lists -> tuples)."""
    origin = typing.get_origin(tp)
    if origin is Annotated:
        base, *extras = typing.get_args(tp)
        value = _coerce(value, base, where, key)
        for bound in extras:
            if isinstance(bound, Range) and not bound.lo <= value <= bound.hi:
                raise InputError(where, key, f"must be in {bound}, not {value!r}")
        return value
    if origin is Literal:
        if value not in typing.get_args(tp):
            choices = ", ".join(repr(a) for a in typing.get_args(tp))
            raise InputError(where, key, f"must be one of {choices}, not {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            what = "an array" if len(args) == 2 and args[1] is Ellipsis else f"an array of {len(args)} numbers"
            raise InputError(where, key, f"must be {what}, not {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:  # an array of any length (of numbers or tables)
            return tuple(_coerce(v, args[0], where, f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise InputError(where, key, f"must have {len(args)} elements, not {len(value)}")
        return tuple(_coerce(v, a, where, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin in (types.UnionType, typing.Union):
        errors = []
        for arg in typing.get_args(tp):
            try:
                return _coerce(value, arg, where, key)
            except InputError as err:
                errors.append(err)
        # A number out of its range says so rather than "wrong type".
        ranged = [e for e in errors if e.what.startswith("must be in")]
        if ranged:
            raise ranged[0]
        whats = [e.what.removesuffix(f", not {value!r}") for e in errors]
        raise InputError(where, key, " or ".join(whats).replace(" or must be ", " or ") + f", not {value!r}")
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(where, key, f"must be a number, not {value!r}")
        if not math.isfinite(value) or abs(value) > 1e300:
            raise InputError(where, key, f"must be a finite number, not {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(where, key, f"must be an integer, not {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(where, key, f"must be true or false, not {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise InputError(where, key, f"must be a string, not {value!r}")
        return value
    if tp is type(None):
        if value is not None:
            raise InputError(where, key, "must be empty")
        return None
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return section_from_dict(tp, value, where, key)
    raise TypeError(f"unsupported config annotation {tp!r}")


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """``cls``'s resolved annotations, extras kept, made once per class: ``get_type_hints``
    evaluates every annotation's text each call, and an archive's rerun builds a config per
    take (0.5 s of 200 takes' checks went there). Read only, never changed."""
    return typing.get_type_hints(cls, include_extras=True)


def section_from_dict(cls: type, data: Any, where: str, prefix: str) -> Any:
    """Build config dataclass ``cls`` from a TOML table, naming any bad key ``prefix.key``."""
    if not isinstance(data, dict):
        raise InputError(where, prefix, "must be a table")
    hints = _type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if (prefix, key) in RETIRED_KEYS:
            raise InputError(where, f"{prefix}.{key}", f"no longer a key ({RETIRED_KEYS[prefix, key]}); remove it")
        if key not in names:
            raise InputError(
                where, f"{prefix}.{key}" if prefix else key, f"unknown key (known: {', '.join(sorted(names))})"
            )
    for f in dataclasses.fields(cls):
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.name not in data:
            raise InputError(where, f"{prefix}.{f.name}" if prefix else f.name, "is required")
    kw = {k: _coerce(v, hints[k], where, f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    obj = cls(**kw)
    if hasattr(obj, "check"):
        try:
            obj.check(where)
        except InputError as err:  # checks name the bare key; say which section it is in
            if not prefix or err.where.startswith(prefix + "."):
                raise
            raise InputError(err.path, f"{prefix}.{err.where}", err.what) from None
    return obj


# Where a plan's table sits in a config: the one array of tables that merges by name.
_PLANS = ("dmp", "plan")


def _plan_name(table: Any) -> Any:
    return table.get("name") if isinstance(table, dict) else None


def _merge(base: dict, over: dict, at: tuple[str, ...] = ()) -> dict:
    """``over`` on top of ``base``: tables merge key by key; ``[[dmp.plan]]`` tables add to
    ``base``'s plans (one of the same name replaces it, in its place); any other value, an
    array included, replaces ``base``'s."""
    out = dict(base)
    for k, v in over.items():
        old = out.get(k)
        if at + (k,) == _PLANS and isinstance(v, list) and isinstance(old, list):
            names, plans = [_plan_name(t) for t in old], list(old)
            for table in v:  # a name repeated within ``over`` stays repeated: the check names it
                name = _plan_name(table)
                if name is not None and name in names:
                    plans[names.index(name)] = table
                else:
                    plans.append(table)
            out[k] = plans
        elif isinstance(v, dict) and isinstance(old, dict):
            out[k] = _merge(old, v, at + (k,))
        else:
            out[k] = v
    return out


def _keys(table: dict, prefix: str = "") -> list[str]:
    """The keys a TOML table sets, as ``section.key``; a plan as ``dmp.plan.NAME``."""
    out = []
    for k, v in table.items():
        key = prefix + k
        if isinstance(v, dict):
            out += _keys(v, key + ".")
        elif key == ".".join(_PLANS) and isinstance(v, list):
            out += [f"{key}.{_plan_name(p)}" for p in v]
        else:
            out.append(key)
    return out


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def preset_descriptions() -> dict[str, str]:
    """Each preset's one-line description: the first comment line of its file."""
    out = {}
    for name in preset_names():
        lines = (PRESET_DIR / f"{name}.toml").read_text(encoding="utf-8").splitlines()
        out[name] = next((ln.lstrip("#").strip() for ln in lines if ln.startswith("#")), "")
    return out


def _read_toml(path: Path) -> dict:
    """The parsed TOML file: UTF-8 text (a byte-order mark allowed), a file, not a folder."""
    try:
        return tomllib.loads(read_text_input(path, empty_ok=True))
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, "", f"invalid TOML: {err}") from None
    except RecursionError:  # arrays or tables nested past the parser's recursion limit
        raise InputError(path, "", "invalid TOML: nested too deeply") from None


def _preset(name: Any, where: str) -> dict:
    if name not in preset_names():
        raise InputError(where, "preset", f"unknown preset {name!r} (known: {', '.join(preset_names())})")
    return _read_toml(PRESET_DIR / f"{name}.toml")


def config_from_dict(data: dict, where: str = "<config>") -> PipelineConfig:
    """A :class:`PipelineConfig` from parsed TOML, honouring a top-level ``preset`` key."""
    data = dict(data)
    preset = data.pop("preset", None)
    if preset is not None:
        data = _merge(_preset(preset, where), data)
    return section_from_dict(PipelineConfig, data, where, "")


def config_of_provenance(data: dict, where: str) -> PipelineConfig:
    """The config a derived file's provenance records (parsed JSON), read like a TOML but
    without the :data:`RETIRED_KEYS` an earlier version wrote there."""
    data = {
        section: {k: v for k, v in table.items() if (section, k) not in RETIRED_KEYS}
        if isinstance(table, dict)
        else table
        for section, table in data.items()
    }
    return config_from_dict(data, where)


def load_config(path: str | Path | None = None, preset: str | None = None) -> PipelineConfig:
    """Load the TOML at ``path`` (defaults if None), optionally on top of a named preset."""
    return ConfigRequest.of(path, preset).base_config()


# ----------------------------------------------------------------- the config a take gets

DEFAULT = "default"
SET = "--set"
# What a take's config came from (ResolvedConfig.kind), in the order they are tried.
COMMAND_LINE, RECORDED, LABEL, DEFAULTS = "command line", "recorded", "label", "defaults"

Layer = tuple[str, dict]  # (where its values come from, in words; a TOML table)


def parse_override(text: str) -> dict:
    """One ``--set SECTION.KEY=VALUE`` as a TOML table, ``{"clean": {"offsets": [...]}}``.
    VALUE is a TOML value (``0.3``, ``[0.3,-0.45,0]``, ``"median"``, ``true``); a bare word
    is taken as a string. ``InputError`` (place ``--set``) when it is neither."""
    key, sep, value = text.partition("=")
    parts = key.strip().split(".")
    if not sep or len(parts) < 2 or not all(parts):
        raise InputError(SET, text, "must be SECTION.KEY=VALUE, e.g. clean.offsets=[0.35,-0.10,-0.25]")
    value = value.strip()
    try:
        parsed: Any = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.+-]*", value):
            raise InputError(
                SET, key.strip(), f'{value!r} is not a TOML value (a number, [an, array], "text", true)'
            ) from None
        parsed = value
    table: dict = {parts[-1]: parsed}
    for part in reversed(parts[:-1]):
        table = {part: table}
    return table


@dataclass(frozen=True)
class ConfigRequest:
    """What a command line asks for: a config (``--preset``, ``--config``: :attr:`layers`,
    empty when neither is given) and ``--set`` overrides, applied on top of whichever config
    a take gets (:func:`resolve_config`). :meth:`of` reads and checks it all at once, so a
    bad file or value fails before any work."""

    layers: tuple[Layer, ...] = ()
    where: str = "<defaults>"
    overrides: tuple[Layer, ...] = ()

    @classmethod
    def of(
        cls, path: str | Path | None = None, preset: str | None = None, overrides: Sequence[str] = ()
    ) -> ConfigRequest:
        """The request of ``--config PATH``, ``--preset NAME`` (a file's own ``preset`` key
        wins) and ``--set`` texts; ``InputError`` naming the file, key or override at fault."""
        where = str(path) if path else "<defaults>"
        data = {} if path is None else _read_toml(Path(path))
        name = data.pop("preset", preset)
        layers: list[Layer] = [] if name is None else [(f"preset {name}", _preset(name, where))]
        if path is not None:
            layers.append((f"file {path}", data))
        sets = tuple((SET, parse_override(text)) for text in overrides)
        request = cls(tuple(layers), where, sets)
        request.base_config()  # checked now: a bad value fails before any take is read
        if sets:
            section_from_dict(PipelineConfig, _layered(request.layers + sets)[0], SET, "")
        return request

    @property
    def given(self) -> bool:
        """Whether the command line names a config (a preset or a file)."""
        return bool(self.layers)

    def base_config(self) -> PipelineConfig:
        """The named config (the defaults when none), without the overrides."""
        return section_from_dict(PipelineConfig, _layered(self.layers)[0], self.where, "")


def _layered(layers: Sequence[Layer]) -> tuple[dict, dict[str, str]]:
    """The layers merged in order, and for each key the layer that set it last."""
    data: dict = {}
    sources: dict[str, str] = {}
    for name, table in layers:
        data = _merge(data, table)
        sources.update(dict.fromkeys(_keys(table), name))
    return data, sources


@dataclass(frozen=True)
class ResolvedConfig:
    """The config one take gets, and where it came from.

    Attributes
    ----------
    config : the config
    kind : :data:`COMMAND_LINE`, :data:`RECORDED`, :data:`LABEL` or :data:`DEFAULTS`
    origin : where it came from, in words (one line)
    sources : each key a layer set (``clean.offsets``; a plan ``dmp.plan.NAME``) and that
        layer (``preset pour``, ``file my.toml``, ``recorded in t.derived.mcap``, ``--set``);
        a key not listed is at its default (:meth:`source`)
    """

    config: PipelineConfig
    kind: str
    origin: str
    sources: Mapping[str, str] = field(default_factory=dict)

    def source(self, key: str) -> str:
        return self.sources.get(key, DEFAULT)

    def every_source(self) -> dict[str, str]:
        """Every key of the config (a plan as ``dmp.plan.NAME``) and its source."""
        out = {}
        for section in dataclasses.fields(PipelineConfig):
            values = dataclasses.asdict(getattr(self.config, section.name))
            for key, value in values.items():
                if key == "plan":
                    out.update({f"{section.name}.plan.{p['name']}": "" for p in value})
                else:
                    out[f"{section.name}.{key}"] = ""
        return {k: self.source(k) for k in out}


def resolve_config(
    request: ConfigRequest,
    *,
    recorded: Mapping[str, Any] | None = None,
    recorded_in: str = "",
    label: str = "",
) -> ResolvedConfig:
    """Decide one take's config: what the command line gives (``request.layers``); else the
    config ``recorded`` in the derived file it would replace (``recorded_in``: that file);
    else the preset named like the take's ``label``; else the defaults. ``request``'s
    overrides apply on top of any of them. A recorded config that no longer loads (another
    version of demoreel) is passed over, and the origin says so.

    A command line's config is the same for every take: it is resolved once per ``request``
    (an archive's rerun asks for it per take, and each fresh config hashed its JSON again).
    """
    if not request.given:
        return _resolve(request, recorded, recorded_in, label)
    resolved = request.__dict__.get("_resolved")
    if resolved is None:
        resolved = _resolve(request, None, "", "")
        object.__setattr__(request, "_resolved", resolved)  # not a field: equality and replace() ignore it
    return cast(ResolvedConfig, resolved)


def _resolve(
    request: ConfigRequest, recorded: Mapping[str, Any] | None, recorded_in: str, label: str
) -> ResolvedConfig:
    """:func:`resolve_config` without the cache."""
    note = ""
    layers: tuple[Layer, ...]
    if request.given:
        kind, layers, where = COMMAND_LINE, request.layers, request.where
        origin = "the command line (" + ", ".join(name for name, _ in request.layers) + ")"
    else:
        kind, layers, where, origin = DEFAULTS, (), "<defaults>", "the defaults"
        if recorded is not None:
            try:
                section_from_dict(PipelineConfig, dict(recorded), f"{recorded_in}:provenance", "")
                kind, layers, where = (
                    RECORDED,
                    ((f"recorded in {recorded_in}", dict(recorded)),),
                    f"{recorded_in}:provenance",
                )
                origin = f"recorded in {recorded_in}"
            except InputError as err:
                note = f" (the config recorded in {recorded_in} does not load: {err.what})"
        if kind == DEFAULTS and label in preset_names():
            kind, layers, where = LABEL, ((f"preset {label}", _preset(label, "<defaults>")),), f"preset {label}"
            origin = f"preset {label} (the take's label)"
    if request.overrides:
        layers += request.overrides
        where = SET
        origin += ", with --set " + ", ".join(k for _, t in request.overrides for k in _keys(t))
    data, sources = _layered(layers)
    return ResolvedConfig(section_from_dict(PipelineConfig, data, where, ""), kind, origin + note, sources)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)  # the shortest text that reads back as the same number; never inf or nan
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: the same escapes
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def config_toml(resolved: ResolvedConfig, title: str = "") -> str:
    """The config as TOML that ``--config`` reads back to the same config, every key written,
    each with its source as a trailing comment (``# default``, ``# preset pour``, ...)."""
    lines = [f"# {title or 'the config'}: {resolved.origin}", "# each value's source follows it", ""]

    def table(header: str, values: dict, prefix: str, source: str | None = None) -> None:
        rows = [(f"{k} = {_toml_value(v)}", source or resolved.source(prefix + k)) for k, v in values.items()]
        width = max([len(r) for r, _ in rows] + [len(header)])
        lines.append(header if source is None else f"{header:{width}}  # {source}")
        lines.extend(f"{r:{width}}  # {src}" for r, src in rows)
        lines.append("")

    for section in dataclasses.fields(PipelineConfig):
        values = dataclasses.asdict(getattr(resolved.config, section.name))
        plans = values.pop("plan", None)
        table(f"[{section.name}]", values, f"{section.name}.")
        for plan in plans or ():
            table(f"[[{section.name}.plan]]", plan, "", resolved.source(f"{section.name}.plan.{plan['name']}"))
        if plans == []:
            lines[-1:] = ["# no [[dmp.plan]] tables: `process` plans only reproduce", ""]
    return "\n".join(lines)


def range_of(cls: type, key: str) -> Range:
    """The :class:`Range` of numeric key ``key`` of config dataclass ``cls``: what a value read
    from a file (a derived file's DMP model) is bounded by, written once, in the annotation."""
    tp = _type_hints(cls)[key]
    if typing.get_origin(tp) in (types.UnionType, typing.Union):  # e.g. a number or "critical"
        tp = next(a for a in typing.get_args(tp) if typing.get_origin(a) is Annotated)
    return next(b for b in typing.get_args(tp)[1:] if isinstance(b, Range))


def key_ranges(cls: type) -> dict[str, str]:
    """Each numeric key of config dataclass ``cls`` and its documented range, e.g.
    ``{"window_s": "[0.05, 60]", "offsets": "[-5, 5] each"}`` (the tables of docs/configuration.md list them)."""
    out = {}
    for name, tp in _type_hints(cls).items():
        if typing.get_origin(tp) in (types.UnionType, typing.Union):  # e.g. a number or "critical"
            tp = next((a for a in typing.get_args(tp) if typing.get_origin(a) is Annotated), tp)
        each = typing.get_origin(tp) is tuple
        inner = typing.get_args(tp)[0] if each else tp
        bounds = (
            [b for b in typing.get_args(inner)[1:] if isinstance(b, Range)]
            if typing.get_origin(inner) is Annotated
            else []
        )
        if bounds:
            out[name] = f"{bounds[0]}" + (" each" if each else "")
    return out
