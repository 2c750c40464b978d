"""Import BVH motion capture (the CMU database's conversions, LAFAN1, Mixamo, most commercial
exports) as takes of the Kinect v2 layout.

A BVH file (docs/formats/bvh.md) has a ``HIERARCHY`` of joints, each with an ``OFFSET`` from
its parent and ``CHANNELS`` (positions and rotations in the order the file lists them), and a
``MOTION`` section: ``Frames:``, ``Frame Time:`` (seconds) and one line of channel values per
frame. :func:`read_bvh` reads it; :func:`forward_kinematics` gives every joint's position and
rotation per frame: a joint's transform is its parent's, then the translation by its offset
(plus its position channels), then its rotation channels composed left to right in the
file's order (``Zrotation Xrotation Yrotation`` is Rz Rx Ry, angles in degrees).

A :class:`BvhMap` names, for each Kinect v2 joint a take needs (SpineBase, ShoulderRight,
ElbowRight, WristRight, HandRight, ThumbRight) and a few it shows (the spine, the head, the
left arm, the legs), the file's joint. :data:`MAPS` holds the common conventions; a user's
map is a TOML file (:func:`load_map`). A skeleton that ends at the wrist (many do: LAFAN1, the
Biovision-style exports) gives the hand from the wrist joint's own rotation
(:func:`hand_from_wrist`). Units: the map's ``unit_m``, the ``--scale`` option, or else the
unit among :data:`UNITS` that makes the shoulder-to-wrist length nearest a person's.

The file is untrusted: its size bounds the work (every frame is a line of numbers), joint
counts, nesting, channels and frame times are bounded, and every number is checked.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demoreel.schemas.arrays import MAX_POSITION_M, NS, SkeletonFrames, within_position_bound
from demoreel.schemas.errors import InputError, read_text_input
from demoreel.schemas.layouts import KINECT_V2, KINECT_V2_CAMERA_FRAME, KINECT_V2_JOINTS, NOT_TRACKED, TRACKED
from demoreel.schemas.take import MAX_FRAME_RATE

MAX_JOINTS = 1024  # far above any body skeleton (CMU: 31, Mixamo with fingers: 65)
MAX_DEPTH = 128
MAX_ANGLE_DEG = 1e6  # a rotation channel beyond this many degrees is no motion capture
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
# Metres per file unit a guess chooses from: metres, centimetres, millimetres, inches, and the
# CMU database's (1/0.45) inch, its ASF files' ``length 0.45`` unit (the usual BVH conversions
# keep it).
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
# A person's shoulder-to-wrist length (upper arm and forearm), metres: the unit guess's target.
ARM_LENGTH_M = 0.55
# The hand a skeleton that ends at the wrist is given, metres (Kinect v2's HandRight sits about
# at the palm's centre, ThumbRight at the thumb).
HAND_LENGTH_M = 0.08
THUMB_FORWARD_M = 0.04
THUMB_SIDE_M = 0.05
# Where the person stands in the camera frame: the hips this far in front of the camera.
DISTANCE_M = 2.5


@dataclass(frozen=True)
class BvhJoint:
    """One joint (or End Site) of the hierarchy.

    Attributes
    ----------
    name : as the file writes it (an End Site is ``PARENT/End``)
    parent : index of its parent, -1 for a root
    offset : (3,) from the parent, file units, the parent's frame
    channels : its channel names in the file's order
    first_channel : column of its first channel in a frame's values
    line : the line that names it
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    first_channel: int
    line: int

    @property
    def end_site(self) -> bool:
        return self.name.endswith("/End")


