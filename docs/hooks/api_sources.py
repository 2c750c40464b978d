"""MkDocs hook: let mkdocstrings read the package as it is installed, from the source folders.

``pyproject.toml`` maps the repository's folders onto one package (``[tool.setuptools.package-dir]``:
``schemas/`` is ``demoreel.schemas``, ``pipeline/`` is ``demoreel.pipeline``, ...). Griffe, which
mkdocstrings uses to read the source without importing it, finds a package by its folder
names. So at every build this hook lays the package out in a temporary folder, one symbolic
link per file or folder of the mapping, and puts that folder first in the Python handler's
``paths``. Nothing is imported and nothing in the repository is written. Without a
``package-dir`` table the handler keeps its own ``paths``.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import tomllib
from pathlib import Path

from mkdocs.plugins import event_priority

SKIP = {"__pycache__"}


def _link_entries(src: Path, dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for entry in sorted(src.iterdir()):
        if entry.name not in SKIP and not entry.name.endswith(".egg-info"):
            (dest / entry.name).symlink_to(entry.resolve())


def stage_package(root: Path, mapping: dict[str, str], stage: Path) -> None:
    """Lay out the packages of ``mapping`` (name -> folder relative to ``root``) under ``stage``."""
    for name in sorted(mapping, key=lambda n: n.count(".")):  # parents before children
        dest = stage.joinpath(*name.split("."))
        if dest.is_symlink():  # linked by its parent package: replace the link by a folder
            dest.unlink()
        _link_entries(root / mapping[name], dest)


@event_priority(100)  # before mkdocstrings' on_config, which makes the handlers
def on_config(config):
    root = Path(config.config_file_path).parent
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file():
        return config
    mapping = tomllib.loads(pyproject.read_text())["tool"].get("setuptools", {}).get("package-dir", {})
    if not mapping:
        return config
    stage = Path(tempfile.mkdtemp(prefix="demoreel-docs-"))
    atexit.register(shutil.rmtree, stage, ignore_errors=True)
    stage_package(root, mapping, stage)
    python = config.plugins["mkdocstrings"].config.handlers.setdefault("python", {})
    python["paths"] = [str(stage), *python.get("paths", [])]
    return config
