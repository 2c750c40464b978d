"""Option types every ``demoreel`` subcommand shares: numbers that are finite and in range,
network addresses. A bad value is click's usage error (one ``demoreel:`` line, exit 2)."""

from __future__ import annotations

import math

import click


class Bounded(click.ParamType):
    """A finite number in ``[lo, hi]`` (``lo_open``: excluding ``lo``); ``kind`` float or int."""

    def __init__(self, lo: float, hi: float, *, kind: type = float, lo_open: bool = False) -> None:
        self.lo, self.hi, self.kind, self.lo_open = lo, hi, kind, lo_open
        self.name = "integer" if kind is int else "number"

    def convert(self, value, param, ctx):
        if isinstance(value, self.kind) and not isinstance(value, bool):
            x = value
        else:
            try:
                x = self.kind(str(value).strip())
            except ValueError:
                self.fail(f"{value!r} is not a {self.name}", param, ctx)
        if isinstance(x, float) and not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        low_ok = x > self.lo if self.lo_open else x >= self.lo
        if not (low_ok and x <= self.hi):
            self.fail(f"{value!r} is not in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]", param, ctx)
        return x


class Address(click.ParamType):
    """``HOST:PORT`` (IPv6 hosts in brackets) -> ``(host, port)``; port 0 only where ``any_port``."""

    name = "HOST:PORT"

    def __init__(self, *, any_port: bool = False) -> None:
        self.any_port = any_port

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        host, sep, port = str(value).rpartition(":")
        lowest = 0 if self.any_port else 1
        if not sep or not host or not port.isdigit() or not lowest <= int(port) <= 65535:
            self.fail(f"{value!r} is not HOST:PORT (port {lowest}-65535)", param, ctx)
        return host.strip("[]"), int(port)