@dataclass(frozen=True)
class BvhFile:
    """A BVH file: its joints (parents before children), frame time and channel values.

    ``motion`` is (N, C) float64, one row per frame, C the channels of all joints.
    """

    path: Path
    joints: tuple[BvhJoint, ...]
    frame_time_s: float
    motion: np.ndarray

    def index(self, name: str) -> int:
        return next(i for i, j in enumerate(self.joints) if j.name == name)

    def children(self, i: int) -> list[int]:
        return [k for k, j in enumerate(self.joints) if j.parent == i]


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _number(path: Path, line: int, text: str, what: str) -> float:
    if not _NUMBER.match(text):
        raise InputError(path, f"line {line}", f"{what}: {text!r} is not a number")
    return float(text)


def read_bvh(path: str | Path) -> BvhFile:
    """Read a BVH file; ``InputError`` naming the line of anything unusable."""
    path = Path(path)
    text = read_text_input(path)
    lines = text.splitlines()
    tokens: list[tuple[int, str]] = []
    motion_at = None
    for n, raw in enumerate(lines, 1):
        words = raw.split()
        if words and words[0].upper() == "MOTION":
            motion_at = n
            break
        tokens.extend((n, w) for w in words)
    if not tokens or tokens[0][1].upper() != "HIERARCHY":
        raise InputError(path, "line 1", "not a BVH file: it must start with HIERARCHY")
    if motion_at is None:
        raise InputError(path, f"line {len(lines)}", "no MOTION section")
    joints = _hierarchy(path, tokens[1:])
    return BvhFile(path, joints, *_motion(path, lines, motion_at, joints))


def _hierarchy(path: Path, tokens: list[tuple[int, str]]) -> tuple[BvhJoint, ...]:
    """The joints of the hierarchy's tokens, parents first (no recursion: depth is bounded)."""
    joints: list[BvhJoint] = []
    stack: list[int] = []  # open joints
    pending: dict | None = None  # the joint whose "{" block is being read
    channels = 0
    i = 0

    def need(k: int, what: str) -> tuple[int, str]:
        if k >= len(tokens):
            raise InputError(path, f"line {tokens[-1][0]}", f"the hierarchy ends before {what}")
        return tokens[k]

    while i < len(tokens):
        line, word = tokens[i]
        key = word.upper()
        if key in ("ROOT", "JOINT") or (key == "END" and need(i + 1, "Site")[1].upper() == "SITE"):
            if key == "ROOT" and stack:
                raise InputError(path, f"line {line}", "ROOT inside another joint")
            if key != "ROOT" and not stack:
                raise InputError(path, f"line {line}", f"{word} outside a joint")
            if key == "END":
                name = f"{joints[stack[-1]].name}/End"
                i += 2
            else:
                name = need(i + 1, "a joint name")[1]
                i += 2
            if need(i, "{")[1] != "{":
                raise InputError(path, f"line {tokens[i][0]}", f"expected {{ after {name}")
            if len(stack) >= MAX_DEPTH:
                raise InputError(path, f"line {line}", f"joints nested deeper than {MAX_DEPTH}")
            if len(joints) >= MAX_JOINTS:
                raise InputError(path, f"line {line}", f"more than {MAX_JOINTS} joints")
            if any(j.name == name for j in joints):
                raise InputError(path, f"line {line}", f"joint {name!r} named twice")
            pending = {"name": name, "parent": stack[-1] if stack else -1, "line": line, "end": key == "END"}
            i += 1
            # OFFSET and CHANNELS come first in the block
            lo, wo = need(i, "OFFSET")
            if wo.upper() != "OFFSET":
                raise InputError(path, f"line {lo}", f"expected OFFSET in {name}, not {wo!r}")
            offset = np.array([_number(path, *need(i + 1 + a, "an offset"), "OFFSET") for a in range(3)])
            i += 4
            chans: tuple[str, ...] = ()
            if not pending["end"] and i < len(tokens) and tokens[i][1].upper() == "CHANNELS":
                lc, count = need(i + 1, "a channel count")
                if not count.isdigit() or not 0 <= int(count) <= 6:
                    raise InputError(path, f"line {lc}", f"CHANNELS count must be 0 to 6, not {count!r}")
                chans = tuple(need(i + 2 + c, "a channel name")[1] for c in range(int(count)))
                for c in chans:
                    if c not in CHANNEL_NAMES:
                        raise InputError(
                            path, f"line {lc}", f"unknown channel {c!r} (known: {', '.join(CHANNEL_NAMES)})"
                        )
                if len(set(chans)) != len(chans):
                    raise InputError(path, f"line {lc}", f"a channel repeats in {' '.join(chans)}")
                i += 2 + len(chans)
            if not np.isfinite(offset).all() or np.abs(offset).max() > 1e6:
                raise InputError(path, f"line {lo}", f"OFFSET of {name} is not a finite number within 1e6")
            joints.append(BvhJoint(name, pending["parent"], offset, chans, channels, line))
            channels += len(chans)
            stack.append(len(joints) - 1)
            continue
        if word == "}":
            if not stack:
                raise InputError(path, f"line {line}", "} without a joint")
            stack.pop()
            i += 1
            continue
        raise InputError(path, f"line {line}", f"unexpected {word!r} in the hierarchy")
    if stack:
        raise InputError(path, f"line {tokens[-1][0]}", f"joint {joints[stack[-1]].name!r} is not closed")
    if not joints:
        raise InputError(path, "line 1", "the hierarchy has no joint")
    return tuple(joints)


