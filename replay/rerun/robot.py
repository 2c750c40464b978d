"""Baxter for Rerun: a URDF whose meshes render, and the right arm's joint transforms.

Rerun 0.41 draws few of Baxter's stock COLLADA meshes (Blender ``<polylist>``), and every
``.rrd`` embeds the meshes its URDF names, so demoreel ships them as decimated GLB beside the
URDF (:func:`~demoreel.pipeline.robot.baxter.description_dir`, made by
``tools/baxter_description.py``: 1.1 MB instead of 22 MB). A rewritten URDF pointing at them,
with the meshes beside it, is kept in a cache outside the repository
(``~/.cache/demoreel/baxter_glb/`` unless ``DEMOREEL_CACHE`` or ``XDG_CACHE_HOME`` say
otherwise). Collision geometry is dropped: the replay shows what the robot looks like, not
what it collides with.

A second "ghost" URDF holds only the right arm, its meshes (shipped too) one translucent
colour, every frame prefixed ``ghost/``: it shows a DMP plan's arm next to the IK arm.

A Rerun entity draws only the mesh it holds, so twins cost their bytes twice, except where
one entity can draw both as instances: :func:`shared_meshes` finds those (a gripper's fingers).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from demoreel.pipeline.robot import baxter, rotations

if TYPE_CHECKING:
    import rerun as rr

GHOST_PREFIX = "ghost/"
# Links of the right arm from its mount to the hand, the ghost's whole body.
_GHOST_LINK = re.compile(r"^(base|torso|right_.*)$")
_PACKAGE_URI = "package://example-robot-data/robots/baxter_description/"
_CACHE_VERSION = "2"  # bump when the rewriting below changes


def cache_root() -> Path:
    """Where demoreel keeps converted assets (never inside the repository)."""
    if os.environ.get("DEMOREEL_CACHE"):
        return Path(os.environ["DEMOREEL_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "demoreel"


@dataclass(frozen=True)
class RobotAssets:
    """The converted robot model.

    Attributes
    ----------
    urdf : Baxter with GLB visual meshes, no collision geometry
    ghost_urdf : the right arm only, translucent, frames prefixed ``ghost/``
    """

    urdf: Path
    ghost_urdf: Path


def _cache_key() -> str:
    """The URDF, the shipped meshes' sizes and the rewriting's version."""
    h = hashlib.sha256(baxter.urdf_text().encode())
    meshes = sorted(baxter.description_dir().rglob("*.glb"))
    h.update(f"{_CACHE_VERSION} {[(p.name, p.stat().st_size) for p in meshes]}".encode())
    return h.hexdigest()[:16]


def _rewrite(root: ET.Element, *, ghost: bool) -> set[str]:
    """Drop collisions (and, for the ghost, every link and joint off the right arm); point
    visual meshes at ``meshes/*.glb``. Returns the package-relative COLLADA paths used."""
    used: set[str] = set()
    for link in list(root.findall("link")):
        if ghost and not _GHOST_LINK.match(link.get("name", "")):
            root.remove(link)
            continue
        for col in link.findall("collision"):
            link.remove(col)
        if ghost and not link.get("name", "").startswith("right_"):
            for visual in link.findall("visual"):  # the ghost is an arm, not a torso
                link.remove(visual)
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            rel = mesh.get("filename", "").removeprefix(_PACKAGE_URI)
            used.add(rel)
            mesh.set("filename", str(Path(rel).with_suffix(".glb")))
            if ghost:  # a URDF material would override the mesh's own colour
                for mat in visual.findall("material"):
                    visual.remove(mat)
    if ghost:
        links = {link.get("name") for link in root.findall("link")}
        for joint in list(root.findall("joint")):
            parent, child = joint.find("parent"), joint.find("child")
            if parent is None or child is None or parent.get("link") not in links or child.get("link") not in links:
                root.remove(joint)
    return used


def _build(out_dir: Path) -> None:
    src_dir = baxter.description_dir()
    for ghost, name in ((False, "baxter.urdf"), (True, "baxter_ghost.urdf")):
        root = ET.fromstring(baxter.urdf_text())
        used = _rewrite(root, ghost=ghost)
        mesh_dir = out_dir / ("ghost" if ghost else "")
        shipped = src_dir / ("ghost" if ghost else "")
        for rel in sorted(used):
            glb = Path(rel).with_suffix(".glb")
            (mesh_dir / glb).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(shipped / glb, mesh_dir / glb)
        ET.ElementTree(root).write(mesh_dir / name, encoding="unicode", xml_declaration=True)


def robot_assets(cache: Path | None = None) -> RobotAssets:
    """The robot model for Rerun, its URDFs rewritten and the shipped meshes copied beside
    them on first use (a few milliseconds).

    Parallel callers are safe: each builds in its own temporary folder; a current build found
    after building wins over one's own.
    """
    out = (cache or cache_root()) / "baxter_glb"
    key = _cache_key()
    assets = RobotAssets(out / "baxter.urdf", out / "ghost" / "baxter_ghost.urdf")

    def current() -> bool:
        try:
            stamp = json.loads((out / "stamp.json").read_text())
        except (OSError, ValueError):
            return False
        return stamp.get("key") == key and assets.urdf.is_file() and assets.ghost_urdf.is_file()

    if current():
        return assets
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".baxter_glb.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "ghost").mkdir(parents=True)
    _build(tmp)
    (tmp / "stamp.json").write_text(json.dumps({"key": key, "source": str(baxter.urdf_path())}))
    if current():  # another process finished first: keep its build in place
        shutil.rmtree(tmp, ignore_errors=True)
        return assets
    old = out.parent / f".baxter_glb.old-{os.getpid()}"
    if out.exists():  # a stale build (another URDF or meshes)
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except OSError:  # another process renamed its build first: use that one
        shutil.rmtree(tmp, ignore_errors=True)
    shutil.rmtree(old, ignore_errors=True)
    return assets


def arm_joints(tree: rr.urdf.UrdfTree, names: tuple[str, ...] = baxter.RIGHT_ARM_JOINTS) -> list[rr.urdf.UrdfJoint]:
    """The ``rr.urdf.UrdfJoint`` of each name, in order; ``KeyError`` names a missing one."""
    joints = []
    for name in names:
        joint = tree.get_joint_by_name(name)
        if joint is None:
            raise KeyError(f"joint {name!r} is not in the URDF")
        joints.append(joint)
    return joints


def joint_columns(joints: list[rr.urdf.UrdfJoint], q_rad: np.ndarray) -> list[rr.ComponentColumnList]:
    """``Transform3D`` columns of each joint for ``send_columns``.

    Parameters
    ----------
    joints : the 7 ``UrdfJoint`` of :func:`arm_joints`
    q_rad : (N, 7) joint angles in rad, clamped to the URDF limits (IK output stays inside
        them; a plan may not)
    """
    q = np.asarray(q_rad, np.float64)
    lo = np.array([j.limit_lower for j in joints])
    hi = np.array([j.limit_upper for j in joints])
    q = np.clip(q, lo, hi)
    return [j.compute_transform_columns(q[:, i].tolist(), clamp=False) for i, j in enumerate(joints)]


@dataclass(frozen=True)
class Visual:
    """One visual mesh of a logged URDF tree.

    Attributes
    ----------
    frame : the link frame it is drawn in
    blob : the mesh's bytes (a GLB)
    origin : (4, 4) its pose in ``frame`` (the URDF's visual origin)
    """

    frame: str
    blob: bytes
    origin: np.ndarray


def matrix(xyz: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """(4, 4) the rigid transform of translation ``xyz`` (3,) and rotation ``quat_xyzw`` (4,)."""
    m = np.eye(4)
    m[:3, :3] = rotations.rotation_from_quat_xyzw(np.asarray(quat_xyzw, np.float64))
    m[:3, 3] = xyz
    return m


def _rigid_root(frame: str, parents: dict[str, tuple[str, np.ndarray]], moving: set[str]) -> tuple[str, np.ndarray]:
    """The frame that ``frame`` hangs rigidly from (the first moving one, or the tree's root
    going up) and ``frame``'s (4, 4) pose in it."""
    pose = np.eye(4)
    while frame not in moving and frame in parents:
        parent, tf = parents[frame]
        pose, frame = tf @ pose, parent
    return frame, pose


def shared_meshes(
    visuals: dict[str, Visual], parents: dict[str, tuple[str, np.ndarray]], moving: set[str]
) -> dict[str, list[tuple[str, np.ndarray]]]:
    """Visuals that one entity can draw as instances of another's mesh: the same bytes, rigidly
    attached to each other (no joint that moves between them).

    Parameters
    ----------
    visuals : each visual entity's frame, mesh and origin
    parents : each child frame's parent and (4, 4) pose in it (the tree's static transforms)
    moving : the child frames of the joints the recording moves

    Returns
    -------
    For each entity that keeps its mesh, the entities it stands in for, each with its mesh's
    (4, 4) pose in the keeping entity's frame. Entities of neither kind are left out.
    """
    kept: dict[tuple[bytes, str], str] = {}
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    for entity in sorted(visuals):
        v = visuals[entity]
        root, pose = _rigid_root(v.frame, parents, moving)
        first = kept.setdefault((v.blob, root), entity)
        if first != entity:
            _, first_pose = _rigid_root(visuals[first].frame, parents, moving)
            out.setdefault(first, []).append((entity, np.linalg.inv(first_pose) @ pose @ v.origin))
    return out
