"""Slow: a Monte Carlo on a Dask LocalCluster of 2 worker processes writes the same bytes as on the
local pool (table, Parquet tables, tracks), and completes with the same numbers when a worker is
killed in the middle of a run."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from tests.flightsim.helpers import flat_toml, write_plan

OUTPUTS = ("monte_carlo.csv", "monte_carlo.parquet", "monte_carlo_tracks.parquet")


def _folder(tmp_path):
    text = flat_toml(2, spacing_m=8000.0).replace(
        "[flight]", "[flight]\nforecast_error_speed_mps = 2.0\nforecast_error_dir_deg = 20.0"
    )
    return write_plan(tmp_path, "flat2", text)


def _outputs(d) -> dict[str, bytes]:
    return {n: (d / n).read_bytes() for n in OUTPUTS}


@pytest.mark.slow
def test_a_local_cluster_monte_carlo_writes_the_local_pools_bytes(tmp_path, local_cluster):
    from flightsim.fly import fly_plan_dir

    d = _folder(tmp_path)
    local = fly_plan_dir(d, progress=False, seed=4, runs=3, loiter_check_s=0.0)
    on_pool = _outputs(d)
    dask = fly_plan_dir(
        d, progress=False, seed=4, runs=3, loiter_check_s=0.0, scheduler=local_cluster.scheduler_address
    )
    assert _outputs(d) == on_pool
    assert dask.monte_carlo == local.monte_carlo and len(dask.runs) == 3


@pytest.mark.slow
def test_a_local_cluster_monte_carlo_survives_a_killed_worker(tmp_path, local_cluster):
    from distributed import Client

    from flightsim.fly import fly_plan_dir

    d = _folder(tmp_path)
    fly_plan_dir(d, progress=False, seed=4, runs=3, loiter_check_s=0.0)
    whole = _outputs(d)
    with Client(local_cluster.scheduler_address, set_as_default=False) as client:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one_busy_worker():
            deadline = time.monotonic() + 120.0
            while time.monotonic() < deadline and not killed:
                busy = [w for w, tasks in client.processing().items() if tasks]
                if busy:
                    time.sleep(2.0)  # in the middle of its run
                    pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                time.sleep(0.1)

        t = threading.Thread(target=kill_one_busy_worker)
        t.start()
        fly_plan_dir(d, progress=False, seed=4, runs=3, loiter_check_s=0.0, scheduler=local_cluster.scheduler_address)
        t.join()
    assert killed and killed[0] in pids
    assert _outputs(d) == whole
