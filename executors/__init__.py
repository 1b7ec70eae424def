"""Executors: one "map these runs" call over a local process pool or a Dask cluster.

    with open_executor(scheduler=None, workers=2) as ex:      # or scheduler="tcp://host:8786"
        for key, result in ex.map_unordered(fly_one, shared, {k: args_k for k in runs}):
            ...

`fn(shared, item)` must be a module-level function (sent by reference) and deterministic in its
arguments: then the results do not depend on the executor, the worker count or the order in which
runs finish. `shared` is sent once per worker (the local pool's initializer, Dask's broadcast
scatter), the items once per task. A worker that dies (killed, out of memory) has its unfinished
items run again: the local pool is replaced (up to `max_restarts` times), Dask's scheduler
reschedules them itself (up to its `distributed.scheduler.allowed-failures`, 3 by default).

Nothing outside this package imports Dask; `dask[distributed]` is needed only for a scheduler
address (the `cluster` extra).
"""

from executors.base import SCHEDULER_ENV, Executor, ExecutorError, open_executor

__all__ = ["SCHEDULER_ENV", "Executor", "ExecutorError", "open_executor"]
