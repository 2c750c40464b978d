"""The wheel installs one top-level package, ``demoreel``, with its data files."""

import shutil
import subprocess
import sys
import zipfile

from helpers.cli import ROOT

FOLDERS = ("schemas", "recorder", "pipeline", "replay")  # installed as demoreel.<folder>


def test_wheel_holds_only_the_demoreel_namespace_with_msg_files_and_presets(tmp_path):
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:  # a copy, so the build's own folders never land in the checkout
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, src / rel)
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(src)],
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("demoreel-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert top == {"demoreel"}
    info = next(n for n in names if n.endswith(".dist-info/top_level.txt"))
    assert zipfile.ZipFile(wheel).read(info).decode().split() == ["demoreel"]
    # every module of every folder, so a subpackage missing from pyproject's list cannot hide
    sources = {f"demoreel/{rel}" for rel in files if rel.endswith(".py") and rel.split("/")[0] in FOLDERS}
    sources |= {rel for rel in files if rel.startswith("demoreel/") and rel.endswith(".py")}
    assert sources <= set(names), sorted(sources - set(names))
    assets = {n.rsplit("/", 1)[1] for n in names if n.startswith("demoreel/replay/report/assets/")}
    assert {"plotly-cartesian.min.js", "report.css", "report.js"} <= assets
    msgs = {n.rsplit("/", 1)[1] for n in names if n.startswith("demoreel/schemas/msg/")}
    assert msgs == {p.name for p in (ROOT / "schemas" / "msg").glob("*.msg")} and "SkeletonFrame.msg" in msgs
    presets = {n.rsplit("/", 1)[1] for n in names if n.startswith("demoreel/pipeline/presets/")}
    assert presets == {"pick-place.toml", "pour.toml"}
    # Baxter's description ships with its licence: the URDF and the meshes it names, as GLB
    baxter = "demoreel/pipeline/robot/baxter_description/"
    assert {baxter + "LICENSE", baxter + "urdf/baxter.urdf"} <= set(names)
    shipped = {n.removeprefix(baxter) for n in names if n.startswith(baxter) and n.endswith(".glb")}
    assert {"meshes/upper_shoulder/S0.glb", "ghost/meshes/wrist/W2.glb"} <= shipped
