"""Run a tool over the package as it is installed, from the source folders.

``pyproject.toml`` maps the repository's folders onto one package
(``[tool.setuptools.package-dir]``: ``schemas/`` is ``demoreel.schemas``, ``pipeline/`` is
``demoreel.pipeline``, ...). Tools that find a package by its folder names (mypy, import-linter,
griffe for the API docs) cannot follow that mapping, so this lays the package out in a temporary
folder, one symbolic link per file or folder of the mapping (and ``pyproject.toml``), and runs the
tool there, that folder first on ``PYTHONPATH`` and ``MYPYPATH``; the tool's output names the
repository's files again.
Nothing is imported and nothing in the repository is written.

    python tools/namespace.py lint-imports
    python tools/namespace.py mypy -p demoreel
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKIP = {"__pycache__"}


def package_dirs(root: Path = ROOT) -> dict[str, str]:
    """The ``package-dir`` mapping of ``root/pyproject.toml``: package name -> folder."""
    return tomllib.loads((root / "pyproject.toml").read_text())["tool"].get("setuptools", {}).get("package-dir", {})


def stage_package(root: Path, mapping: dict[str, str], stage: Path) -> None:
    """Lay out the packages of ``mapping`` (name -> folder relative to ``root``) under ``stage``."""
    for name in sorted(mapping, key=lambda n: n.count(".")):  # parents before children
        dest = stage.joinpath(*name.split("."))
        if dest.is_symlink():  # linked by its parent package: replace the link by a folder
            dest.unlink()
        dest.mkdir(parents=True, exist_ok=True)
        for entry in sorted((root / mapping[name]).iterdir()):
            if entry.name not in SKIP and not entry.name.endswith(".egg-info"):
                (dest / entry.name).symlink_to(entry.resolve())


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    mapping = package_dirs()
    stage = Path(tempfile.mkdtemp(prefix="demoreel-ns-"))
    try:
        stage_package(ROOT, mapping, stage)
        # run there (import-linter puts the working folder first on the path), with the config
        (stage / "pyproject.toml").symlink_to(ROOT / "pyproject.toml")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(stage), os.environ.get("PYTHONPATH")]))}
        env["MYPYPATH"] = str(stage)
        tool = shutil.which(argv[0], path=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
        proc = subprocess.run([tool or argv[0], *argv[1:]], cwd=stage, env=env, capture_output=True, text=True)
        # the staged paths back to the repository's: longest package first
        for name in sorted(mapping, key=len, reverse=True):
            staged = str(stage.joinpath(*name.split("."))) + os.sep
            proc.stdout = proc.stdout.replace(staged, mapping[name].rstrip("/") + os.sep)
        sys.stdout.write(proc.stdout.replace(str(stage) + os.sep, ""))
        sys.stderr.write(proc.stderr)
        return proc.returncode
    finally:
        shutil.rmtree(stage, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
