"""MkDocs hook: let mkdocstrings read the package as it is installed, from the source folders.

Griffe, which mkdocstrings uses to read the source without importing it, finds a package by its
folder names, which ``pyproject.toml``'s ``package-dir`` mapping does not follow. At every build
this hook lays the package out in a temporary folder (``tools/namespace.py``, as the type
checker and the import contracts see it) and puts that folder first in the Python handler's
``paths``. Nothing is imported and nothing in the repository is written.
"""

from __future__ import annotations

import atexit
import importlib.util
import shutil
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority


def _namespace_tool(root: Path):
    spec = importlib.util.spec_from_file_location("demoreel_namespace_tool", root / "tools" / "namespace.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@event_priority(100)  # before mkdocstrings' on_config, which makes the handlers
def on_config(config):
    root = Path(config.config_file_path).parent
    tool = _namespace_tool(root)
    mapping = tool.package_dirs(root)
    if not mapping:
        return config
    stage = Path(tempfile.mkdtemp(prefix="demoreel-docs-"))
    atexit.register(shutil.rmtree, stage, ignore_errors=True)
    tool.stage_package(root, mapping, stage)
    python = config.plugins["mkdocstrings"].config.handlers.setdefault("python", {})
    python["paths"] = [str(stage), *python.get("paths", [])]
    return config
