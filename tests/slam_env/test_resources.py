"""The memory budget: what is available (MemAvailable, cgroup v2 and v1 limits, the user's
limit, whichever is smallest) and the refusal of work estimated not to fit, before it
allocates."""

from __future__ import annotations

import pytest

from slam_env import resources
from slam_env.errors import ResourceLimitError

GIB = 1 << 30


@pytest.fixture
def machine(tmp_path, monkeypatch):
    """A fake /proc and /sys/fs/cgroup under ``tmp_path``: ``meminfo`` (kB), and per cgroup
    directory its files."""
    monkeypatch.delenv(resources.LIMIT_VARIABLE, raising=False)
    proc_cgroup = tmp_path / "proc_cgroup"
    meminfo = tmp_path / "meminfo"
    mount = tmp_path / "cgroup"
    monkeypatch.setattr(resources, "MEMINFO", meminfo)
    monkeypatch.setattr(resources, "PROC_CGROUP", proc_cgroup)
    monkeypatch.setattr(resources, "CGROUP_MOUNT", mount)

    def build(available_kb: int, membership: str = "", cgroups: dict | None = None) -> None:
        meminfo.write_text(f"MemTotal: 99999999 kB\nMemAvailable: {available_kb} kB\n")
        proc_cgroup.write_text(membership)
        for directory, contents in (cgroups or {}).items():
            (mount / directory).mkdir(parents=True, exist_ok=True)
            for name, text in contents.items():
                (mount / directory / name).write_text(text)

    return build


def test_meminfo_alone_gives_mem_available(machine):
    machine(8 * 1024 * 1024, "0::/\n")
    available = resources.available_memory()
    assert available.bytes == 8 * GIB and "MemAvailable" in available.source


def test_a_cgroup_v2_limit_below_mem_available_wins(machine):
    cgroups = {
        "user.slice/job": {
            "memory.max": f"{2 * GIB}\n",
            "memory.current": f"{GIB}\n",
            "memory.stat": f"anon 1\ninactive_file {GIB // 2}\n",
        },
        "user.slice": {"memory.max": "max\n"},
    }
    machine(8 * 1024 * 1024, "0::/user.slice/job\n", cgroups)
    available = resources.available_memory()
    assert available.bytes == 2 * GIB - GIB // 2  # the limit less the usage but the cache
    assert "user.slice/job" in available.source


def test_a_cgroup_v1_limit_of_an_ancestor_counts_and_unlimited_is_none(machine):
    cgroups = {
        "memory": {"memory.limit_in_bytes": f"{GIB}\n", "memory.usage_in_bytes": "0\n"},
        "memory/docker/abc": {"memory.limit_in_bytes": "9223372036854771712\n"},
    }
    machine(8 * 1024 * 1024, "4:memory:/docker/abc\n2:cpu,cpuacct:/docker/abc\n", cgroups)
    assert resources.available_memory().bytes == GIB


def test_the_user_limit_and_a_bad_one(machine, monkeypatch):
    machine(8 * 1024 * 1024)
    monkeypatch.setenv(resources.LIMIT_VARIABLE, "512M")
    assert resources.available_memory() == resources.Available(
        512 << 20, f"the limit {resources.LIMIT_VARIABLE}=512M"
    )
    monkeypatch.setenv(resources.LIMIT_VARIABLE, "lots")
    with pytest.raises(ResourceLimitError, match=f"{resources.LIMIT_VARIABLE}: expected a size"):
        resources.available_memory()


def test_nothing_known_refuses_nothing(machine, tmp_path, monkeypatch):
    monkeypatch.setattr(resources, "MEMINFO", tmp_path / "missing")
    monkeypatch.setattr(resources, "PROC_CGROUP", tmp_path / "missing")
    assert resources.available_memory() is None
    resources.require(10**18, "anything")


def test_require_refuses_above_what_is_available_with_both_figures(machine):
    machine(1024 * 1024)  # 1 GiB
    resources.require(GIB, "exactly what there is")
    with pytest.raises(ResourceLimitError) as caught:
        resources.require(4_700_000_000_000, "running fastslam2", advice="use fewer particles")
    message = str(caught.value)
    assert message.startswith("running fastslam2 needs about 4.7 TB of memory, more than the")
    assert "1.07 GB available (MemAvailable in" in message
    assert message.endswith("; use fewer particles")
    assert isinstance(caught.value, MemoryError)


def test_sizes_are_formatted_and_parsed():
    assert resources.format_bytes(512) == "512 B"
    assert resources.format_bytes(12_345_678) == "12.3 MB"
    assert resources.format_bytes(4.7e15) == "4,700 TB"
    assert resources.parse_size("100") == 100
    assert resources.parse_size("1.5GiB") == 3 * GIB // 2
    assert resources.parse_size("2k") == 2048
    with pytest.raises(ValueError):
        resources.parse_size("-1M")
