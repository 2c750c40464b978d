"""Provenance of a derived file: which take bytes, config and code made it.

The ``provenance`` metadata record (docs/formats/derived.md): ``config`` (canonical
JSON), ``config_sha256``, ``code_version``, ``input``, ``input_sha256``, ``made_at``. A derived
file is up to date when all three digests match.
"""

from __future__ import annotations

import datetime as dt
import functools
import hashlib
from pathlib import Path

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.file import read_provenance
from demoreel.schemas.errors import InputError, untrusted_json
from demoreel.schemas.take import sha256_file
from demoreel.schemas.version import __version__

# The sources whose every byte goes into the code version: a change to a stage, a codec or a
# message definition makes older derived files out of date.
_SOURCES = (("pipeline", "**/*.py"), ("schemas", "*.py"), ("schemas/msg", "*.msg"))


@functools.cache
def code_version() -> str:
    """The package version plus a digest of the sources that make derived files."""
    root = Path(__file__).resolve().parents[2]  # the folder holding pipeline/ and schemas/
    h = hashlib.sha256()
    for sub, pattern in _SOURCES:
        base = root / sub
        for p in sorted(base.glob(pattern)):
            h.update(p.relative_to(base).as_posix().encode() + b"\0" + p.read_bytes())
    return f"{__version__}+src.{h.hexdigest()[:12]}"


def provenance(config: PipelineConfig, take_path: Path, take_sha256: str) -> dict[str, str]:
    """The ``provenance`` metadata record of a derived file made now from ``take_path``."""
    return {
        "config": config.to_json(),
        "config_sha256": config.sha256(),
        "code_version": code_version(),
        "input": Path(take_path).name,
        "input_sha256": take_sha256,
        "made_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def is_up_to_date(
    take: str | Path, derived: str | Path, config: PipelineConfig, take_sha256: str | None = None
) -> bool:
    """Whether ``derived`` was made from exactly this take's bytes, this config and this code
    (``take_sha256``: the take's digest, if the caller has it already)."""
    derived = Path(derived)
    if not derived.is_file():
        return False
    try:
        prov = read_provenance(derived)
    except InputError:
        return False
    return (
        prov.get("config_sha256") == config.sha256()
        and prov.get("code_version") == code_version()
        and prov.get("input_sha256") == (take_sha256 or sha256_file(take))
    )


def provenance_config(derived: Derived) -> dict:
    """The stage config recorded in the provenance, parsed (``{}`` without one); ``InputError``
    naming the file when it is not a JSON object (a file someone else wrote is untrusted)."""
    try:
        data = untrusted_json(derived.provenance.get("config", "{}"))
    except ValueError as err:
        raise InputError(derived.path or "", "provenance", f"config is not JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputError(derived.path or "", "provenance", "config is not a JSON object")
    return data
