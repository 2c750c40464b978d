"""Fixtures; the helpers behind them (and the ones tests import) are in ``helpers.py``."""

from pathlib import Path

import pytest
from helpers import ARTIFACTS, run_cli


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for files a person may want to look at after the run (screenshots, reports)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
