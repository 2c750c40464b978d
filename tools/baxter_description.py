"""Make the Baxter description demoreel ships (pipeline/robot/baxter_description/) from the
stock one (Rethink Robotics' baxter_description, as example-robot-data 6.0.0 packages it).

demoreel uses the URDF (the kinematics, unchanged, byte for byte) and its visual meshes (the
Rerun replay). The stock meshes are 22 MB of COLLADA of 260,000 triangles, which Rerun draws
badly and every ``.rrd`` embedded; they are written here as GLB, each part's flat colour kept,
decimated (quadric edge collapse) to about :data:`KEEP` of their triangles (at most
:data:`MAX_FACES` a part), and the ghost
arm's (the plan's translucent arm) in its one colour. Run by a developer when the source
changes, never at install or run time:

    python -m venv /tmp/meshtool && /tmp/meshtool/bin/pip install trimesh pycollada fast-simplification
    /tmp/meshtool/bin/python tools/baxter_description.py STOCK_baxter_description_DIR
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[1] / "pipeline" / "robot" / "baxter_description"
PACKAGE_URI = "package://example-robot-data/robots/baxter_description/"
KEEP = 0.12  # of a part's triangles; at 0.12 the arm's silhouette and colour seams hold
MIN_FACES = 200  # small parts (finger tips) are left with at least this many
MAX_FACES = 1500  # and large ones (the pedestal, the torso, a shoulder) with at most this many
GHOST_RGBA = (255, 140, 0, 110)


def visual_meshes(urdf: str, prefix: str = "") -> list[str]:
    """The package-relative COLLADA paths of the visual meshes of the URDF's links whose
    names start with ``prefix`` (the ghost is the right arm's links)."""
    used = set()
    for link in ET.fromstring(urdf).iterfind("link"):
        if link.get("name", "").startswith(prefix):
            for mesh in link.iterfind("visual/geometry/mesh"):
                used.add(mesh.get("filename", "").removeprefix(PACKAGE_URI))
    return sorted(used)


def part_colour(geom: trimesh.Trimesh) -> np.ndarray:
    """A part's one RGBA colour (the stock meshes are flat-coloured per part)."""
    material = getattr(geom.visual, "material", None)
    if material is not None:
        return np.asarray(material.main_color, np.uint8)
    colours, counts = np.unique(geom.visual.face_colors, axis=0, return_counts=True)
    return colours[np.argmax(counts)]


def decimated(geom: trimesh.Trimesh, rgba: np.ndarray) -> trimesh.Trimesh:
    faces = min(max(int(len(geom.faces) * KEEP), min(MIN_FACES, len(geom.faces))), MAX_FACES)
    out = geom.simplify_quadric_decimation(face_count=faces) if faces < len(geom.faces) else geom.copy()
    out.visual = trimesh.visual.ColorVisuals(out, face_colors=np.tile(rgba, (len(out.faces), 1)))
    return out


def convert(src: Path, dst: Path, ghost: bool) -> int:
    """``src`` (COLLADA) as a decimated GLB at ``dst``; the triangles written."""
    scene = trimesh.load(src, force="scene")
    out = trimesh.Scene()
    for name, geom in scene.geometry.items():
        rgba = np.array(GHOST_RGBA, np.uint8) if ghost else part_colour(geom)
        for node in scene.graph.geometry_nodes[name]:
            out.add_geometry(decimated(geom, rgba), node_name=node, transform=scene.graph.get(node)[0])
    dst.parent.mkdir(parents=True, exist_ok=True)
    out.export(dst, file_type="glb")
    return sum(len(g.faces) for g in out.geometry.values())


def main(stock: Path) -> None:
    urdf = (stock / "urdf" / "baxter.urdf").read_text()
    shutil.rmtree(OUT, ignore_errors=True)
    (OUT / "urdf").mkdir(parents=True)
    (OUT / "urdf" / "baxter.urdf").write_text(urdf)
    shutil.copyfile(stock / "LICENSE", OUT / "LICENSE")
    for rel in visual_meshes(urdf):
        print(f"{rel}: {convert(stock / rel, OUT / Path(rel).with_suffix('.glb'), ghost=False)} triangles")
    for rel in visual_meshes(urdf, "right_"):
        convert(stock / rel, OUT / "ghost" / Path(rel).with_suffix(".glb"), ghost=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
