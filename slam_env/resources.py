"""The memory budget: what the machine has available (:func:`available_memory`) and the one
check that refuses work whose estimated memory does not fit (:func:`require`), before it is
allocated. The estimates come from the work's sizes (steps, detection slots, particles x
landmark capacity, recording rows), each made where those sizes are known: the dataset
recorder and importers, the experiments, the viewer.

Available memory is the smallest of: ``MemAvailable`` in ``/proc/meminfo``; the room left under
the memory limit of this process's cgroup (v2 ``memory.max``, v1 ``memory.limit_in_bytes``, of
its own cgroup and every ancestor that sets one: the limit minus the usage, reclaimable page
cache not counted as used); and ``SLAM_ENV_MEMORY_LIMIT`` (bytes, or a number with a K, M, G or
T suffix, powers of 1024), a budget a user or a test sets. Where none can be read (not Linux),
nothing is refused.

Estimates are meant to refuse what cannot fit (a billion particles, a billion steps), not to
budget tightly: they are measured peaks (``tracemalloc``) of the real code on the shipped
scenarios, rounded up.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

from slam_env.errors import ResourceLimitError

LIMIT_VARIABLE = "SLAM_ENV_MEMORY_LIMIT"
MEMINFO = Path("/proc/meminfo")
CGROUP_MOUNT = Path("/sys/fs/cgroup")
PROC_CGROUP = Path("/proc/self/cgroup")
UNLIMITED = 1 << 60
"""Limits at or above this many bytes mean none (cgroup v1 writes ``2^63 - page size``)."""

_UNITS = ("B", "kB", "MB", "GB", "TB")
_SUFFIXES = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_SIZE = re.compile(r"\s*(\d+(?:\.\d*)?)\s*([KMGT]?)i?B?\s*", re.IGNORECASE)


@dataclass(frozen=True)
class Available:
    """Memory this process may still allocate: ``bytes`` and where that figure comes from."""

    bytes: int
    source: str


def available_memory() -> Available | None:
    """The smallest of the figures the module docstring lists, or None where none is known.

    Raises:
        ResourceLimitError: ``SLAM_ENV_MEMORY_LIMIT`` is set but is no size.
    """
    candidates = [
        figure
        for figure in (_user_limit(), _meminfo_available(), *_cgroup_room())
        if figure is not None
    ]
    return min(candidates, key=lambda figure: figure.bytes, default=None)


def require(estimate: int, what: str, *, advice: str = "make it smaller") -> None:
    """Refuse ``what`` (a phrase: "recording 10,000,000 steps of gutmann") if its estimated
    peak memory ``estimate`` [bytes] exceeds :func:`available_memory`.

    Raises:
        ResourceLimitError: naming ``what``, the estimate and what is available (and where
            that figure comes from), then ``advice``.
    """
    available = available_memory()
    if available is None or estimate <= available.bytes:
        return
    raise ResourceLimitError(
        f"{what} needs about {format_bytes(estimate)} of memory, more than the "
        f"{format_bytes(available.bytes)} available ({available.source}); {advice}"
    )


def format_bytes(count: float) -> str:
    """``count`` bytes for people: ``512 B``, ``3.2 MB``, ``1.5 TB`` (powers of 1000)."""
    exponent = min(len(_UNITS) - 1, int(math.log10(max(count, 1.0))) // 3)
    if exponent == 0:
        return f"{count:.0f} B"
    value = count / 1000**exponent
    return f"{value:.3g} {_UNITS[exponent]}" if value < 1000 else f"{value:,.0f} {_UNITS[exponent]}"


def parse_size(text: str) -> int:
    """A size such as ``1500000000``, ``512M``, ``2G`` or ``1.5GiB`` in bytes (suffixes are
    powers of 1024)."""
    match = _SIZE.fullmatch(text)
    if match is None:
        raise ValueError(f"expected a size in bytes, optionally with K, M, G or T, got {text!r}")
    number, suffix = match.groups()
    return int(float(number) * _SUFFIXES[suffix.upper()])


# ------------------------------------------------------------------------------ the figures


def _user_limit() -> Available | None:
    text = os.environ.get(LIMIT_VARIABLE)
    if not text:
        return None
    try:
        return Available(parse_size(text), f"the limit {LIMIT_VARIABLE}={text}")
    except ValueError as error:
        raise ResourceLimitError(f"{LIMIT_VARIABLE}: {error}") from None


def _meminfo_available() -> Available | None:
    fields = _key_values(MEMINFO)
    if "MemAvailable" not in fields:
        return None
    return Available(fields["MemAvailable"] * 1024, f"MemAvailable in {MEMINFO}")


def _cgroup_room() -> list[Available]:
    """The room under the memory limit of each cgroup of this process that sets one."""
    try:
        membership = PROC_CGROUP.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError:
        return []
    rooms = []
    for line in membership:
        _hierarchy, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        if controllers == "":  # cgroup v2
            files = (CGROUP_MOUNT, "memory.max", "memory.current", "inactive_file")
        elif "memory" in controllers.split(","):  # cgroup v1
            files = (
                CGROUP_MOUNT / "memory",
                "memory.limit_in_bytes",
                "memory.usage_in_bytes",
                "total_inactive_file",
            )
        else:
            continue
        rooms.extend(_room_in(Path(path.strip() or "/"), *files))
    return rooms


def _room_in(
    path: Path, mount: Path, limit_file: str, usage_file: str, cache_key: str
) -> list[Available]:
    """Limit minus usage (less reclaimable cache) of the cgroup at ``path`` below ``mount``
    and of its ancestors, those that exist there and set a limit. (In a container the mount
    often shows the container's own cgroup at its root, so the root is looked at too.)"""
    rooms = []
    for ancestor in (path, *path.parents):
        directory = mount / ancestor.relative_to(ancestor.anchor)
        limit = _number(directory / limit_file)
        if limit is None or limit >= UNLIMITED:
            continue
        usage = _number(directory / usage_file) or 0
        cache = _key_values(directory / "memory.stat").get(cache_key, 0)
        room = max(0, limit - max(0, usage - cache))
        rooms.append(Available(room, f"the memory limit of cgroup {directory}"))
    return rooms


def _number(path: Path) -> int | None:
    """The integer in a one-value file (``max`` and unreadable files are None)."""
    try:
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


def _key_values(path: Path) -> dict[str, int]:
    """``key value`` or ``key: value [kB]`` lines as integers (unreadable: empty)."""
    try:
        lines = path.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError:
        return {}
    values = {}
    for line in lines:
        parts = line.replace(":", " ").split()
        if len(parts) >= 2 and parts[1].isdigit():
            values[parts[0]] = int(parts[1])
    return values
