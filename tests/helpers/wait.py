"""Waiting on a condition, never on a fixed delay: CI machines are shared, and a real component
(a viewer rendering on the CPU, a worker process starting) answers when it can. The bounds are
generous; they only turn a hang into a failure."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_for(pred: Callable[[], object], timeout: float = 120.0, what: str = "condition", poll_s: float = 0.05) -> None:
    """Return once ``pred()`` is true; ``AssertionError`` naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(poll_s)


def retried(call: Callable[[], T], timeout: float = 300.0, what: str = "call", poll_s: float = 1.0) -> T:
    """``call()``'s value, calling again while it raises (a component's own deadline expiring
    under load) until ``timeout`` seconds have passed; then its last error, naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return call()
        except Exception as err:
            if time.monotonic() > deadline:
                raise AssertionError(f"{what} kept failing for {timeout:g} s: {err}") from err
            time.sleep(poll_s)
