"""Synthetic demonstrator: Kinect v2 takes of the thesis's two demonstrations, with ground truth.

A scripted person stands 2-2.5 m in front of the camera, facing it, and moves the right wrist
along a smooth path. Everything else follows from that path: the right shoulder protracts and
rises a little towards the wrist, the elbow comes from two-link inverse kinematics (upper arm
0.28 m, forearm 0.25 m, elbow swung down and out), hand = wrist + 0.085 m along the approach
direction ``a``, hand tip 0.05 m further, thumb = wrist + 0.065 m along a direction at a seeded
angle to ``a`` (cos 0.55-0.70, so R = [n o a] of docs/method.md step 5 is well defined), the torso
sways a centimetre or so (SpineBase moves), the left arm hangs with a slight swing, feet stay put.

Motion script, robot-frame axes relative to SpineBase (x forward towards the camera, y left,
z up; metres, degrees, seconds at the default duration). Each channel has its own knots and
moves between consecutive knots on a minimum-jerk profile (zero velocity at every knot), so the
lateral sweep of pick-and-place never stops at the top of its V.

``pick-place`` (10 s; docs/method.md, "The thesis's experiments", demonstration 1): hand low, an inverted V up-left
then down-left, orientation nearly constant.

====  ==================================  =====================================
axis  knots (t: value)                    meaning
====  ==================================  =====================================
x     0:0.34 1.5:0.34 4.5:0.42 7.5:0.34   slight reach out at the top
y     0:-0.28 1.5:-0.28 7.5:0.00          28 cm to the left, in one sweep
z     0:0.10 1.5:0.10 4.5:0.32 7.5:0.10   22 cm up, then down: the inverted V
tilt  0:15 4.5:8 7.5:15                   approach pitched down a little
yaw   0:5 7.5:-5                          approach turns 10 deg with the sweep
roll  0:0                                 thumb up throughout
====  ==================================  =====================================

``pour`` (12 s; demonstration 2): hand high, lowered, moved left, then turned 90 degrees
about the approach axis (pronation: the thumb goes from up to pointing left).

====  ==================================  =====================================
axis  knots (t: value)                    meaning
====  ==================================  =====================================
x     0:0.40 1:0.40 4:0.38                held out in front
y     0:-0.25 4.5:-0.25 7.5:-0.02         23 cm to the left after lowering
z     0:0.45 1:0.45 4:0.18                27 cm down from shoulder height
tilt  0:5                                 kept level (the "glass" must not spill)
yaw   0:0
roll  0:0 8:0 10.5:-90                    the pour
====  ==================================  =====================================

A seed perturbs every knot (positions by ~1 cm, angles by ~2 deg, interior knot times by up
to 0.15 s), scales the whole script by 0.9-1.1 in time, and places the body; ``duration_s``
rescales the script to that length. Peak speeds are 0.1-0.2 m/s, a slow, careful human.

Noise models: ``none`` writes the exact joints. ``kinect`` adds, all vectorised:
per-axis jitter (AR(1), lag-1 correlation 0.3) of 1 cm at the wrist, 1.7 cm at the hand and
hand tip, 2.5 cm at the thumb, 0.5-0.8 cm elsewhere; single-frame spikes of 4-10 cm on the
wrist's robot-frame x (camera z), ~0.3 a second; thumb collapses onto the wrist-hand line
(cos(WT, WH) > 0.95, Tracked) in runs of 1-12 frames; bursts of bad hand data, 0.5-8 s long
(at most a fifth of the take), ~3 a minute and at least one a take, in which HandRight,
HandTipRight and ThumbRight are Inferred (placed along the forearm, noisy) or NotTracked
(collapsed onto the wrist); stamp jitter of 1 ms (std, clipped at 3 ms); 2.5 % dropped frames
plus ~1 dropout of 6-20 frames a minute.

Ground truth, ``/ground_truth/pose`` in frame ``base``, one per written frame and stamped like
it: the wrist relative to SpineBase, and R = [n o a] of the true W, H, T, both computed from
the exact joints as stored (float32) and converted with the frame change of docs/method.md (the thesis's eq. 3.6) in float64.
The same seed gives the same bytes: no wall clock goes into a file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation

from demoreel.schemas.arrays import PoseSeries, SkeletonFrames
from demoreel.schemas.layouts import INFERRED, KINECT_V2, KINECT_V2_CAMERA_FRAME, KINECT_V2_JOINTS, NOT_TRACKED, TRACKED
from demoreel.schemas.take import TakeMeta, write_take

DEMONSTRATIONS = ("pick-place", "pour")
NOISE_MODELS = ("none", "kinect")
FRAME_RATE = 30.0
ROBOT_FRAME = "base"
GENERATOR_VERSION = 1

J = {name: i for i, name in enumerate(KINECT_V2_JOINTS)}

UPPER_ARM_M, FOREARM_M = 0.28, 0.25
HAND_M, HAND_TIP_M, THUMB_M = 0.085, 0.05, 0.065

# Channel -> ((t_s, value), ...): see the module docstring's tables.
SCRIPTS: dict[str, dict[str, tuple[tuple[float, float], ...]]] = {
    "pick-place": {
        "x": ((0, 0.34), (1.5, 0.34), (4.5, 0.42), (7.5, 0.34), (10, 0.34)),
        "y": ((0, -0.28), (1.5, -0.28), (7.5, 0.0), (10, 0.0)),
        "z": ((0, 0.10), (1.5, 0.10), (4.5, 0.32), (7.5, 0.10), (10, 0.10)),
        "tilt": ((0, 15.0), (1.5, 15.0), (4.5, 8.0), (7.5, 15.0), (10, 15.0)),
        "yaw": ((0, 5.0), (1.5, 5.0), (7.5, -5.0), (10, -5.0)),
        "roll": ((0, 0.0), (10, 0.0)),
    },
    "pour": {
        "x": ((0, 0.40), (1, 0.40), (4, 0.38), (12, 0.38)),
        "y": ((0, -0.25), (4.5, -0.25), (7.5, -0.02), (12, -0.02)),
        "z": ((0, 0.45), (1, 0.45), (4, 0.18), (12, 0.18)),
        "tilt": ((0, 5.0), (12, 5.0)),
        "yaw": ((0, 0.0), (12, 0.0)),
        "roll": ((0, 0.0), (8, 0.0), (10.5, -90.0), (12, -90.0)),
    },
}

# Neutral joints relative to SpineBase, robot axes (x forward, y left, z up), metres.
BODY_M: dict[str, tuple[float, float, float]] = {
    "SpineBase": (0.0, 0.0, 0.0), "SpineMid": (0.0, 0.0, 0.28), "SpineShoulder": (0.0, 0.0, 0.50),
    "Neck": (0.0, 0.0, 0.57), "Head": (0.02, 0.0, 0.72),
    "ShoulderLeft": (-0.02, 0.18, 0.42), "ElbowLeft": (-0.03, 0.21, 0.15),
    "WristLeft": (0.0, 0.22, -0.09), "HandLeft": (0.01, 0.22, -0.17),
    "HandTipLeft": (0.02, 0.22, -0.23), "ThumbLeft": (0.05, 0.20, -0.13),
    "ShoulderRight": (-0.02, -0.18, 0.42),
    "HipLeft": (0.0, 0.08, -0.06), "KneeLeft": (0.03, 0.10, -0.48),
    "AnkleLeft": (0.0, 0.11, -0.88), "FootLeft": (0.10, 0.12, -0.93),
    "HipRight": (0.0, -0.08, -0.06), "KneeRight": (0.03, -0.10, -0.48),
    "AnkleRight": (0.0, -0.11, -0.88), "FootRight": (0.10, -0.12, -0.93),
}  # fmt: skip
# How much of the torso sway each joint follows (feet planted, knees half).
SWAY_SHARE = {"KneeLeft": 0.5, "KneeRight": 0.5, "AnkleLeft": 0.0, "AnkleRight": 0.0,
              "FootLeft": 0.0, "FootRight": 0.0}  # fmt: skip

# Jitter std per joint (metres, each camera axis) of the kinect model; others get DEFAULT.
JITTER_M = {"WristRight": 0.010, "HandRight": 0.017, "HandTipRight": 0.017,
            "ThumbRight": 0.025, "ElbowRight": 0.008, "ShoulderRight": 0.006}  # fmt: skip
JITTER_DEFAULT_M = 0.005


@dataclass(frozen=True)
class KinectNoise:
    """The ``kinect`` noise model (module docstring); :meth:`to_json` is what a take's
    ``generator`` metadata records as ``noise_model``.

    Lengths in metres, times in seconds, rates per second (``_hz``) or per minute; ``(lo, hi)``
    pairs are uniform ranges (frames for ``_frames``).
    """

    jitter_m: dict[str, float] = field(default_factory=lambda: dict(JITTER_M))  # per joint, each camera axis
    jitter_default_m: float = JITTER_DEFAULT_M  # every other joint
    jitter_lag1: float = 0.3  # AR(1) correlation of consecutive frames' jitter
    spike_rate_hz: float = 0.3  # single-frame spikes on the wrist's robot x
    spike_m: tuple[float, float] = (0.04, 0.10)
    thumb_collapse_rate_hz: dict[str, float] = field(default_factory=lambda: {"pick-place": 0.25, "pour": 0.4})
    thumb_collapse_frames: tuple[int, int] = (1, 12)
    burst_rate_per_min: float = 3.0  # bad-hand bursts, at least one a take
    burst_s: tuple[float, float] = (0.5, 8.0)
    burst_max_fraction: float = 0.2  # of the take
    burst_not_tracked_fraction: float = 0.3  # of a burst's frames NotTracked, the rest Inferred
    stamp_jitter_s: float = 0.001  # std
    stamp_jitter_clip_s: float = 0.003
    drop_fraction: float = 0.025  # single dropped frames
    dropout_rate_per_min: float = 1.0  # runs of dropped frames
    dropout_frames: tuple[int, int] = (6, 20)
    # One more burst over [start, end) seconds of the take, however long: a take made bad on
    # purpose (its random bursts are drawn as without it, so the rest of the take is the same).
    burst_at_s: tuple[float, float] | None = None

    def to_json(self) -> dict:
        return _jsonable(dataclasses.asdict(self))


KINECT_NOISE = KinectNoise()


@dataclass(frozen=True)
class SyntheticTake:
    """A generated take, in the arrays :func:`demoreel.schemas.take.write_take` writes.

    Attributes
    ----------
    frames : N frames of 25 Kinect v2 joints, camera frame, metres (float32)
    joint_names : ``KINECT_V2_JOINTS``
    meta : the ``take`` record (recorded_at derived from the seed)
    ground_truth : (N,) wrist poses in frame ``base`` relative to SpineBase, stamped like frames
    generator : every parameter and the noise events (JSON-able)
    log_time_ns : (N,) int64 MCAP log times (host receive time: epoch of recorded_at + latency)
    """

    frames: SkeletonFrames
    joint_names: tuple[str, ...]
    meta: TakeMeta
    ground_truth: PoseSeries
    generator: dict
    log_time_ns: np.ndarray

    def write(self, path: str | Path) -> Path:
        """Write this take to ``path`` atomically (:func:`~demoreel.schemas.take.write_take`)."""
        return write_take(
            path,
            self.frames,
            self.joint_names,
            self.meta,
            log_time_ns=self.log_time_ns,
            ground_truth=self.ground_truth,
            generator=self.generator,
        )


def synthesize(
    demo: str,
    *,
    seed: int = 0,
    noise: str = "kinect",
    duration_s: float | None = None,
    noise_model: KinectNoise = KINECT_NOISE,
) -> SyntheticTake:
    """Generate one take of ``demo`` (one of ``DEMONSTRATIONS``).

    Parameters
    ----------
    demo : ``"pick-place"`` or ``"pour"``
    seed : picks the body placement, the script's perturbation and the noise; same seed, same take
    noise : ``"kinect"`` (see module docstring) or ``"none"`` (exact joints)
    duration_s : rescale the script to this length (default: the script's own, 9-13 s)
    noise_model : the ``kinect`` model's parameters (e.g. ``KinectNoise(burst_at_s=(6, 11))``)
    """
    if demo not in DEMONSTRATIONS:
        raise ValueError(f"unknown demonstration {demo!r}; choose from {', '.join(DEMONSTRATIONS)}")
    if noise not in NOISE_MODELS:
        raise ValueError(f"unknown noise model {noise!r}; choose from {', '.join(NOISE_MODELS)}")
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, not {seed}")
    if duration_s is not None and not duration_s > 0:
        raise ValueError(f"duration must be > 0, not {duration_s}")
    # Separate streams: the motion of a seed is the same with and without noise.
    motion_rng, noise_rng, clock_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))

    knots = _perturbed_script(SCRIPTS[demo], motion_rng, duration_s)
    total_s = max(t[-1] for t, _ in knots.values())
    body = _body_params(motion_rng)
    n_nominal = int(np.floor(total_s * FRAME_RATE + 1e-9)) + 1
    t_s = np.arange(n_nominal) / FRAME_RATE
    events: dict = {}
    keep = np.ones(n_nominal, bool)
    if noise == "kinect":
        jit = np.clip(
            noise_rng.normal(0, noise_model.stamp_jitter_s, n_nominal),
            -noise_model.stamp_jitter_clip_s,
            noise_model.stamp_jitter_clip_s,
        )
        jit[0] = 0.0
        t_s = t_s + jit
        keep, events = _kept_frames(n_nominal, noise_rng, noise_model)
    # The device clock counts 100 ns ticks since the sensor started (Kinect RelativeTime).
    start_ticks = int(clock_rng.integers(10, 3600)) * 10_000_000
    ticks = start_ticks + np.round(t_s * 1e7).astype(np.int64)
    t_s = (ticks - start_ticks) / 1e7  # sample the motion exactly at the stamped instant

    truth_m = _true_joints_cam(t_s, knots, body)  # (N, 25, 3) float64, camera frame
    truth32 = truth_m.astype(np.float32)
    pos32 = truth32.copy()
    state = np.full(truth32.shape[:2], TRACKED, np.uint8)
    if noise == "kinect":
        pos32, state, frame_events = _kinect_noise(truth32.astype(np.float64), t_s, demo, noise_rng, keep, noise_model)
        events = {**events, **frame_events}

    stamp_ns = ticks * 100
    recorded_at = datetime(2026, 1, 5, 9, 0, tzinfo=UTC) + timedelta(minutes=int(seed) % 500_000)
    epoch_ns = int(recorded_at.timestamp()) * 1_000_000_000
    latency_ns = np.full(n_nominal, 15_000_000, np.int64)
    if noise == "kinect":
        latency_ns += np.abs(clock_rng.normal(0, 1.0e6, n_nominal)).astype(np.int64)
    log_time_ns = np.maximum.accumulate(epoch_ns + stamp_ns - stamp_ns[0] + latency_ns)

    frames = SkeletonFrames(
        stamp_ns=stamp_ns[keep],
        body_id=np.full(int(keep.sum()), 72057594037927936 + int(clock_rng.integers(1, 10_000)), np.uint64),
        positions=pos32[keep],
        tracking_state=state[keep],
        layout=KINECT_V2,
        frame_id=KINECT_V2_CAMERA_FRAME,
    )
    ground_truth = ground_truth_poses(truth32[keep], stamp_ns[keep])
    generator = {
        "generator": "recorder.synthetic",
        "version": GENERATOR_VERSION,
        "demo": demo,
        "seed": int(seed),
        "noise": noise,
        "duration_s": round(float(total_s), 6),
        "frame_rate": FRAME_RATE,
        # Exact floats (JSON keeps every digit): true_joints() rebuilds the motion from them.
        "script": {k: [[float(a), float(b)] for a, b in zip(*v, strict=True)] for k, v in knots.items()},
        "body": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in body.items()},
        "bones_m": {
            "upper_arm": UPPER_ARM_M,
            "forearm": FOREARM_M,
            "hand": HAND_M,
            "hand_tip": HAND_TIP_M,
            "thumb": THUMB_M,
        },
        "noise_model": noise_model.to_json() if noise == "kinect" else None,
        "events": events,
    }
    meta = TakeMeta(
        subject=f"synthetic-{seed}",
        label=demo,
        take=1,
        source="synthetic",
        device="kinect_v2",
        frame_rate=FRAME_RATE,
        recorded_at=recorded_at.strftime("%Y-%m-%dT%H:%M:%SZ"),
        notes=f"demoreel synthetic demonstrator v{GENERATOR_VERSION}, noise={noise}, seed={seed}",
    )
    return SyntheticTake(frames, KINECT_V2_JOINTS, meta, ground_truth, generator, log_time_ns[keep])


def write_synthetic(
    path: str | Path,
    demo: str,
    *,
    seed: int = 0,
    noise: str = "kinect",
    duration_s: float | None = None,
    noise_model: KinectNoise = KINECT_NOISE,
) -> Path:
    """Generate a take with :func:`synthesize` and write it to ``path`` (atomically)."""
    st = synthesize(demo, seed=seed, noise=noise, duration_s=duration_s, noise_model=noise_model)
    return st.write(path)


def true_joints(generator: dict, stamp_ns: np.ndarray) -> np.ndarray:
    """The exact joints ``(N, 25, 3)`` (camera frame, metres, float64) of a synthetic take.

    Rebuilt from the take's ``generator`` metadata at its frames' stamps ``(N,)`` ns: what the
    ``kinect`` noise model started from, e.g. to measure a cleaning stage's error per joint.
    """
    knots = {k: tuple(np.array(c, np.float64) for c in zip(*v, strict=True)) for k, v in generator["script"].items()}
    body = {k: (np.array(v) if isinstance(v, list) else v) for k, v in generator["body"].items()}
    st = np.asarray(stamp_ns, np.int64)
    return _true_joints_cam((st - st[0]) / 1e9, knots, body)


# --- camera <-> robot frame (docs/method.md step 1, eq. 3.6) ---------------------------------------
# Written apart from pipeline.frames and pipeline.orientation on purpose: the ground truth is
# what those stages are tested against, so it must not share their code (or their bugs).


def robot_from_camera(p_cam: np.ndarray, spine_base_cam: np.ndarray) -> np.ndarray:
    """Eq. 3.6: ``(..., 3)`` camera points -> robot axes relative to SpineBase ``(..., 3)``.

    x_robot = t_z - z_cam, y_robot = t_x - x_cam, z_robot = y_cam - t_y.
    """
    d = np.asarray(spine_base_cam) - np.asarray(p_cam)
    return np.stack([d[..., 2], d[..., 0], -d[..., 1]], axis=-1)


def camera_from_robot(p_robot: np.ndarray, spine_base_cam: np.ndarray) -> np.ndarray:
    """Inverse of :func:`robot_from_camera`."""
    p = np.asarray(p_robot)
    t = np.asarray(spine_base_cam)
    return np.stack([t[..., 0] - p[..., 1], t[..., 1] + p[..., 2], t[..., 2] - p[..., 0]], axis=-1)


def ground_truth_poses(joints_cam: np.ndarray, stamp_ns: np.ndarray) -> PoseSeries:
    """Wrist poses in frame ``base`` from joints ``(N, 25, 3)`` (camera frame, metres).

    Position: the wrist relative to SpineBase (eq. 3.6, no offsets). Orientation: R = [n o a]
    of docs/method.md step 5 from W, H, T, as ``quat_xyzw`` kept in one hemisphere.
    """
    j = np.asarray(joints_cam, np.float64)
    t = j[:, J["SpineBase"]]
    w, h, th = (robot_from_camera(j[:, J[k]], t) for k in ("WristRight", "HandRight", "ThumbRight"))
    return PoseSeries(np.asarray(stamp_ns, np.int64), w, quat_xyzw_from_wht(w, h, th), ROBOT_FRAME)


def quat_xyzw_from_wht(w: np.ndarray, h: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions of R = [n o a] from wrist, hand, thumb ``(N, 3)``, one hemisphere."""
    a = _unit(h - w)
    n = _unit(np.cross(a, t - w))
    o = _unit(np.cross(a, n))
    q = Rotation.from_matrix(np.stack([n, o, a], axis=-1)).as_quat()
    return _one_hemisphere(q)


def _one_hemisphere(q: np.ndarray) -> np.ndarray:
    if len(q) < 2:
        return q
    flips = np.cumprod(np.where(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0, -1.0, 1.0))
    return q * np.concatenate([[1.0], flips])[:, None]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- the motion -------------------------------------------------------------------------------


def _perturbed_script(
    script: dict[str, tuple[tuple[float, float], ...]], rng: np.random.Generator, duration_s: float | None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Seeded knots: (times, values) per channel, times rescaled to ``duration_s`` if given."""
    scale = rng.uniform(0.9, 1.1)
    out: dict[str, list[np.ndarray]] = {}
    for name in ("x", "y", "z", "tilt", "yaw", "roll"):
        t, v = (np.array(c, np.float64) for c in zip(*script[name], strict=True))
        sd = 2.0 if name in ("tilt", "yaw", "roll") else 0.01
        dv = np.clip(rng.normal(0, sd, len(v)), -2 * sd, 2 * sd)
        # Held segments (equal neighbouring values) stay held: perturb runs, not knots.
        run = np.concatenate([[0], np.cumsum(np.diff(v) != 0)])
        v = v + dv[run]
        dt = rng.uniform(-0.15, 0.15, len(t))
        dt[[0, -1]] = 0.0
        out[name] = [t * scale + dt, v]  # knots are >= 0.5 s apart: order survives
    total = max(t[-1] for t, _ in out.values())
    factor = 1.0 if duration_s is None else float(duration_s) / total
    return {k: (t * factor, v) for k, (t, v) in out.items()}


def _min_jerk(t: np.ndarray, knot_t: np.ndarray, knot_v: np.ndarray) -> np.ndarray:
    """Piecewise minimum-jerk interpolation through knots (zero velocity at each), held outside."""
    i = np.clip(np.searchsorted(knot_t, t, side="right") - 1, 0, len(knot_t) - 2)
    span = knot_t[i + 1] - knot_t[i]
    s = np.clip((t - knot_t[i]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    s = s * s * s * (10 - 15 * s + 6 * s * s)
    return knot_v[i] + (knot_v[i + 1] - knot_v[i]) * s


def _body_params(rng: np.random.Generator) -> dict:
    return {
        "spine_base_cam_m": np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.35, -0.15), rng.uniform(2.0, 2.5)]),
        "sway_amplitude_m": np.array([0.008, 0.010, 0.003]) * rng.uniform(0.7, 1.3, 3),
        "sway_hz": rng.uniform(0.12, 0.3, 3),
        "sway_phase": rng.uniform(0, 2 * np.pi, 3),
        "thumb_cos": float(rng.uniform(0.55, 0.70)),
        "left_arm_swing_phase": float(rng.uniform(0, 2 * np.pi)),
    }


def _rotate_about(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotate (N, 3) ``v`` about unit (N, 3) ``axis`` by (N,) radians."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return v * c + np.cross(axis, v) * s + axis * np.einsum("ij,ij->i", axis, v)[:, None] * (1 - c)


def _right_arm(
    t_s: np.ndarray, knots: Mapping[str, tuple[np.ndarray, ...]], thumb_cos: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wrist, approach a, thumb direction: (N, 3) each, robot axes relative to SpineBase."""
    f = {k: _min_jerk(t_s, *knots[k]) for k in knots}
    wrist = np.stack([f["x"], f["y"], f["z"]], axis=-1)
    tilt, yaw, roll = (np.radians(f[k]) for k in ("tilt", "yaw", "roll"))
    a = np.stack([np.cos(tilt) * np.cos(yaw), np.cos(tilt) * np.sin(yaw), -np.sin(tilt)], axis=-1)
    up = np.array([0.0, 0.0, 1.0])
    side = _unit(up - np.einsum("ij,j->i", a, up)[:, None] * a)  # thumb-up at roll 0
    side = _rotate_about(side, a, roll)
    thumb_dir = thumb_cos * a + np.sqrt(1 - thumb_cos**2) * side
    return wrist, a, thumb_dir


def _elbow(shoulder: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Two-link IK: the elbow on its circle, swung towards back-right-down (natural posture)."""
    d_vec = wrist - shoulder
    d = np.linalg.norm(d_vec, axis=-1, keepdims=True)
    u = d_vec / d
    along = np.clip((UPPER_ARM_M**2 - FOREARM_M**2 + d**2) / (2 * d), -UPPER_ARM_M, UPPER_ARM_M)
    radius = np.sqrt(np.maximum(UPPER_ARM_M**2 - along**2, 0.0))
    hint = _unit(np.array([-0.2, -0.4, -1.0]))
    v = _unit(hint - np.einsum("ij,j->i", u, hint)[:, None] * u)
    return shoulder + along * u + radius * v


def _true_joints_cam(t_s: np.ndarray, knots: Mapping[str, tuple[np.ndarray, ...]], body: dict) -> np.ndarray:
    """All 25 joints, (N, 25, 3) camera frame, metres."""
    n = len(t_s)
    rel = np.zeros((n, len(KINECT_V2_JOINTS), 3))
    for name, p in BODY_M.items():
        rel[:, J[name]] = p
    sway = body["sway_amplitude_m"] * np.sin(2 * np.pi * body["sway_hz"] * t_s[:, None] + body["sway_phase"])
    share = np.array([SWAY_SHARE.get(name, 1.0) for name in KINECT_V2_JOINTS])
    # Joints are kept relative to SpineBase, so the planted feet move against the sway.
    rel += (share - 1.0)[None, :, None] * sway[:, None, :]

    wrist, a, thumb_dir = _right_arm(t_s, knots, body["thumb_cos"])
    shoulder = np.asarray(BODY_M["ShoulderRight"]) + (wrist - np.array([0.3, -0.2, 0.2])) * [0.12, 0.04, 0.06]
    rel[:, J["ShoulderRight"]] = shoulder
    rel[:, J["ElbowRight"]] = _elbow(shoulder, wrist)
    rel[:, J["WristRight"]] = wrist
    rel[:, J["HandRight"]] = wrist + HAND_M * a
    rel[:, J["HandTipRight"]] = wrist + (HAND_M + HAND_TIP_M) * a
    rel[:, J["ThumbRight"]] = wrist + THUMB_M * thumb_dir
    swing = 0.015 * np.sin(2 * np.pi * 0.4 * t_s + body["left_arm_swing_phase"])
    for name, k in (
        ("ElbowLeft", 0.5),
        ("WristLeft", 1.0),
        ("HandLeft", 1.1),
        ("HandTipLeft", 1.2),
        ("ThumbLeft", 1.1),
    ):
        rel[:, J[name], 0] += k * swing
    spine_base = body["spine_base_cam_m"] + np.stack([-sway[:, 1], sway[:, 2], -sway[:, 0]], axis=-1)
    return camera_from_robot(rel, spine_base[:, None, :])


# --- the kinect noise model -------------------------------------------------------------------


def _intervals_mask(n: int, starts: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """(n,) bool, True inside any [start, stop) frame interval."""
    marks = np.zeros(n + 1, np.int64)
    np.add.at(marks, np.clip(starts, 0, n), 1)
    np.add.at(marks, np.clip(stops, 0, n), -1)
    return np.cumsum(marks[:-1]) > 0


def _poisson_starts(n: int, rate_per_frame: float, rng: np.random.Generator) -> np.ndarray:
    k = rng.poisson(rate_per_frame * n)
    return np.sort(rng.integers(0, n, k))


def _kept_frames(n: int, rng: np.random.Generator, nz: KinectNoise) -> tuple[np.ndarray, dict]:
    """(n,) bool, the frames not dropped, and the drop events."""
    keep = rng.random(n) >= nz.drop_fraction
    starts = _poisson_starts(n, nz.dropout_rate_per_min / (60 * FRAME_RATE), rng)
    lo, hi = nz.dropout_frames
    lengths = rng.integers(lo, hi + 1, len(starts))
    keep &= ~_intervals_mask(n, starts, starts + lengths)
    keep[0] = True  # the take starts at its first frame
    events = {
        "dropped_frames": int(n - keep.sum()),
        "dropouts_s": [
            [round(s / FRAME_RATE, 3), round((s + length) / FRAME_RATE, 3)]
            for s, length in zip(starts.tolist(), lengths.tolist(), strict=True)
        ],
    }
    return keep, events


def _kinect_noise(
    truth: np.ndarray, t_s: np.ndarray, demo: str, rng: np.random.Generator, keep: np.ndarray, nz: KinectNoise
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Measured joints (N, 25, 3) float32 and states (N, 25) uint8 from exact ``truth``.

    The events: what happened on the frames that ``keep`` (N,) writes.
    """
    n = len(truth)
    sigma = np.array([JITTER_M.get(name, JITTER_DEFAULT_M) for name in KINECT_V2_JOINTS])
    rho = nz.jitter_lag1
    white = rng.normal(0.0, 1.0, truth.shape) * np.sqrt(1 - rho**2)
    jitter = lfilter([1.0], [1.0, -rho], white, axis=0)
    jitter[0] = white[0] / np.sqrt(1 - rho**2)  # start the AR(1) in its stationary law
    pos = truth + jitter * sigma[None, :, None]
    state = np.full((n, len(KINECT_V2_JOINTS)), TRACKED, np.uint8)
    w, h, tip, th = J["WristRight"], J["HandRight"], J["HandTipRight"], J["ThumbRight"]

    # Spikes: one frame, on camera z, i.e. the wrist's robot-frame x.
    spikes = _poisson_starts(n, nz.spike_rate_hz / FRAME_RATE, rng)
    spikes = np.unique(spikes)
    size = rng.uniform(*nz.spike_m, len(spikes)) * rng.choice([-1.0, 1.0], len(spikes))
    pos[spikes, w, 2] -= size  # x_robot = t_z - z_cam

    # Thumb collapses onto the measured wrist-hand line, still reported Tracked.
    starts = _poisson_starts(n, nz.thumb_collapse_rate_hz[demo] / FRAME_RATE, rng)
    lo, hi = nz.thumb_collapse_frames
    collapse = _intervals_mask(n, starts, starts + rng.integers(lo, hi + 1, len(starts)))
    wh = pos[:, h] - pos[:, w]
    wobble = rng.normal(0.0, 0.08, (n, 3))  # radians-ish: keeps cos(WT, WH) above ~0.98
    along = _unit(_unit(wh) + wobble - np.einsum("ij,ij->i", wobble, _unit(wh))[:, None] * _unit(wh))
    pos[collapse, th] = pos[collapse, w] + THUMB_M * along[collapse]

    # Bursts of bad hand data: hand, tip and thumb Inferred along the forearm, or NotTracked.
    duration_s = float(t_s[-1] - t_s[0]) if n > 1 else 0.0
    k = max(1, int(rng.poisson(nz.burst_rate_per_min * duration_s / 60.0)))
    max_len = max(0.5, min(nz.burst_s[1], nz.burst_max_fraction * duration_s))
    lengths = np.round(rng.uniform(min(nz.burst_s[0], max_len), max_len, k) * FRAME_RATE).astype(np.int64)
    # Bursts are separate (>= 1 s of good data between them), so none grows past burst_s[1].
    sep = int(FRAME_RATE)
    while k > 1 and lengths[:k].sum() + k * sep > n:
        k -= 1
    lengths = lengths[:k]
    free = max(n - int(lengths.sum()) - k * sep, 0)
    starts = np.sort(rng.integers(0, free + 1, k)) + np.concatenate([[0], np.cumsum(lengths)[:-1]]) + np.arange(k) * sep
    burst = _intervals_mask(n, starts, starts + lengths)
    if nz.burst_at_s is not None:
        placed = (t_s - t_s[0] >= nz.burst_at_s[0]) & (t_s - t_s[0] < nz.burst_at_s[1])
        burst |= placed
    forearm = _unit(pos[:, w] - pos[:, J["ElbowRight"]])
    nb = int(burst.sum())
    wb, fb = pos[burst, w], forearm[burst]
    pos[burst, h] = wb + HAND_M * fb + rng.normal(0.0, 0.025, (nb, 3))
    pos[burst, tip] = wb + (HAND_M + HAND_TIP_M) * fb + rng.normal(0.0, 0.025, (nb, 3))
    pos[burst, th] = wb + THUMB_M * fb + rng.normal(0.0, 0.03, (nb, 3))
    # NotTracked comes in runs: threshold a slow random process inside the bursts.
    slow = lfilter([1.0], [1.0, -0.9], rng.normal(0.0, 1.0, n))
    lost = burst & (slow > np.quantile(slow[burst], 1 - nz.burst_not_tracked_fraction))
    state[burst[:, None] & np.isin(np.arange(state.shape[1]), [h, tip, th])[None, :]] = INFERRED
    state[lost[:, None] & np.isin(np.arange(state.shape[1]), [h, tip, th])[None, :]] = NOT_TRACKED
    for joint in (h, tip, th):
        pos[lost, joint] = pos[lost, w]

    events = {
        "spikes_s": np.round(t_s[spikes[keep[spikes]]], 3).tolist(),
        "thumb_collapse_frames": int((collapse & keep).sum()),
        "bursts_s": [
            [round(float(t_s[s]), 3), round(float(t_s[min(s + length, n - 1)]), 3)]
            for s, length in zip(starts.tolist(), lengths.tolist(), strict=True)
        ]
        + ([[float(nz.burst_at_s[0]), float(nz.burst_at_s[1])]] if nz.burst_at_s is not None else []),
        "burst_frames": int((burst & keep).sum()),
        "not_tracked_frames": int((lost & keep).sum()),
    }
    return pos.astype(np.float32), state, events


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return [_jsonable(v) for v in obj]
    return obj
