"""The thesis's experiments of a derived file, kept between reports and ``demoreel experiments``.

Planning every experiment of a take (about 250 queries, one batched IK solve) costs a few
seconds of CPU; a report of one take, and the command, would pay them on every run. Their
result is a function of the derived file's bytes (its models, poses and the provenance's
config) and of the code that plans, so it is kept under that key in the user's cache
(``~/.cache/demoreel/experiments/`` unless ``DEMOREEL_CACHE`` or ``XDG_CACHE_HOME`` say
otherwise), one JSON file per derived file, written under a temporary name and renamed. A
cache file that does not read back as a report is ignored and written again; the folder keeps
the :data:`KEEP` most recently used.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.provenance import code_version
from demoreel.pipeline.dmp.experiments import ExperimentsReport, run_experiments
from demoreel.schemas.atomic import written_atomically
from demoreel.schemas.errors import untrusted_json

KEEP = 256  # cached experiments kept, the most recently used
_MAX_BYTES = 16 << 20  # a cache file larger than this is not ours to parse


def cache_root() -> Path:
    """Where demoreel keeps what it can make again (never inside the repository)."""
    if os.environ.get("DEMOREEL_CACHE"):
        return Path(os.environ["DEMOREEL_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "demoreel"


def cache_path(derived_path: Path) -> Path:
    """The cache file of a derived file's experiments: its bytes' sha256 and the code version."""
    h = hashlib.sha256(code_version().encode() + b"\0")
    with open(derived_path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return cache_root() / "experiments" / f"{h.hexdigest()[:40]}.json"


def _read(path: Path) -> ExperimentsReport | None:
    try:
        if path.stat().st_size > _MAX_BYTES:
            return None
        report = ExperimentsReport.from_json(untrusted_json(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # used: the pruning keeps it
    return report


def _write(path: Path, report: ExperimentsReport) -> None:
    """Keep ``report`` at ``path``; a cache that cannot be written is no error, only slower."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # another report may have cached the same experiments meanwhile: equal, so replaced
        with written_atomically(path, replace=True) as tmp, open(tmp, "w", encoding="utf-8") as f:
            json.dump(report.to_json(), f, allow_nan=False)
        entries = sorted(path.parent.glob("*.json"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
        for old in entries[KEEP:]:
            old.unlink(missing_ok=True)
    except OSError:
        pass


def experiments_of(derived: Derived, config: PipelineConfig) -> ExperimentsReport:
    """:func:`~demoreel.pipeline.dmp.experiments.run_experiments` of a derived file read from
    ``derived.path``, from the cache when it has them (``ValueError`` as the function raises).
    ``config`` must be the one the file's provenance records, a function of its bytes like
    everything else the result depends on."""
    path = cache_path(Path(derived.path)) if derived.path else None
    cached = _read(path) if path is not None else None
    if cached is not None:
        return cached
    report = run_experiments(derived, config)
    if path is not None:
        _write(path, report)
    return report
