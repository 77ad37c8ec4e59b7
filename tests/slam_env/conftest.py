"""Fixtures of the experiment tests: one small Dask cluster shared by every test that needs it."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def dask_cluster():
    """A 2-worker ``distributed.LocalCluster`` (worker processes, one thread each, no
    dashboard); its scheduler runs in this process. Skips where distributed is absent.

    Per module, not per session: the scheduler's event-loop thread would otherwise live on
    through every later test, and a garbage collection run from that thread can free pymunk
    objects while the main thread is inside Chipmunk (pymunk issue #209), which aborts."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        yield cluster
