"""Fixtures shared across the test packages."""

from __future__ import annotations

import os

import pytest

# pymavlink picks its wire protocol when mavutil is first imported: set MAVLink 2 here, before any test
# module imports it, so the order tests run in cannot give one module a MAVLink 1 mavutil.
os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture(scope="session")
def local_cluster():
    """A Dask LocalCluster of 2 worker processes of 1 thread each (as the README tells a cluster to run),
    started once per session; skipped where Dask is not installed."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as c:
        yield c
