"""The executor seam: the local pool and a Dask LocalCluster give the same results for the same work,
a worker killed mid-run has its items run again, and a bad scheduler address is a one-line error."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from executors import ExecutorError, open_executor
from executors.base import SCHEDULER_ENV, scheduler_address


def draw(shared: dict, item: tuple[int, np.random.SeedSequence]) -> tuple[int, list[float]]:
    """Seeded work: the result depends on the arguments only."""
    _, seq = item
    rng = np.random.default_rng(seq)
    return os.getpid(), [round(float(v) * shared["scale"], 12) for v in rng.normal(size=3)]


def slow_pid(shared: dict, item: int) -> tuple[int, int]:
    time.sleep(shared["sleep_s"])
    return item, os.getpid()


def _items(n: int) -> dict:
    return {k: (k, s) for k, s in enumerate(np.random.SeedSequence(7).spawn(n))}


def _results(ex, n: int) -> dict:
    return {k: r[1] for k, r in ex.map_unordered(draw, {"scale": 2.0}, _items(n))}


def test_scheduler_address_comes_from_the_option_then_the_environment(monkeypatch):
    monkeypatch.delenv(SCHEDULER_ENV, raising=False)
    assert scheduler_address(None) is None
    monkeypatch.setenv(SCHEDULER_ENV, "tcp://10.0.0.1:8786")
    assert scheduler_address(None) == "tcp://10.0.0.1:8786"
    assert scheduler_address("tcp://h:1") == "tcp://h:1"
    assert scheduler_address("  ") is None  # an explicit blank: the local pool


def test_local_pool_results_do_not_depend_on_the_worker_count():
    with open_executor(workers=1) as one, open_executor(workers=2) as two:
        assert _results(one, 6) == _results(two, 6)
        assert len(_results(one, 6)) == 6


def test_local_pool_runs_the_items_of_a_killed_worker_again():
    notices = []
    with open_executor(workers=2, say=notices.append) as ex:
        seen = {}
        for k, (item, pid) in ex.map_unordered(slow_pid, {"sleep_s": 0.3}, {k: k for k in range(6)}):
            assert k == item
            seen[k] = pid
            if len(seen) == 1:
                os.kill(pid, signal.SIGKILL)  # a worker that has just finished one: it will die mid-item
    assert sorted(seen) == list(range(6))
    assert notices and "died" in notices[0]


def test_an_unreachable_scheduler_is_a_one_line_error():
    pytest.importorskip("distributed")
    from executors.dask_cluster import DaskCluster

    with pytest.raises(ExecutorError, match=r"cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        DaskCluster("tcp://127.0.0.1:9", connect_timeout_s=1.0)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "tcp://127.0.0.1:99999", "tcp://nohost", "tcp://:8786"])
def test_a_bad_or_refused_address_is_reported_at_once(address):
    pytest.importorskip("distributed")
    with pytest.raises(ExecutorError) as err:
        open_executor(address)
    assert address in str(err.value) and "\n" not in str(err.value)
    assert "within" not in str(err.value)  # the probe's answer, not the client's after 20 s of retries


def test_a_local_cluster_gives_the_local_pools_results(local_cluster):
    with open_executor(workers=2) as pool:
        local = _results(pool, 8)
    with open_executor(local_cluster.scheduler_address) as dask:
        assert dask.workers == 2 and "Dask cluster" in dask.description
        assert _results(dask, 8) == local
        assert _results(dask, 8) == local  # a second call with the same shared dict (its own scatter)


def test_a_local_cluster_reruns_the_task_of_a_killed_worker(local_cluster):
    with open_executor(local_cluster.scheduler_address) as dask:
        seen = {}
        for k, (item, pid) in dask.map_unordered(slow_pid, {"sleep_s": 0.5}, {k: k for k in range(8)}):
            assert k == item
            seen[k] = pid
            if len(seen) == 1:
                os.kill(pid, signal.SIGKILL)  # its next task is running: the nanny restarts the worker
    assert sorted(seen) == list(range(8))
