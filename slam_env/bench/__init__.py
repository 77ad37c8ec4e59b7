"""Benchmarks that print figures (``slam-env bench NAME``). Each benchmark module exposes
``run(quick: bool) -> Iterator[Figure]``; figures are printed as they are measured.

Speed targets are checked here, never in timed tests, which are flaky on shared machines.
``slam-env bench --json`` writes each figure as ``{"benchmark", "value", "unit"}`` plus
:func:`context`: whether it was a ``--quick`` run, the software versions and the machine.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import platform
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

from slam_env._about import __version__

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


MEASURED_SOFTWARE = ("numpy", "scipy", "numba", "pymunk", "gymnasium", "rerun-sdk")
"""The distributions whose versions a figure depends on (read from their metadata, so that
nothing heavy is imported for it)."""


def context(*, quick: bool) -> dict[str, Any]:
    """What a figure was measured with: ``quick``, ``versions`` (slam-env, Python and
    :data:`MEASURED_SOFTWARE`; None where one is not installed) and ``machine`` (system,
    architecture, CPU model, CPUs this process may use, total memory [bytes] and the 1-minute
    load average when the benchmarks started)."""
    versions: dict[str, str | None] = {"slam-env": __version__, "python": platform.python_version()}
    for name in MEASURED_SOFTWARE:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return {"quick": quick, "versions": versions, "machine": _machine()}


def _machine() -> dict[str, Any]:
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count()
    return {
        "system": platform.system(),
        "architecture": platform.machine(),
        "cpu": _cpu_model() or platform.processor() or None,
        "cpus": cpus,
        "memory_bytes": _total_memory(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def _cpu_model() -> str | None:
    """The CPU's model name from /proc/cpuinfo (Linux), or None."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as cpuinfo:
            for line in cpuinfo:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    return value.strip()
    except OSError:
        pass
    return None


def _total_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def run(name: str, *, quick: bool = False) -> Iterator[Figure]:
    """Run benchmark ``name`` (a key of ``BENCHMARKS``), yielding its figures."""
    module = importlib.import_module(BENCHMARKS[name])
    yield from module.run(quick=quick)
