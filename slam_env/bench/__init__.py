"""Benchmarks that print figures (``slam-env bench NAME``). Each benchmark module exposes
``run(quick: bool) -> Iterator[Figure]``; figures are printed as they are measured.

Speed targets are checked here, never in timed tests, which are flaky on shared machines.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import asdict, dataclass

BENCHMARKS = {
    "sim": "slam_env.bench.sim",
    "estimators": "slam_env.bench.estimators",
    "runner": "slam_env.bench.runner",
    "rerun": "slam_env.bench.rerun",
    "active": "slam_env.bench.active",
}


@dataclass(frozen=True)
class Figure:
    """One measured figure: ``{"benchmark", "value", "unit"}`` in the ``--json`` output."""

    benchmark: str
    value: float
    unit: str

    def as_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return f"{self.benchmark:<60} {self.value:>14.4g} {self.unit}"


def run(name: str, *, quick: bool = False) -> Iterator[Figure]:
    """Run benchmark ``name`` (a key of ``BENCHMARKS``), yielding its figures."""
    module = importlib.import_module(BENCHMARKS[name])
    yield from module.run(quick=quick)
