"""Fixtures of the experiment tests: one small Dask cluster shared by every test that needs it."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def dask_cluster():
    """A 2-worker ``distributed.LocalCluster`` (worker processes, one thread each, no
    dashboard); its scheduler runs in this process. Skips where distributed is absent."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        yield cluster
