"""The executor interface and the choice between the local pool and a Dask cluster."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Protocol

# The scheduler address when no --scheduler is given (as Dask's own DASK_SCHEDULER_ADDRESS, but ours:
# a user's Dask setting for other work should not move cmpio's flights without asking).
SCHEDULER_ENV = "CMPIO_SCHEDULER"


class ExecutorError(Exception):
    """A pool or cluster that cannot run the work (unreachable scheduler, workers dying repeatedly)."""


class Executor(Protocol):
    description: str  # "a local pool of 2 processes", "the Dask cluster at tcp://...: 4 worker threads"
    workers: int  # how many items run at once

    def map_unordered(
        self, fn: Callable[[Any, Any], Any], shared: Any, items: Mapping[Any, Any]
    ) -> Iterator[tuple[Any, Any]]:
        """(key, fn(shared, items[key])) for every key, in the order they finish."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


def scheduler_address(scheduler: str | None) -> str | None:
    """The address given, else $CMPIO_SCHEDULER, else None (the local pool); blank means none."""
    addr = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV)
    addr = (addr or "").strip()
    return addr or None


def open_executor(
    scheduler: str | None = None, workers: int = 2, say: Callable[[str], None] | None = None, max_restarts: int = 3
) -> Executor:
    """A Dask client of the scheduler at `scheduler` (or $CMPIO_SCHEDULER), else a local pool of
    `workers` processes. `say` gets the one-line notices (a worker died, its runs go again)."""
    addr = scheduler_address(scheduler)
    if addr is None:
        from executors.local import LocalPool

        return LocalPool(workers, say=say, max_restarts=max_restarts)
    from executors.dask_cluster import DaskCluster

    return DaskCluster(addr)  # Dask's scheduler reschedules lost work itself: nothing to say