def _motion(path: Path, lines: list[str], at: int, joints: tuple[BvhJoint, ...]) -> tuple[float, np.ndarray]:
    """Frame time and the (N, C) channel values after ``MOTION`` (line ``at``)."""

    def header(n: int, label: str) -> str:
        if n > len(lines):
            raise InputError(path, f"line {len(lines)}", f"no {label!r} line")
        raw = lines[n - 1].strip()
        if not raw.lower().startswith(label.lower()):
            raise InputError(path, f"line {n}", f"expected {label!r}, not {raw[:40]!r}")
        return raw[len(label) :].strip()

    frames_text = header(at + 1, "Frames:")
    if not frames_text.isdigit():
        raise InputError(path, f"line {at + 1}", f"Frames: {frames_text!r} is not a count")
    n = int(frames_text)
    ft = _number(path, at + 2, header(at + 2, "Frame Time:"), "Frame Time")
    if not 1.0 / MAX_FRAME_RATE <= ft <= 10.0:
        raise InputError(path, f"line {at + 2}", f"Frame Time must be in [{1 / MAX_FRAME_RATE:g}, 10] s, not {ft!r}")
    c = sum(len(j.channels) for j in joints)
    rows = [r for r in lines[at + 2 :] if r.strip()]
    if len(rows) != n:
        raise InputError(path, f"line {at + 1}", f"declares {n} frames but has {len(rows)}")
    if n == 0:
        raise InputError(path, f"line {at + 1}", "the file has no frames")
    try:
        motion = np.array([r.split() for r in rows], dtype=np.float64) if c else np.zeros((n, 0))
    except ValueError:
        bad = next(k for k, r in enumerate(rows) if len(r.split()) != c or not all(_NUMBER.match(w) for w in r.split()))
        raise InputError(path, f"line {at + 3 + bad}", f"a frame must hold {c} numbers") from None
    if motion.shape != (n, c):
        bad = next(k for k, r in enumerate(rows) if len(r.split()) != c)
        raise InputError(path, f"line {at + 3 + bad}", f"a frame must hold {c} numbers, not {len(rows[bad].split())}")
    if not np.isfinite(motion).all():
        bad = int(np.flatnonzero(~np.isfinite(motion).all(axis=1))[0])
        raise InputError(path, f"line {at + 3 + bad}", "a channel value is not a finite number")
    rot = np.array([ch.endswith("rotation") for j in joints for ch in j.channels], bool)
    if rot.any() and np.abs(motion[:, rot]).max() > MAX_ANGLE_DEG:
        bad = int(np.flatnonzero((np.abs(motion[:, rot]) > MAX_ANGLE_DEG).any(axis=1))[0])
        raise InputError(path, f"line {at + 3 + bad}", f"a rotation beyond {MAX_ANGLE_DEG:g} degrees")
    return ft, motion


