"""Fixtures and the hypothesis profiles; the helpers behind them (and the ones tests import)
are in ``helpers.py``.

Profiles (``DEMOREEL_FUZZ=NAME``): ``ci``, the default, runs every property test with fixed
seeds (``derandomize``) and the examples each test asks for, so CI sees the same cases every
run; ``long`` runs 40 times as many with fresh random seeds and keeps failures in
``.hypothesis/`` to replay (docs/development.md)."""

import os
from pathlib import Path

import pytest
from helpers.cli import ARTIFACTS, run_cli
from helpers.fuzz import FUZZ_PROFILE
from hypothesis import HealthCheck, settings

_SLOW_OK = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture]
settings.register_profile("ci", derandomize=True, database=None, deadline=None, suppress_health_check=_SLOW_OK)
settings.register_profile("long", deadline=None, suppress_health_check=_SLOW_OK, print_blob=True)
if FUZZ_PROFILE not in ("ci", "long"):
    raise pytest.UsageError(f"DEMOREEL_FUZZ={os.environ['DEMOREEL_FUZZ']!r}: use ci or long")
settings.load_profile(FUZZ_PROFILE)


@pytest.fixture(scope="session", autouse=True)
def own_cache(tmp_path_factory):
    """Every test, and every command a test runs, keeps what demoreel caches (the experiments
    of derived files) in a folder of the session's, not in the user's ``~/.cache``."""
    os.environ["DEMOREEL_CACHE"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for files a person may want to look at after the run (screenshots, reports)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


@pytest.fixture(scope="session")
def processed(tmp_path_factory) -> tuple[Path, Path]:
    """A synthetic take and its derived file made by every stage (cleaning, IK, the DMP and its
    plans with their paths): the real files the fuzz tests break."""
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.runner import process_takes
    from demoreel.recorder.synthetic import write_synthetic

    take = write_synthetic(tmp_path_factory.mktemp("processed") / "pick.mcap", "pick-place", seed=0, duration_s=6)
    (result,) = process_takes([take], load_config(preset="pick-place"))
    return take, result.derived
