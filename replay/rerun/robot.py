"""Baxter for Rerun: a URDF whose meshes render, and the right arm's joint transforms.

Rerun 0.41 draws few of Baxter's stock COLLADA meshes (Blender ``<polylist>``), so the visual
meshes are converted once to GLB with trimesh and a rewritten URDF pointing at them is kept
in a cache outside the repository (``~/.cache/demoreel/baxter_glb/`` unless
``DEMOREEL_CACHE`` or ``XDG_CACHE_HOME`` say otherwise). Collision geometry is dropped: the
replay shows what the robot looks like, not what it collides with.

A second "ghost" URDF holds only the right arm, every mesh one translucent colour, every frame
prefixed ``ghost/``: it shows a DMP plan's arm next to the IK arm.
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

from demoreel.pipeline.robot import baxter

if TYPE_CHECKING:
    import rerun as rr

GHOST_PREFIX = "ghost/"
GHOST_RGBA = (255, 140, 0, 110)
# Links of the right arm from its mount to the hand, the ghost's whole body.
_GHOST_LINK = re.compile(r"^(base|torso|right_.*)$")
_PACKAGE_URI = "package://example-robot-data/robots/baxter_description/"
_CACHE_VERSION = "1"  # bump when the conversion below changes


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
    import trimesh

    h = hashlib.sha256(baxter.urdf_text().encode())
    h.update(f"{_CACHE_VERSION} trimesh {trimesh.__version__}".encode())
    return h.hexdigest()[:16]


def _mesh_to_glb(src: Path, dst: Path, rgba: tuple[int, int, int, int] | None) -> None:
    import trimesh

    scene = trimesh.load(src, force="scene")
    assert isinstance(scene, trimesh.Scene)  # force="scene"; trimesh annotates load as any geometry
    if rgba is not None:
        for geom in scene.geometry.values():
            geom.visual = trimesh.visual.ColorVisuals(geom, face_colors=np.array(rgba, np.uint8))
    dst.parent.mkdir(parents=True, exist_ok=True)
    scene.export(dst, file_type="glb")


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
        for rel in sorted(used):
            _mesh_to_glb(src_dir / rel, (mesh_dir / rel).with_suffix(".glb"), GHOST_RGBA if ghost else None)
        ET.ElementTree(root).write(mesh_dir / name, encoding="unicode", xml_declaration=True)


def robot_assets(cache: Path | None = None) -> RobotAssets:
    """The GLB robot model, converting the meshes on first use (about 2 s).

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
    if out.exists():  # a stale build (other URDF or trimesh)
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