def _axis_rotation(axis: str, angle_deg: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle_deg`` (N,) about axis ``X``, ``Y`` or ``Z``."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((len(a), 3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    out[:, i, i] = 1.0
    out[:, j, j], out[:, j, k] = c, -s
    out[:, k, j], out[:, k, k] = s, c
    return out


def forward_kinematics(bvh: BvhFile) -> tuple[np.ndarray, np.ndarray]:
    """Every joint's position and rotation per frame, in the file's world frame and units.

    Returns
    -------
    position : (N, J, 3) float64
    rotation : (N, J, 3, 3) float64, each joint's frame's axes as columns (an End Site has its
        parent's)
    """
    n, joints = len(bvh.motion), bvh.joints
    pos = np.zeros((n, len(joints), 3))
    rot = np.zeros((n, len(joints), 3, 3))
    for i, j in enumerate(joints):  # parents come first; joints, not frames, in this loop
        local_t = np.broadcast_to(j.offset, (n, 3)).copy()
        local_r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for c, ch in enumerate(j.channels):
            values = bvh.motion[:, j.first_channel + c]
            if ch.endswith("position"):
                local_t[:, "XYZ".index(ch[0])] += values
            else:
                local_r = local_r @ _axis_rotation(ch[0], values)
        if j.parent < 0:
            pos[:, i], rot[:, i] = local_t, local_r
        else:
            R = rot[:, j.parent]
            pos[:, i] = pos[:, j.parent] + np.einsum("nab,nb->na", R, local_t)
            rot[:, i] = R @ local_r
    return pos, rot


# ---------------------------------------------------------------------------------- maps


@dataclass(frozen=True)
class BvhMap:
    """Kinect v2 joints onto a BVH skeleton's.

    Attributes
    ----------
    name : the map's name (recorded in the take)
    joints : Kinect v2 joint name -> the file's joint name; a ``prefix`` is added to each
    prefix : prepended to every file joint name (Mixamo's ``mixamorig:``)
    unit_m : metres per file unit, or None to guess (:func:`guess_unit`)
    up : the file's up axis, ``y`` or ``z``
    """

    name: str
    joints: dict[str, str]
    prefix: str = ""
    unit_m: float | None = None
    up: str = "y"
    description: str = field(default="", compare=False)

    def file_joint(self, kinect: str) -> str | None:
        name = self.joints.get(kinect)
        return None if name is None else self.prefix + name


# What a take needs from any map; HandRight and ThumbRight may come from the wrist's rotation.
NEEDED = ("SpineBase", "ShoulderRight", "ElbowRight", "WristRight")

_BODY = {  # the spine, head and legs of the CMU / LAFAN1 / Mixamo family
    "SpineBase": "Hips",
    "Neck": "Neck",
    "Head": "Head",
    "HipLeft": "LeftUpLeg",
    "KneeLeft": "LeftLeg",
    "AnkleLeft": "LeftFoot",
    "HipRight": "RightUpLeg",
    "KneeRight": "RightLeg",
    "AnkleRight": "RightFoot",
    "ShoulderLeft": "LeftArm",
    "ElbowLeft": "LeftForeArm",
    "WristLeft": "LeftHand",
    "ShoulderRight": "RightArm",
    "ElbowRight": "RightForeArm",
    "WristRight": "RightHand",
}

MAPS: dict[str, BvhMap] = {
    "cmu": BvhMap(
        "cmu",
        {
            **_BODY,
            "SpineMid": "Spine",
            "SpineShoulder": "Spine1",
            "HandRight": "RightFingerBase",
            "HandTipRight": "RightHandIndex1",
            "ThumbRight": "RThumb",
            "HandLeft": "LeftFingerBase",
            "ThumbLeft": "LThumb",
            "FootLeft": "LeftToeBase",
            "FootRight": "RightToeBase",
        },
        unit_m=UNITS["cmu"],
        description="the CMU motion capture database's BVH conversions",
    ),
    "lafan1": BvhMap(
        "lafan1",
        {**_BODY, "SpineMid": "Spine1", "SpineShoulder": "Spine2", "FootLeft": "LeftToe", "FootRight": "RightToe"},
        unit_m=UNITS["cm"],
        description="Ubisoft La Forge's LAFAN1 (the skeleton ends at the wrists)",
    ),
    "mixamo": BvhMap(
        "mixamo",
        {
            **_BODY,
            "SpineMid": "Spine1",
            "SpineShoulder": "Spine2",
            "HandRight": "RightHandMiddle1",
            "HandTipRight": "RightHandMiddle3",
            "ThumbRight": "RightHandThumb2",
            "HandLeft": "LeftHandMiddle1",
            "ThumbLeft": "LeftHandThumb2",
            "FootLeft": "LeftToeBase",
            "FootRight": "RightToeBase",
        },
        prefix="mixamorig:",
        unit_m=UNITS["cm"],
        description="Adobe Mixamo exports (joint names prefixed mixamorig:)",
    ),
    "biovision": BvhMap(
        "biovision",
        {
            "SpineBase": "Hips",
            "SpineMid": "Chest",
            "SpineShoulder": "Chest2",
            "Neck": "Neck",
            "Head": "Head",
            "ShoulderLeft": "LeftShoulder",
            "ElbowLeft": "LeftElbow",
            "WristLeft": "LeftWrist",
            "ShoulderRight": "RightShoulder",
            "ElbowRight": "RightElbow",
            "WristRight": "RightWrist",
            "HipLeft": "LeftHip",
            "KneeLeft": "LeftKnee",
            "AnkleLeft": "LeftAnkle",
            "HipRight": "RightHip",
            "KneeRight": "RightKnee",
            "AnkleRight": "RightAnkle",
        },
        description="Biovision-style exports (Collar, Shoulder, Elbow, Wrist; MocapBank)",
    ),
}


def load_map(path: str | Path) -> BvhMap:
    """A user's map from TOML: ``name``, optional ``prefix``, ``unit_m`` (metres per file
    unit, in (0, 100]), ``up`` (``y`` or ``z``), and a ``[joints]`` table of Kinect v2 joint =
    file joint."""
    path = Path(path)
    try:
        data = tomllib.loads(read_text_input(path))
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, "", f"invalid TOML: {err}") from None
    known = {"name", "prefix", "unit_m", "up", "joints"}
    for key in data:
        if key not in known:
            raise InputError(path, key, f"unknown key (known: {', '.join(sorted(known))})")
    joints = data.get("joints")
    if not isinstance(joints, dict):
        raise InputError(path, "joints", "must be a table of Kinect v2 joint = file joint")
    for k, v in joints.items():
        if k not in KINECT_V2_JOINTS:
            raise InputError(path, f"joints.{k}", "is not a Kinect v2 joint")
        if not isinstance(v, str) or not v:
            raise InputError(path, f"joints.{k}", "must be a file joint's name")
    name, prefix, up = data.get("name", path.stem), data.get("prefix", ""), data.get("up", "y")
    if not isinstance(name, str) or not isinstance(prefix, str):
        raise InputError(path, "name", "name and prefix must be strings")
    if up not in ("y", "z"):
        raise InputError(path, "up", f"must be 'y' or 'z', not {up!r}")
    unit = data.get("unit_m")
    if unit is not None and (
        isinstance(unit, bool) or not isinstance(unit, (int, float)) or not 0 < unit <= 100 or not math.isfinite(unit)
    ):
        raise InputError(path, "unit_m", f"must be a number in (0, 100], not {unit!r}")
    return BvhMap(name, dict(joints), prefix, None if unit is None else float(unit), up)


def guess_map(bvh: BvhFile) -> BvhMap:
    """The first of :data:`MAPS` whose needed joints are all in the file; ``InputError`` when none."""
    names = {j.name for j in bvh.joints}
    for m in MAPS.values():
        if all(m.file_joint(k) in names for k in NEEDED):
            return m
    raise InputError(
        bvh.path,
        "HIERARCHY",
        f"no known naming ({', '.join(MAPS)}) fits its joints; pass --map with a TOML map (docs/formats/bvh.md)",
    )


def guess_unit(bvh: BvhFile, position: np.ndarray, bvh_map: BvhMap) -> tuple[str, float]:
    """The unit among :data:`UNITS` that makes the first frame's shoulder-to-wrist length
    (along the elbow) nearest :data:`ARM_LENGTH_M`, on a log scale: (name, metres per unit)."""
    at = [bvh.index(bvh_map.file_joint(k) or "") for k in ("ShoulderRight", "ElbowRight", "WristRight")]
    p = position[0, at]
    length = float(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))
    if not length > 0:
        raise InputError(bvh.path, "HIERARCHY", "the arm has no length: pass --scale")
    name = min(UNITS, key=lambda u: abs(math.log(length * UNITS[u] / ARM_LENGTH_M)))
    return name, UNITS[name]


# --------------------------------------------------------------------------- the take


def hand_from_wrist(
    wrist_m: np.ndarray, wrist_rotation: np.ndarray, hand_axis: np.ndarray, forward_axis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """HandRight and ThumbRight of a skeleton that ends at the wrist, from the wrist joint's
    own rotation.

    Parameters
    ----------
    wrist_m : (N, 3) the wrist, metres
    wrist_rotation : (N, 3, 3) the wrist joint's frame (axes as columns)
    hand_axis : (3,) unit, the hand's direction in the wrist's frame (its End Site's offset,
        or the forearm's direction in the rest pose)
    forward_axis : (3,) the rest pose's forward direction: in a T-pose with the palm down the
        thumb points forward

    Returns
    -------
    hand, thumb : (N, 3) metres: the hand :data:`HAND_LENGTH_M` along the hand's axis; the
    thumb :data:`THUMB_FORWARD_M` along it and :data:`THUMB_SIDE_M` towards the thumb side
    (``forward_axis`` made perpendicular to the hand's axis)
    """
    a = hand_axis / np.linalg.norm(hand_axis)
    side = forward_axis - (forward_axis @ a) * a
    side /= np.linalg.norm(side)
    hand = wrist_m + HAND_LENGTH_M * (wrist_rotation @ a)
    thumb = wrist_m + wrist_rotation @ (THUMB_FORWARD_M * a + THUMB_SIDE_M * side)
    return hand, thumb


@dataclass(frozen=True)
class BvhImport:
    """A BVH file as a take's frames, and how it was mapped.

    Attributes
    ----------
    frames : (N, 25) Kinect v2 frames, camera frame (joints the map lacks: NaN, NotTracked)
    map : the map used
    unit : the unit's name (or ``scale``) and metres per file unit
    joints : Kinect v2 joint -> the file joint it came from (or ``from WRIST's rotation``)
    sha256 : the file's
    frame_time_s : the file's
    """

    frames: SkeletonFrames
    map: BvhMap
    unit: tuple[str, float]
    joints: dict[str, str]
    sha256: str
    frame_time_s: float


def read_bvh_take(path: str | Path, bvh_map: BvhMap | None = None, *, scale: float | None = None) -> BvhImport:
    """A BVH file as Kinect v2 frames (see the module): the map given or guessed, units from
    ``scale`` (metres per file unit), the map or the guess; the person turned to face the
    camera at the first frame (by the shoulders, else the rest pose's forward axis), the hips
    :data:`DISTANCE_M` in front of it."""
    path = Path(path)
    bvh = read_bvh(path)
    m = bvh_map or guess_map(bvh)
    names = {j.name: i for i, j in enumerate(bvh.joints)}
    missing = [f"{k} ({m.file_joint(k)})" for k in NEEDED if m.file_joint(k) not in names]
    if missing:
        raise InputError(path, "HIERARCHY", f"map {m.name} needs the joint(s) {', '.join(missing)}, not in the file")
    position, rotation = forward_kinematics(bvh)
    unit = ("scale", scale) if scale is not None else (m.name, m.unit_m) if m.unit_m else guess_unit(bvh, position, m)
    up = np.array([0.0, 1.0, 0.0]) if m.up == "y" else np.array([0.0, 0.0, 1.0])
    rest_forward = np.array([0.0, 0.0, 1.0]) if m.up == "y" else np.array([0.0, -1.0, 0.0])
    used: dict[str, str] = {}
    n = len(bvh.motion)
    out = np.full((n, len(KINECT_V2_JOINTS), 3), np.nan)
    for k, kinect in enumerate(KINECT_V2_JOINTS):
        src = m.file_joint(kinect)
        if src in names:
            out[:, k] = position[:, names[src]] * unit[1]
            used[kinect] = src
    wi = names[m.file_joint("WristRight") or ""]
    if "HandRight" not in used or "ThumbRight" not in used:
        wrist = bvh.joints[wi]
        ends = [c for c in bvh.children(wi) if bvh.joints[c].end_site]
        axis = bvh.joints[ends[0]].offset if ends and np.linalg.norm(bvh.joints[ends[0]].offset) > 0 else wrist.offset
        hand, thumb = hand_from_wrist(out[:, KINECT_V2_JOINTS.index("WristRight")], rotation[:, wi], axis, rest_forward)
        for kinect, pts in (("HandRight", hand), ("ThumbRight", thumb)):
            out[:, KINECT_V2_JOINTS.index(kinect)] = pts
            used[kinect] = f"from {wrist.name}'s rotation"
    cam = _to_camera(out, up, rest_forward)
    bad = ~within_position_bound(cam[np.isfinite(cam)])
    if bad.any():
        raise InputError(path, "MOTION", f"a joint lies further than {MAX_POSITION_M:g} m away: check --scale")
    tracked = np.isfinite(cam).all(axis=2)
    frames = SkeletonFrames(
        stamp_ns=np.round(np.arange(n) * bvh.frame_time_s * NS).astype(np.int64),
        body_id=np.zeros(n, np.uint64),
        positions=cam.astype(np.float32),
        tracking_state=np.where(tracked, TRACKED, NOT_TRACKED).astype(np.uint8),
        layout=KINECT_V2,
        frame_id=KINECT_V2_CAMERA_FRAME,
    )
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return BvhImport(frames, m, unit, used, digest, bvh.frame_time_s)


def _to_camera(points: np.ndarray, up: np.ndarray, rest_forward: np.ndarray) -> np.ndarray:
    """(N, J, 3) Kinect camera coordinates of world points (metres): the person faces the
    camera at the first frame (forward from the shoulders' line, else ``rest_forward``), the
    hips (SpineBase) then :data:`DISTANCE_M` in front of it."""
    sl, sr = (KINECT_V2_JOINTS.index(j) for j in ("ShoulderLeft", "ShoulderRight"))
    left = points[0, sl] - points[0, sr]
    left = left - (left @ up) * up if np.isfinite(left).all() else np.cross(up, rest_forward)
    if not np.linalg.norm(left) > 1e-9:
        left = np.cross(up, rest_forward)
    left /= np.linalg.norm(left)
    forward = np.cross(left, up)
    origin = points[0, KINECT_V2_JOINTS.index("SpineBase")]
    rel = points - origin
    # Kinect camera: +x the sensor's left (the person's right), +y up, +z away from the sensor
    x = -(rel @ left)
    y = rel @ up
    z = DISTANCE_M - rel @ forward
    return np.stack([x, y, z], axis=-1)
